"""Emulated motion capture: periodic frames of the true pose with noise, latency, dropouts and
freezes (in a ``freezes_s`` window a frame repeats the last pose delivered before it exactly,
its stamp advancing, as a tracker whose solution froze: nothing dropped, nothing moving).

Frames: position in NED [m], rotation body (FRD) -> NED. The random numbers come from two
independent streams spawned from the seed (:func:`noise_streams`): every capture draws one uniform
from the first (the random dropout) and six normals from the second (three for position, three
for attitude), whether or not the frame is dropped. So the noise on a frame depends only on the
seed and the frame's index, not on which earlier frames were lost, and the numbers of K captures
can be drawn as one block (:class:`MocapBatch`: a generator fills an array as successive draws).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gcs_hybrid.config import MocapConfig
from gcs_hybrid.rotations import (
    check_rotation,
    quat_from_matrix,
    quat_to_matrix,
    rotation_from_vector,
)
from gcs_hybrid.sim.compiled_mocap import NOUT, load_measure

#: Capture times closer than this fraction of a period to t0 or t1 count as on them.
_GRID_TOL = 1e-9
#: How far from orthonormal (max |R^T R - I|) a true attitude may be.
_ROTATION_TOL = 1e-6
_I3 = np.eye(3)
#: Captures whose random numbers :class:`MocapBatch` draws at once per flight.
_BLOCK = 256


def _det3(m: list[list[float]]) -> float:
    (a, b, c), (d, e, f), (g, h, i) = m
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def noise_streams(seed: int | np.random.Generator) -> tuple[np.random.Generator, ...]:
    """(dropout stream, noise stream): two independent generators spawned from ``seed`` (an
    integer, through ``np.random.SeedSequence(seed).spawn(2)``, or a generator's own seed
    sequence)."""
    if isinstance(seed, np.random.Generator):
        return tuple(seed.spawn(2))
    return tuple(np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))


def capture_count(rate_hz: float, t0: float, t1: float) -> tuple[int, int]:
    """(k0, k1): the capture grid k / rate_hz [s] inside [t0, t1) is k0 <= k < k1."""
    k0 = math.ceil(t0 * rate_hz - _GRID_TOL)
    return k0, max(k0, math.ceil(t1 * rate_hz - _GRID_TOL))


def measure(p: np.ndarray, R: np.ndarray, noise: np.ndarray, pos_sigma: float | np.ndarray,
            att_sigma: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The measured (position [m, NED], rotation body -> NED) of true poses ``p`` (..., 3),
    ``R`` (..., 3, 3) from their six normals ``noise`` (..., 6): position noise sigma_p n[:3] per
    NED axis, attitude noise the body rotation vector sigma_a n[3:], R_meas = R exp(S(dtheta))."""
    if noise.ndim == 1 and isinstance(pos_sigma, float) and isinstance(att_sigma, float):
        return p + pos_sigma * noise[:3], R @ rotation_from_vector(att_sigma * noise[3:])
    pos_sigma = np.asarray(pos_sigma)[..., None]
    att_sigma = np.asarray(att_sigma)[..., None]
    return p + pos_sigma * noise[..., :3], R @ rotation_from_vector(att_sigma * noise[..., 3:])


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
class CaptureCounts:
    """Counts of capture attempts: frames delivered, dropped at random, dropped by schedule."""

    captured: int = 0
    dropped_random: int = 0
    dropped_scheduled: int = 0

    @property
    def dropped(self) -> int:
        return self.dropped_random + self.dropped_scheduled


