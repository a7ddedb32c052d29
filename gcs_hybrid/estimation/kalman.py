"""Velocity from mocap positions: a constant-acceleration Kalman filter (pure functions).

Per axis the state is [p, v, a] (NED, m, m/s, m/s^2) driven by white jerk of spectral density q
[(m/s^3)^2 / Hz]; the measurement is the position with noise variance r [m^2]. The three axes
share one covariance (same model and noise), so the state is a 3x3 array (rows p, v, a; columns
x, y, z) and the covariance 3x3.

Every function also runs N filters at once: times (N,), states (N, 3, 3), covariances
(N, 3, 3), positions (N, 3), and the parameters either numbers or (N,) arrays
(:class:`EstimatorParams`, :class:`EstimatorArrays`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from gcs_hybrid.config import EstimatorConfig

#: The prior covariance of :func:`kf_init` without its position entry: velocity 4 (m/s)^2,
#: acceleration 100 (m/s^2)^2.
_PRIOR = np.diag([0.0, 4.0, 100.0])
_E00 = np.diag([1.0, 0.0, 0.0])


class EstimatorParams(Protocol):
    """What the filter reads: :class:`gcs_hybrid.config.EstimatorConfig`, or the same two
    fields as (N,) arrays for N filters."""

    @property
    def jerk_psd(self) -> float | np.ndarray: ...

    @property
    def position_noise_m(self) -> float | np.ndarray: ...


@dataclass(frozen=True)
class KalmanState:
    """Estimate at time ``t`` [s]: ``x`` rows (p, v, a) by columns (x, y, z), ``cov`` 3x3."""

    t: float | np.ndarray
    x: np.ndarray
    cov: np.ndarray

    @property
    def position(self) -> np.ndarray:
        return self.x[..., 0, :]

    @property
    def velocity(self) -> np.ndarray:
        return self.x[..., 1, :]


def kf_init(t: float | np.ndarray, position: np.ndarray, cfg: EstimatorParams) -> KalmanState:
    """Start at a measured position, at rest, with a wide velocity and acceleration prior."""
    position = np.asarray(position, dtype=float)
    x = np.zeros(position.shape[:-1] + (3, 3))
    x[..., 0, :] = position
    r = np.asarray(cfg.position_noise_m, dtype=float)[..., None, None]
    return KalmanState(t, x, _PRIOR + (r * r) * _E00)


def transition(dt: float | np.ndarray,
               q: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """F and Q of the white-jerk model over ``dt`` [s] for jerk density ``q`` (per axis)."""
    if isinstance(dt, float) and isinstance(q, float):
        return _transition_one(dt, q)
    dt = np.asarray(dt, dtype=float)
    d2 = dt * dt
    d3, d4, d5 = d2 * dt, d2 * d2, d2 * d2 * dt
    F = np.zeros(dt.shape + (3, 3))
    F[..., 0, 0] = F[..., 1, 1] = F[..., 2, 2] = 1.0
    F[..., 0, 1] = F[..., 1, 2] = dt
    F[..., 0, 2] = 0.5 * d2
    Q = np.empty(dt.shape + (3, 3))
    Q[..., 0, 0], Q[..., 1, 1], Q[..., 2, 2] = d5 / 20, d3 / 3, dt
    Q[..., 0, 1] = Q[..., 1, 0] = d4 / 8
    Q[..., 0, 2] = Q[..., 2, 0] = d3 / 6
    Q[..., 1, 2] = Q[..., 2, 1] = d2 / 2
    return F, np.asarray(q)[..., None, None] * Q


def _transition_one(dt: float, q: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`transition` of one filter, its entries computed on floats (the same operations, so
    the same values, without the array indexing)."""
    d2 = dt * dt
    d3, d4, d5 = d2 * dt, d2 * d2, d2 * d2 * dt
    q01, q02, q12 = q * (d4 / 8), q * (d3 / 6), q * (d2 / 2)
    F = np.array([[1.0, dt, 0.5 * d2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    Q = np.array([[q * (d5 / 20), q01, q02], [q01, q * (d3 / 3), q12], [q02, q12, q * dt]])
    return F, Q


def kf_predict(s: KalmanState, t: float | np.ndarray, cfg: EstimatorParams) -> KalmanState:
    """The estimate propagated to time ``t`` >= s.t."""
    dt = t - s.t
    if dt < 0 if isinstance(dt, float) else np.any(dt < 0):
        raise ValueError(f"t: expected a time >= {s.t!r} s, got {t!r}")
    F, Q = transition(dt, cfg.jerk_psd)
    return KalmanState(t, F @ s.x, F @ s.cov @ np.swapaxes(F, -1, -2) + Q)


def prediction_gate(s: KalmanState, t: float, position: np.ndarray, unseen_s: float,
                    cfg: EstimatorConfig,
                    predicted: KalmanState | None = None) -> tuple[float, float]:
    """``(error, bound)`` [m] of a position measured at time ``t`` >= s.t (one filter): the
    error |position - p_predicted(t)| and the largest one accepted,
    ``cfg.gate_m + cfg.gate_sigmas * sigma_p``. sigma_p is the position's standard deviation
    (per axis) predicted over min(t - s.t, ``unseen_s``), ``unseen_s`` [s] the time since the
    previous measurement arrived, fused or not: the bound widens after frames went missing,
    not while frames keep arriving and are rejected. ``predicted``: ``kf_predict(s, t, cfg)``
    if the caller has it (it is computed otherwise), also used for sigma_p when the horizon is
    all of t - s.t."""
    if predicted is None:
        predicted = kf_predict(s, t, cfg)
    miss = np.asarray(position, dtype=float) - predicted.position
    error = math.sqrt(miss.dot(miss))  # np.linalg.norm's arithmetic, without its checks
    horizon = min(t - s.t, max(unseen_s, 0.0))
    t_horizon = s.t + horizon
    at_horizon = (predicted if t_horizon - s.t == t - s.t
                  else kf_predict(s, t_horizon, cfg))
    sigma_p = math.sqrt(at_horizon.cov[0, 0])
    return error, cfg.gate_m + cfg.gate_sigmas * sigma_p


def kf_update(s: KalmanState, t: float | np.ndarray, position: np.ndarray,
              cfg: EstimatorParams) -> KalmanState:
    """Predict to the capture time ``t`` and fuse the measured position [m, NED]."""
    return kf_fuse(kf_predict(s, t, cfg), position, cfg)


def kf_fuse(s: KalmanState, position: np.ndarray, cfg: EstimatorParams) -> KalmanState:
    """Fuse the position [m, NED] measured at ``s.t`` into the estimate ``s`` (predicted there:
    ``kf_update`` is ``kf_fuse(kf_predict(...))``)."""
    if isinstance(cfg.position_noise_m, float) and s.x.ndim == 2:
        return _fuse_one(s, position, cfg.position_noise_m)
    r = np.asarray(cfg.position_noise_m, dtype=float)[..., None]
    gain = s.cov[..., :, 0] / (s.cov[..., :1, 0] + r * r)
    x = s.x + gain[..., :, None] * (position - s.x[..., 0, :])[..., None, :]
    cov = s.cov - gain[..., :, None] * s.cov[..., None, 0, :]
    return KalmanState(s.t, x, 0.5 * (cov + np.swapaxes(cov, -1, -2)))


def _fuse_one(s: KalmanState, position: np.ndarray, r: float) -> KalmanState:
    """:func:`kf_fuse` of one filter (noise ``r`` [m]) on floats: the same elementwise operations
    in the same order, so the same values."""
    (p0, p1, p2), (v0, v1, v2), (a0, a1, a2) = s.x.tolist()
    (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = s.cov.tolist()
    m0, m1, m2 = np.asarray(position, dtype=float).tolist()
    den = c00 + r * r
    g0, g1, g2 = c00 / den, c10 / den, c20 / den
    e0, e1, e2 = m0 - p0, m1 - p1, m2 - p2
    x = np.array([[p0 + g0 * e0, p1 + g0 * e1, p2 + g0 * e2],
                  [v0 + g1 * e0, v1 + g1 * e1, v2 + g1 * e2],
                  [a0 + g2 * e0, a1 + g2 * e1, a2 + g2 * e2]])
    k00, k01, k02 = c00 - g0 * c00, c01 - g0 * c01, c02 - g0 * c02
    k10, k11, k12 = c10 - g1 * c00, c11 - g1 * c01, c12 - g1 * c02
    k20, k21, k22 = c20 - g2 * c00, c21 - g2 * c01, c22 - g2 * c02
    s01, s02, s12 = 0.5 * (k01 + k10), 0.5 * (k02 + k20), 0.5 * (k12 + k21)
    cov = np.array([[0.5 * (k00 + k00), s01, s02], [s01, 0.5 * (k11 + k11), s12],
                    [s02, s12, 0.5 * (k22 + k22)]])
    return KalmanState(s.t, x, cov)


@dataclass(frozen=True)
class EstimatorArrays:
    """The :class:`~gcs_hybrid.config.EstimatorConfig` fields of N filters, (N,) arrays."""

    jerk_psd: np.ndarray
    position_noise_m: np.ndarray

    @classmethod
    def stack(cls: type[EstimatorArrays], cfgs: Sequence[EstimatorConfig]) -> EstimatorArrays:
        return cls(np.array([c.jerk_psd for c in cfgs]),
                   np.array([c.position_noise_m for c in cfgs]))

    def take(self, idx: np.ndarray) -> EstimatorArrays:
        """The parameters of filters ``idx``."""
        return EstimatorArrays(self.jerk_psd[idx], self.position_noise_m[idx])
