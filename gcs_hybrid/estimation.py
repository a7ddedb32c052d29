"""Velocity from mocap positions: a constant-acceleration Kalman filter (pure functions).

Per axis the state is [p, v, a] (NED, m, m/s, m/s^2) driven by white jerk of spectral density q
[(m/s^3)^2 / Hz]; the measurement is the position with noise variance r [m^2]. The three axes
share one covariance (same model and noise), so the state is a 3x3 array (rows p, v, a; columns
x, y, z) and the covariance 3x3.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import EstimatorConfig


@dataclass(frozen=True)
class KalmanState:
    """Estimate at time ``t`` [s]: ``x`` rows (p, v, a) by columns (x, y, z), ``cov`` 3x3."""

    t: float
    x: np.ndarray
    cov: np.ndarray

    @property
    def position(self) -> np.ndarray:
        return self.x[0]

    @property
    def velocity(self) -> np.ndarray:
        return self.x[1]


def kf_init(t: float, position: np.ndarray, cfg: EstimatorConfig) -> KalmanState:
    """Start at a measured position, at rest, with a wide velocity and acceleration prior."""
    x = np.zeros((3, 3))
    x[0] = position
    return KalmanState(t, x, np.diag([cfg.position_noise_m ** 2, 4.0, 100.0]))


def transition(dt: float, q: float) -> tuple[np.ndarray, np.ndarray]:
    """F and Q of the white-jerk model over ``dt`` [s] for jerk density ``q`` (per axis)."""
    F = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    Q = q * np.array([[dt ** 5 / 20, dt ** 4 / 8, dt ** 3 / 6],
                      [dt ** 4 / 8, dt ** 3 / 3, dt ** 2 / 2],
                      [dt ** 3 / 6, dt ** 2 / 2, dt]])
    return F, Q


def kf_predict(s: KalmanState, t: float, cfg: EstimatorConfig) -> KalmanState:
    """The estimate propagated to time ``t`` >= s.t."""
    dt = t - s.t
    if dt < 0:
        raise ValueError(f"t: expected a time >= {s.t!r} s, got {t!r}")
    F, Q = transition(dt, cfg.jerk_psd)
    return KalmanState(t, F @ s.x, F @ s.cov @ F.T + Q)


def kf_update(s: KalmanState, t: float, position: np.ndarray,
              cfg: EstimatorConfig) -> KalmanState:
    """Predict to the capture time ``t`` and fuse the measured position [m, NED]."""
    s = kf_predict(s, t, cfg)
    r = cfg.position_noise_m ** 2
    gain = s.cov[:, 0] / (s.cov[0, 0] + r)
    x = s.x + np.outer(gain, position - s.x[0])
    cov = s.cov - np.outer(gain, s.cov[0])
    return KalmanState(t, x, 0.5 * (cov + cov.T))