class MocapEmulator:
    """Motion capture per :class:`MocapConfig`, random numbers from the two streams
    :func:`noise_streams` spawns from ``rng`` (default: from ``cfg.seed``)."""

    def __init__(self, cfg: MocapConfig, rng: np.random.Generator | None = None) -> None:
        self.cfg = cfg
        self._dropout_rng, self._noise_rng = noise_streams(cfg.seed if rng is None else rng)
        self._pos_sigma = cfg.position_noise_m
        self._att_sigma = cfg.attitude_noise_rad
        self._stats = CaptureCounts()
        #: The last pose delivered (position, rotation), which a freeze repeats.
        self._last: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def stats(self) -> CaptureCounts:
        """Counts so far (an immutable snapshot)."""
        return self._stats

    def capture_times(self, t0: float, t1: float) -> np.ndarray:
        """The capture grid k / rate_hz [s] (k integer) inside [t0, t1)."""
        if not (math.isfinite(t0) and math.isfinite(t1)):
            raise ValueError(f"capture_times: expected finite t0, t1 [s], got {t0!r}, {t1!r}")
        k0, k1 = capture_count(self.cfg.rate_hz, t0, t1)
        return np.arange(k0, k1) / self.cfg.rate_hz

    def is_scheduled_dropout(self, t: float) -> bool:
        """Whether ``t`` [s] lies in a scheduled dropout window [start, end)."""
        return any(start <= t < end for start, end in self.cfg.dropouts_s)

    def is_frozen(self, t: float) -> bool:
        """Whether ``t`` [s] lies in a freeze window [start, end)."""
        return any(start <= t < end for start, end in self.cfg.freezes_s)

    def capture(self, t: float, p_true: np.ndarray, R_true: np.ndarray) -> MocapFrame | None:
        """Measure the true pose at time ``t`` [s]: position ``p_true`` [m, NED], attitude
        ``R_true`` (body -> NED). Returns None for a dropped frame.

        The point measured is ``pivot_height_m`` above the centre along the body's up axis:
        p_true - pivot_height_m R_true e3. Position noise is N(0, position_noise_m^2) per NED
        axis; attitude noise a rotation vector dtheta ~ N(0, attitude_noise_rad^2) per body axis:
        R_meas = R_true exp(S(dtheta)).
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
        return self.capture_pose(float(t), p, r)

    def capture_pose(self, t: float, p: np.ndarray, r: np.ndarray) -> MocapFrame | None:
        """:meth:`capture` of a pose known to be valid (a finite time [s], a finite position
        (3,) [m, NED], a rotation matrix): a simulator's true state, without the checks."""
        u = self._dropout_rng.random()
        noise = self._noise_rng.standard_normal(6)
        st = self._stats
        if self.is_scheduled_dropout(t):
            self._stats = CaptureCounts(st.captured, st.dropped_random, st.dropped_scheduled + 1)
            return None
        if u < self.cfg.dropout_probability:
            self._stats = CaptureCounts(st.captured, st.dropped_random + 1, st.dropped_scheduled)
            return None
        self._stats = CaptureCounts(st.captured + 1, st.dropped_random, st.dropped_scheduled)
        if self._last is None or not self.is_frozen(t):
            pivot = p - self.cfg.pivot_height_m * r[:, 2]
            self._last = measure(pivot, r, noise, self._pos_sigma, self._att_sigma)
        position, rotation = self._last
        return MocapFrame(t_capture=float(t), t_available=float(t) + self.cfg.latency_s,
                          position=position.copy(), rotation=rotation.copy())


