"""Emulated motion capture: periodic frames of the true pose with noise, latency and dropouts.

Frames: position in NED [m], rotation body (FRD) -> NED. Every capture draws the same random
numbers (one uniform for the random dropout, three normals for position, three for attitude), in
that order, whether or not the frame is dropped: the noise on a frame depends only on the seed and
the frame's index, not on which earlier frames were lost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs_hybrid.config import MocapConfig
from gcs_hybrid.rotations import (
    check_rotation,
    quat_from_axis_angle,
    quat_from_matrix,
    quat_to_matrix,
)

#: Capture times closer than this fraction of a period to t0 or t1 count as on them.
_GRID_TOL = 1e-9
#: How far from orthonormal (max |R^T R - I|) a true attitude may be.
_ROTATION_TOL = 1e-6
_I3 = np.eye(3)


def _det3(m: list[list[float]]) -> float:
    (a, b, c), (d, e, f), (g, h, i) = m
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def _exp_so3(x: float, y: float, z: float) -> np.ndarray:
    """exp(S(theta)) for the rotation vector theta = (x, y, z) [rad]; Rodrigues with series
    coefficients (exact to round-off) below 0.01 rad, where the noise almost always is."""
    t2 = x * x + y * y + z * z
    if t2 > 1e-4:
        return quat_to_matrix(quat_from_axis_angle(np.array((x, y, z))))
    a = 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0))  # sin(t)/t
    b = 0.5 * (1.0 - t2 / 12.0 * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0)))  # (1 - cos t)/t^2
    return np.array((
        (1.0 - b * (y * y + z * z), b * x * y - a * z, b * x * z + a * y),
        (b * x * y + a * z, 1.0 - b * (x * x + z * z), b * y * z - a * x),
        (b * x * z - a * y, b * y * z + a * x, 1.0 - b * (x * x + y * y)),
    ))


@dataclass(frozen=True)
class MocapFrame:
    """One motion-capture measurement.

    ``t_capture`` [s]: when the pose was true; ``t_available`` [s] = t_capture + latency_s: when the
    ground station receives it. ``position`` (3,) [m, NED]; ``rotation`` (3, 3) body -> NED.
    """

    t_capture: float
    t_available: float
    position: np.ndarray
    rotation: np.ndarray

    @property
    def quaternion(self) -> np.ndarray:
        """A unit quaternion [eta, eps] of ``rotation`` (eta >= 0)."""
        return quat_from_matrix(self.rotation)


@dataclass(frozen=True)
class MocapStats:
    """Counts of capture attempts: frames delivered, dropped at random, dropped by schedule."""

    captured: int = 0
    dropped_random: int = 0
    dropped_scheduled: int = 0

    @property
    def dropped(self) -> int:
        return self.dropped_random + self.dropped_scheduled


class MocapEmulator:
    """Motion capture per :class:`MocapConfig`, random numbers from ``rng`` (default: a generator
    seeded with ``cfg.seed``)."""

    def __init__(self, cfg: MocapConfig, rng: np.random.Generator | None = None) -> None:
        self.cfg = cfg
        self._rng = rng if rng is not None else np.random.default_rng(cfg.seed)
        self._pos_sigma = cfg.position_noise_m
        self._att_sigma = cfg.attitude_noise_rad
        self._stats = MocapStats()

    @property
    def stats(self) -> MocapStats:
        """Counts so far (an immutable snapshot)."""
        return self._stats

    def capture_times(self, t0: float, t1: float) -> np.ndarray:
        """The capture grid k / rate_hz [s] (k integer) inside [t0, t1)."""
        if not (math.isfinite(t0) and math.isfinite(t1)):
            raise ValueError(f"capture_times: expected finite t0, t1 [s], got {t0!r}, {t1!r}")
        rate = self.cfg.rate_hz
        k0 = math.ceil(t0 * rate - _GRID_TOL)
        k1 = math.ceil(t1 * rate - _GRID_TOL)
        return np.arange(k0, max(k0, k1)) / rate

    def is_scheduled_dropout(self, t: float) -> bool:
        """Whether ``t`` [s] lies in a scheduled dropout window [start, end)."""
        return any(start <= t < end for start, end in self.cfg.dropouts_s)

    def capture(self, t: float, p_true: np.ndarray, R_true: np.ndarray) -> MocapFrame | None:
        """Measure the true pose at time ``t`` [s]: position ``p_true`` [m, NED], attitude
        ``R_true`` (body -> NED). Returns None for a dropped frame.

        Position noise is N(0, position_noise_m^2) per NED axis; attitude noise a rotation vector
        dtheta ~ N(0, attitude_noise_rad^2) per body axis: R_meas = R_true exp(S(dtheta)).
        """
        if not math.isfinite(t):
            raise ValueError(f"t: expected a finite time [s], got {t!r}")
        p = np.asarray(p_true, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"p_true: expected 3 finite numbers [m], got {p_true!r}")
        r = np.asarray(R_true, dtype=float)
        if r.shape != (3, 3) or not np.all(np.isfinite(r)) or _det3(r.tolist()) <= 0.0 or float(
                np.abs(r.T @ r - _I3).max()) > _ROTATION_TOL:
            check_rotation(r, "R_true")  # raises, naming the argument and what is wrong
        u = self._rng.random()
        noise = self._rng.standard_normal(6)
        st = self._stats
        if self.is_scheduled_dropout(t):
            self._stats = MocapStats(st.captured, st.dropped_random, st.dropped_scheduled + 1)
            return None
        if u < self.cfg.dropout_probability:
            self._stats = MocapStats(st.captured, st.dropped_random + 1, st.dropped_scheduled)
            return None
        self._stats = MocapStats(st.captured + 1, st.dropped_random, st.dropped_scheduled)
        position = p + self._pos_sigma * noise[:3]
        rotation = r @ _exp_so3(*(self._att_sigma * noise[3:]).tolist())
        return MocapFrame(t_capture=float(t), t_available=float(t) + self.cfg.latency_s,
                          position=position, rotation=rotation)