class MocapBatch:
    """The emulated mocap of N flights at once, flight i per ``cfgs[i]``: its captures draw
    exactly the numbers its own :class:`MocapEmulator` would, taken from its two streams in
    blocks of ``_BLOCK`` captures. Counts per flight [frames]: ``captured``, ``dropped_random``,
    ``dropped_scheduled`` (N,). :meth:`capture_quaternion` measures compiled where it can be and
    ``compiled`` is true."""

    def __init__(self, cfgs: Sequence[MocapConfig], compiled: bool = True) -> None:
        n = len(cfgs)
        self._streams = [noise_streams(c.seed) for c in cfgs]
        self._pos_sigma = np.array([c.position_noise_m for c in cfgs])
        self._att_sigma = np.array([c.attitude_noise_rad for c in cfgs])
        self._p_drop = np.array([c.dropout_probability for c in cfgs])
        self._drops = bool(np.any(self._p_drop > 0.0))  # a uniform below 0 never drops
        self._pivot = np.array([c.pivot_height_m for c in cfgs])
        self._freezes = [c.freezes_s for c in cfgs]
        self._any_freeze = any(self._freezes)
        self._last_position = np.full((n, 3), np.nan)
        self._last_rotation = np.full((n, 3, 3), np.nan)
        width = max(len(c.dropouts_s) for c in cfgs)
        self._window_start = np.full((n, width), np.inf)  # padding: never inside
        self._window_end = np.full((n, width), -np.inf)
        for i, c in enumerate(cfgs):
            for j, (start, end) in enumerate(c.dropouts_s):
                self._window_start[i, j], self._window_end[i, j] = start, end
        self._uniform = np.empty((n, _BLOCK))
        self._normal = np.empty((n, _BLOCK, 6))
        self._drawn = np.zeros(n, dtype=np.int64)
        self.captured = np.zeros(n, dtype=np.int64)
        self.dropped_random = np.zeros(n, dtype=np.int64)
        self.dropped_scheduled = np.zeros(n, dtype=np.int64)
        self._par = np.ascontiguousarray(np.column_stack((self._pivot, self._pos_sigma,
                                                          self._att_sigma)), dtype=float)
        self._measure = load_measure() if compiled else None

    def capture(self, idx: np.ndarray, t: np.ndarray, p_true: np.ndarray,
                R_true: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Capture flights ``idx`` (M,) (distinct) at times ``t`` (M,) [s] from their true poses
        ``p_true`` (M, 3) [m, NED] and ``R_true`` (M, 3, 3) (body -> NED), as
        :meth:`MocapEmulator.capture` does each: (delivered (M,) bool, measured position (M, 3),
        rotation (M, 3, 3)); the rows of dropped frames are to be ignored."""
        delivered, slot = self._draw(idx, t)
        pivot = p_true - self._pivot[idx, None] * R_true[:, :, 2]
        position, rotation = measure(pivot, R_true, self._normal[idx, slot],
                                     self._pos_sigma[idx], self._att_sigma[idx])
        return self._freeze(idx, t, delivered, position, rotation)

    def capture_quaternion(self, idx: np.ndarray, t: np.ndarray, p_true: np.ndarray,
                           q_true: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`capture` of the true attitudes as unit quaternions ``q_true`` (M, 4) (scalar
        first, body -> NED): every frame measured by one compiled call where it compiles
        (:mod:`gcs_hybrid.sim.compiled_mocap`; the same numbers to round-off), else by
        :meth:`capture` of R(q)."""
        if self._measure is None:
            return self.capture(idx, t, p_true, quat_to_matrix(q_true))
        delivered, slot = self._draw(idx, t)
        rows = np.ascontiguousarray(idx, dtype=np.int64)
        out = np.empty((len(rows), NOUT))
        if self._measure(len(rows), rows.ctypes.data, slot.ctypes.data,
                         np.ascontiguousarray(q_true, dtype=float).ctypes.data,
                         np.ascontiguousarray(p_true, dtype=float).ctypes.data,
                         self._normal.ctypes.data, _BLOCK, self._par.ctypes.data,
                         out.ctypes.data):
            raise RuntimeError("the compiled mocap measurement failed")
        return self._freeze(idx, t, delivered, out[:, :3], out[:, 3:].reshape(-1, 3, 3))

    def _draw(self, idx: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Draw the captures of flights ``idx`` at times ``t`` [s] (refilling a flight's block
        when it is used up) and count them: (delivered (M,) bool, each one's slot (M,) int64 in
        its flight's block)."""
        slot = self._drawn[idx] % _BLOCK
        for i in idx[slot == 0].tolist():
            dropout, noise = self._streams[i]
            self._uniform[i] = dropout.random(_BLOCK)
            self._normal[i] = noise.standard_normal((_BLOCK, 6))
        self._drawn[idx] += 1
        if self._window_start.shape[1]:
            tc = t[:, None]
            scheduled = np.any((self._window_start.take(idx, axis=0) <= tc)
                               & (tc < self._window_end.take(idx, axis=0)), axis=1)
        else:  # no scheduled dropout in the batch
            scheduled = np.zeros(len(idx), dtype=bool)
        random = (~scheduled & (self._uniform[idx, slot] < self._p_drop[idx]) if self._drops
                  else np.zeros(len(idx), dtype=bool))
        delivered = ~(scheduled | random)
        self.dropped_scheduled[idx] += scheduled
        self.dropped_random[idx] += random
        self.captured[idx] += delivered
        return delivered, slot

    def _freeze(self, idx: np.ndarray, t: np.ndarray, delivered: np.ndarray,
                position: np.ndarray, rotation: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(delivered, position, rotation), the frames in a freeze window replaced by the last
        pose delivered before (kept here)."""
        if self._any_freeze:  # the last pose delivered, repeated in a freeze window
            frozen = np.array([any(a <= tk < b for a, b in self._freezes[i]) for i, tk in
                               zip(idx.tolist(), t.tolist(), strict=True)], dtype=bool)
            frozen &= ~np.isnan(self._last_position[idx, 0])
            position[frozen] = self._last_position[idx[frozen]]
            rotation[frozen] = self._last_rotation[idx[frozen]]
            self._last_position[idx[delivered]] = position[delivered]
            self._last_rotation[idx[delivered]] = rotation[delivered]
        return delivered, position, rotation
