"""Simulated vehicle physics: eqs. (4a)-(4d) of the paper, and the identified Blade mQX.

Frames and units: NED inertial frame (z down, gravity +g e3), FRD body frame, SI units, radians.
The attitude is a unit quaternion q = [eta, eps] (scalar first) with R(q) mapping body vectors to
NED, and R' = R S(w) with w the body angular velocity [rad/s, FRD]. Thrust acts along -R e3.

Two plants share one interface (:class:`RatePlant`, :class:`TorquePlant`, built by
:func:`make_plant`): ``advance(t_end, command)`` integrates from the current time to ``t_end`` with
the command held constant (zero-order hold), on a fixed step of ``1 / physics_rate_hz`` anchored at
the plant's start time ``t0`` (a partial step only where ``t_end`` or the current time is off that
grid). Time is always an argument; nothing reads a clock.

The rate plant integrates exactly what can be integrated exactly: the first-order lags have a
closed form within a chunk (the command is constant), the rotation is advanced per step by the
exact two-term Magnus expansion of that closed-form body rate (fourth order), velocity and position
by Simpson's rule on the exact lag solution, and gravity and the piecewise-constant disturbance in
closed form. All per-step work except the quaternion chain is vectorised over the steps of a chunk.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs_hybrid.config import PlantConfig, VehicleConfig
from gcs_hybrid.rotations import E3, euler_zyx_to_matrix, quat_from_matrix, quat_to_matrix
from gcs_hybrid.sim import compiled_rate
from gcs_hybrid.sim.compiled_rate import load_rate_step
from gcs_hybrid.sim.rate_step import (
    lag_magnus,
    quat_times,
    rate_step,
    step_coefficients,
    thrust_axis,
)

#: Grid points closer than this fraction of a step to ``t`` or ``t_end`` count as on them.
_GRID_TOL = 1e-6
#: Longest chunk integrated in one batch [steps].
_MAX_CHUNK_STEPS = 50
#: Bound on the per-plant cache of chunk coefficients (distinct step patterns seen).
_CACHE_SIZE = 64


@dataclass
class PlantState:
    """The vehicle's true state at time ``t`` [s].

    ``p`` [m] and ``v`` [m/s] in NED, ``q`` the unit quaternion body (FRD) -> NED, ``w`` [rad/s]
    the body angular velocity (FRD), ``thrust_N`` the actual thrust [N] (after the actuator lag).
    """

    t: float
    p: np.ndarray
    v: np.ndarray
    q: np.ndarray
    w: np.ndarray
    thrust_N: float

    @property
    def R(self) -> np.ndarray:
        """R(q), the rotation matrix body (FRD) -> NED (eq. 2)."""
        return quat_to_matrix(self.q)

    def copy(self) -> PlantState:
        """A deep copy (the arrays are copied)."""
        return PlantState(t=self.t, p=self.p.copy(), v=self.v.copy(), q=self.q.copy(),
                          w=self.w.copy(), thrust_N=self.thrust_N)


@dataclass(frozen=True)
class PlantPath:
    """The states after each grid step of one :meth:`~_PlantBase.advance_path`, row i after
    step i + 1: ``p``, ``v`` (n, 3) [m, m/s, NED], ``q`` (n, 4) (unit, body FRD -> NED), ``w``
    (n, 3) [rad/s, FRD], ``thrust_N`` (n,) [N]."""

    p: np.ndarray
    v: np.ndarray
    q: np.ndarray
    w: np.ndarray
    thrust_N: np.ndarray

    def __len__(self) -> int:
        return len(self.thrust_N)

    def state(self, i: int, t: float) -> PlantState:
        """Row ``i`` as a state at ``t`` [s] (the caller's time of that grid step)."""
        return PlantState(t=t, p=self.p[i].copy(), v=self.v[i].copy(), q=self.q[i].copy(),
                          w=self.w[i].copy(), thrust_N=float(self.thrust_N[i]))

    @staticmethod
    def joined(parts: list[PlantPath]) -> PlantPath:
        """Consecutive paths as one."""
        if len(parts) == 1:
            return parts[0]
        return PlantPath(*(np.concatenate(rows) for rows in
                           zip(*((x.p, x.v, x.q, x.w, x.thrust_N) for x in parts), strict=True)))


@dataclass(frozen=True)
class RateCommand:
    """Collective thrust [N] and body-rate set point [rad/s, FRD]: the mQX's input."""

    thrust_N: float
    body_rates: np.ndarray


@dataclass(frozen=True)
class TorqueCommand:
    """Collective thrust [N] and body torque M [N m, FRD]: the input of eqs. (4b), (4d)."""

    thrust_N: float
    torque_Nm: np.ndarray


def _check_command(command: RateCommand | TorqueCommand, expected: type,
                   field: str) -> list[float]:
    """Validate a command, returning its vector as 3 floats; ValueError names the bad field."""
    name = expected.__name__
    if not isinstance(command, expected):
        raise ValueError(f"command: expected a {name}, got {type(command).__name__}")
    thrust = command.thrust_N
    if not isinstance(thrust, (int, float, np.floating, np.integer)) or not math.isfinite(thrust):
        raise ValueError(f"{name}.thrust_N: expected a finite number [N], got {thrust!r}")
    raw = getattr(command, field)
    try:
        vec = np.asarray(raw, dtype=float)
    except (TypeError, ValueError):
        vec = None
    if vec is None or vec.shape != (3,) or not all(map(math.isfinite, values := vec.tolist())):
        raise ValueError(f"{name}.{field}: expected 3 finite numbers, got {raw!r}")
    return values


class _Disturbance:
    """The acceleration disturbance b(t) [m/s^2, NED], piecewise constant: ``disturbance_m_s2``,
    replaced from each ``disturbance_steps[i].t_s`` on by its ``accel_m_s2`` (steps sorted by
    time; at equal times the later one listed wins)."""

    def __init__(self, plant: PlantConfig) -> None:
        steps = sorted(plant.disturbance_steps, key=lambda s: s.t_s)
        self.times = [float(s.t_s) for s in steps]
        self.values = np.array([plant.disturbance_m_s2] + [s.accel_m_s2 for s in steps],
                               dtype=float).reshape(-1, 3)

    def at(self, t: float) -> np.ndarray:
        """b(t) [m/s^2]."""
        return self.values[bisect.bisect_right(self.times, t)]

    def jumps_in(self, t_start: float, t_end: float) -> list[tuple[float, np.ndarray]]:
        """The steps strictly inside (t_start, t_end]: (offset from t_start [s], jump in b)."""
        out = []
        for i, tau in enumerate(self.times):
            if t_start < tau <= t_end:
                out.append((tau - t_start, self.values[i + 1] - self.values[i]))
        return out

    def add_jumps(self, t: float, t_end: float, offsets: np.ndarray, v_nodes: np.ndarray,
                  p_nodes: np.ndarray) -> None:
        """Add, exactly, what the steps inside (t, t_end] change in the velocities and
        positions at the nodes ``t + offsets`` (b before them is already accounted for)."""
        for tau, jump in self.jumps_in(t, t_end):
            after = np.maximum(offsets - tau, 0.0)
            v_nodes += np.outer(after, jump)
            p_nodes += np.outer(0.5 * after * after, jump)


class _Grid:
    """The physics grid t0 + k h [s], and the steps of a span on it."""

    def __init__(self, t0: float, h: float) -> None:
        self.t0 = t0
        self.h = h
        self._uniform: dict[int, np.ndarray] = {}

    def steps(self, t: float, t_end: float) -> tuple[object, np.ndarray]:
        """(cache key, step durations [s]) from ``t`` to ``t_end`` on the grid."""
        h = self.h
        x0 = (t - self.t0) / h
        x1 = (t_end - self.t0) / h
        k0, k1 = round(x0), round(x1)
        if abs(x0 - k0) < _GRID_TOL and abs(x1 - k1) < _GRID_TOL:
            hs = self._uniform.get(k1 - k0)
            if hs is None:
                hs = self._uniform[k1 - k0] = np.full(k1 - k0, h)
                hs.flags.writeable = False
            return k1 - k0, hs
        inner = self.t0 + h * np.arange(math.floor(x0 + _GRID_TOL) + 1,
                                        math.ceil(x1 - _GRID_TOL))
        hs = np.diff(np.concatenate(([t], inner, [t_end])))
        return hs.tobytes(), hs

    def pieces(self, t: float, t_end: float) -> Iterator[tuple[object, np.ndarray, float]]:
        """(cache key, step durations [s], end time [s]) of the pieces from ``t`` to ``t_end``:
        long spans go in grid-aligned pieces of at most _MAX_CHUNK_STEPS steps (a chunk's
        coefficients grow with the square of its length)."""
        while t_end > t:
            k = math.floor((t - self.t0) / self.h + _GRID_TOL) + _MAX_CHUNK_STEPS
            t_next = min(t_end, self.t0 + k * self.h)
            key, hs = self.steps(t, t_next)
            yield key, hs, t_next
            t = t_next


def bounded_cache(cache: dict[Any, Any], key: Any, make: Callable[[], Any]) -> Any:
    """``cache[key]``, made by ``make()`` if absent; the cache is emptied when it holds
    :data:`_CACHE_SIZE` entries (the distinct step patterns of a run are few)."""
    value = cache.get(key)
    if value is None:
        if len(cache) >= _CACHE_SIZE:
            cache.clear()
        value = cache[key] = make()
    return value


def _translation(floor: bool, p: np.ndarray, v: np.ndarray, hs: np.ndarray,
                 v_nodes: np.ndarray, p_nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The end position and velocity of a chunk from ``p``, ``v`` [m, m/s, NED]: the free-flight
    node values, or, if the floor matters this chunk (the vehicle starts on it or would go
    through it), the steps walked with the floor."""
    if floor and p_nodes[:, 2].max() >= 0.0:
        p_after, v_after = _translation_nodes(floor, p, v, hs, v_nodes, p_nodes)
        return p_after[-1], v_after[-1]
    return p_nodes[-1].copy(), v_nodes[-1].copy()


def _translation_nodes(floor: bool, p: np.ndarray, v: np.ndarray, hs: np.ndarray,
                       v_nodes: np.ndarray, p_nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """As :func:`_translation`, the positions and velocities after each step (n, 3)."""
    if floor and p_nodes[:, 2].max() >= 0.0:
        dv = np.diff(v_nodes, axis=0)
        dp = np.diff(p_nodes, axis=0) - v_nodes[:-1] * hs[:, None]
        return _walk_with_floor(p, v, hs, dv, dp)
    return p_nodes[1:], v_nodes[1:]


def _walk_with_floor(p: np.ndarray, v: np.ndarray, hs: np.ndarray, dv: np.ndarray,
                     dp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Step p, v through free-flight increments with the floor at z = 0 (NED, z > 0 is below):
    the positions and velocities after each step (n, 3).

    Step n: v += dv[n], p += v h[n] + dp[n]. A step that would end below the floor ends on it
    with zero velocity (no bounce, no sliding); one that starts resting on the floor keeps its
    horizontal position. A vehicle lifts off as soon as a free step takes it upwards, i.e.
    when the vertical thrust exceeds its weight (minus any disturbance).
    """
    n = len(hs)
    if p[2] >= 0.0 and not v.any() and bool((dp[:, 2] > 0.0).all()):
        # Resting, and every free step from rest would end below the floor: it stays put.
        return np.tile((float(p[0]), float(p[1]), 0.0), (n, 1)), np.zeros((n, 3))
    px, py, pz = p.tolist()
    vx, vy, vz = v.tolist()
    p_after, v_after = [], []
    for h, (dvx, dvy, dvz), (dpx, dpy, dpz) in zip(hs.tolist(), dv.tolist(), dp.tolist(),
                                                   strict=True):
        resting = pz >= 0.0 and vx == vy == vz == 0.0
        nx, ny, nz = px + vx * h + dpx, py + vy * h + dpy, pz + vz * h + dpz
        vx, vy, vz = vx + dvx, vy + dvy, vz + dvz
        if nz > 0.0:
            if resting:
                nx, ny = px, py
            nz = 0.0
            vx = vy = vz = 0.0
        px, py, pz = nx, ny, nz
        p_after.append((px, py, pz))
        v_after.append((vx, vy, vz))
    return np.array(p_after), np.array(v_after)


def _one_row(state: PlantState) -> PlantPath:
    """A path of one step ending in ``state``."""
    return PlantPath(state.p[None].copy(), state.v[None].copy(), state.q[None].copy(),
                     state.w[None].copy(), np.array([state.thrust_N]))


def _initial_state(vehicle: VehicleConfig, plant: PlantConfig, t0: float) -> PlantState:
    """The state from ``plant.initial_*``. The actual thrust starts at the hover value
    m g / thrust_efficiency (clipped to max_thrust_N when saturating) for a vehicle that starts in
    the air, at 0 for one that starts on the floor (z >= 0 with ``plant.floor``)."""
    p = np.array(plant.initial_position_m, dtype=float)
    r = euler_zyx_to_matrix(math.radians(plant.initial_yaw_deg),
                            math.radians(plant.initial_pitch_deg),
                            math.radians(plant.initial_roll_deg))
    hover = vehicle.mass_kg * vehicle.gravity_m_s2 / plant.thrust_efficiency
    if plant.saturate:
        hover = min(hover, vehicle.max_thrust_N)
    on_floor = plant.floor and p[2] >= 0.0
    return PlantState(t=float(t0), p=p, v=np.array(plant.initial_velocity_m_s, dtype=float),
                      q=quat_from_matrix(r), w=np.radians(np.array(plant.initial_rates_deg_s)),
                      thrust_N=0.0 if on_floor else hover)


class _PlantBase:
    """Shared machinery: state, time grid, validation, floor contact."""

    _command_type: type
    _command_field: str

    def __init__(self, vehicle: VehicleConfig, plant: PlantConfig, t0: float = 0.0,
                 state: PlantState | None = None) -> None:
        if not math.isfinite(t0):
            raise ValueError(f"t0: expected a finite time [s], got {t0!r}")
        self.vehicle = vehicle
        self.plant = plant
        self._grid = _Grid(float(t0), 1.0 / plant.physics_rate_hz)
        self._disturbance = _Disturbance(plant)
        self._accel_per_N = plant.thrust_efficiency / vehicle.mass_kg
        self._g = vehicle.gravity_m_s2 * E3
        self._state = (state.copy() if state is not None
                       else _initial_state(vehicle, plant, t0))
        self._state.q = self._state.q / np.linalg.norm(self._state.q)
        self._external: np.ndarray | None = None

    def set_external_acceleration(self, accel_m_s2: np.ndarray | None) -> None:
        """An extra acceleration [m/s^2, NED] (e.g. wind), added to the configured disturbance
        and held until changed; None removes it. The caller updates it between ``advance`` calls
        to make it time-varying."""
        if accel_m_s2 is None:
            self._external = None
            return
        a = np.asarray(accel_m_s2, dtype=float)
        if a.shape != (3,) or not np.all(np.isfinite(a)):
            raise ValueError(f"accel_m_s2: expected 3 finite numbers [m/s^2], got {accel_m_s2!r}")
        self._external = a.copy()

    def _gravity_and_disturbance(self, t: float) -> np.ndarray:
        """g e3 + b(t) + the external acceleration [m/s^2, NED]."""
        g = self._g + self._disturbance.at(t)
        return g if self._external is None else g + self._external

    @property
    def state(self) -> PlantState:
        """A copy of the current state."""
        return self._state.copy()

    def set_state(self, state: PlantState) -> None:
        """Continue from ``state`` (copied; at a time on the grid), e.g. a row of a
        :class:`PlantPath` when the command changed before its end."""
        self._state = state.copy()

    def advance(self, t_end: float, command: RateCommand | TorqueCommand) -> PlantState:
        """Integrate to ``t_end`` [s] holding ``command``; return (a copy of) the new state.

        Raises ValueError if ``t_end`` is not finite or earlier than the current time, or if the
        command is of the wrong type or not finite (the message names the field).
        """
        self._advance(t_end, command, False)
        return self._state.copy()

    def advance_path(self, t_end: float, command: RateCommand | TorqueCommand) -> PlantPath:
        """As :meth:`advance`, keeping the state after every grid step passed (at least one;
        the last is the new state)."""
        if not t_end > self._state.t:
            raise ValueError(f"t_end: {t_end!r} s is not later than the plant's time "
                             f"{self._state.t!r} s")
        return PlantPath.joined(self._advance(t_end, command, True))

    def _advance(self, t_end: float, command: RateCommand | TorqueCommand,
                 nodes: bool) -> list[PlantPath]:
        t = self._state.t
        if not isinstance(t_end, (int, float, np.floating, np.integer)) or not math.isfinite(t_end):
            raise ValueError(f"t_end: expected a finite time [s], got {t_end!r}")
        if t_end < t:
            raise ValueError(f"t_end: {t_end!r} s is earlier than the plant's time {t!r} s")
        vec = _check_command(command, self._command_type, self._command_field)
        thrust = self._held_thrust(command)
        parts = []
        for key, hs, t_next in self._grid.pieces(t, float(t_end)):
            if len(hs):
                parts.append(self._integrate(key, hs, thrust, vec, t_next, nodes))
            self._state.t = t_next
        return parts

    def _integrate(self, key: object, hs: np.ndarray, thrust: float, vec: list[float],
                   t_end: float, nodes: bool) -> PlantPath | None:
        """Integrate the steps ``hs`` [s] ending at ``t_end``; with ``nodes``, their states."""
        raise NotImplementedError

    def _held_thrust(self, command: RateCommand | TorqueCommand) -> float:
        """The thrust [N] the plant executes for ``command`` (clipped with ``plant.saturate``)."""
        thrust = float(command.thrust_N)
        if self.plant.saturate:
            thrust = min(max(thrust, 0.0), self.vehicle.max_thrust_N)
        return thrust

    def thrust_path(self, command: RateCommand | TorqueCommand, steps: int) -> list[float]:
        """The actual thrust [N] at the end of each of the next ``steps`` grid steps with
        ``command`` held, without advancing (what ``advance`` step by step would leave in
        ``state.thrust_N``): here the thrust acts at once."""
        return [self._held_thrust(command)] * steps


@dataclass(frozen=True)
class _ChunkCoefficients:
    """Everything of a rate-plant chunk that depends only on its step pattern and lam.

    Points: the N + 1 step nodes, then the N step midpoints. ``magnus`` (3, 2N): row by row the
    coefficients of w_cmd, w0 - w_cmd and w_cmd x (w0 - w_cmd) in the rotation vector of each
    full step, then of each half step. ``decay`` (2N + 1,): e^(-lam s) at the points.
    ``weights`` (2N + 2, 2N + 4): node velocities, then node positions, as linear maps of (thrust
    accelerations at the points, v0, p0, g e3 + b): Simpson's rule per step, exact for the
    constant g e3 + b.
    """

    n: int
    offsets: np.ndarray
    magnus: np.ndarray
    decay: np.ndarray
    weights: np.ndarray


def _chunk_coefficients(hs: np.ndarray, lam: float) -> _ChunkCoefficients:
    n = len(hs)
    offsets = np.concatenate(([0.0], np.cumsum(hs)))
    starts = offsets[:-1]
    e_start = np.exp(-lam * starts)
    magnus = np.empty((3, 2 * n))
    for rows, dur in ((slice(0, n), hs), (slice(n, 2 * n), 0.5 * hs)):
        # A step starting at s0 has d e^(-lam s0) in place of d.
        m1, m2 = lag_magnus(dur, lam)
        magnus[0, rows] = dur
        magnus[1, rows] = e_start * m1
        magnus[2, rows] = e_start * m2
    decay = np.exp(-lam * np.concatenate((offsets, starts + 0.5 * hs)))
    pts = 2 * n + 1
    idx = np.arange(n)
    wv = np.zeros((n, pts))  # Simpson: dv = h/6 (a0 + 4 a_mid + a1)
    wv[idx, idx] = hs / 6.0
    wv[idx, idx + 1] = hs / 6.0
    wv[idx, n + 1 + idx] = 4.0 * hs / 6.0
    wp = np.zeros((n, pts))  # and dp = v0 h + h^2/6 (a0 + 2 a_mid)
    wp[idx, idx] = hs**2 / 6.0
    wp[idx, n + 1 + idx] = 2.0 * hs**2 / 6.0
    lv = np.zeros((n + 1, pts + 3))
    lp = np.zeros((n + 1, pts + 3))
    for k in range(n):
        lv[k + 1, :pts] = lv[k, :pts] + wv[k]
        lp[k + 1, :pts] = lp[k, :pts] + hs[k] * lv[k, :pts] + wp[k]
    lv[:, pts] = 1.0
    lv[:, pts + 2] = offsets
    lp[:, pts] = offsets
    lp[:, pts + 1] = 1.0
    lp[:, pts + 2] = 0.5 * offsets**2
    return _ChunkCoefficients(n=n, offsets=offsets, magnus=magnus, decay=decay,
                              weights=np.vstack((lv, lp)))


#: (q (x) p)_i = sum_jk _HAMILTON[j, i, k] q_j p_k, laid out for one matmul with q.
_HAMILTON = np.zeros((4, 4, 4))
for _j, _k, _i, _sign in (
        (0, 0, 0, 1), (1, 1, 0, -1), (2, 2, 0, -1), (3, 3, 0, -1),
        (0, 1, 1, 1), (1, 0, 1, 1), (2, 3, 1, 1), (3, 2, 1, -1),
        (0, 2, 2, 1), (2, 0, 2, 1), (3, 1, 2, 1), (1, 3, 2, -1),
        (0, 3, 3, 1), (3, 0, 3, 1), (1, 2, 3, 1), (2, 1, 3, -1)):
    _HAMILTON[_j, _i, _k] = _sign
_HAMILTON_FLAT = _HAMILTON.reshape(4, 16)


#: (R(q) e3)_i = q^T _THIRD_COLUMN[:, i, :] q, laid out for one matmul with q.
_THIRD_COLUMN = np.zeros((4, 3, 4))
for _a, _i, _b, _c in (
        (1, 0, 3, 1), (3, 0, 1, 1), (0, 0, 2, 1), (2, 0, 0, 1),
        (2, 1, 3, 1), (3, 1, 2, 1), (0, 1, 1, -1), (1, 1, 0, -1),
        (0, 2, 0, 1), (1, 2, 1, -1), (2, 2, 2, -1), (3, 2, 3, 1)):
    _THIRD_COLUMN[_a, _i, _b] = _c
_THIRD_COLUMN_FLAT = _THIRD_COLUMN.reshape(4, 12)


def _rotation_points(q0: np.ndarray, steps: tuple[np.ndarray, ...],
                     n: int) -> tuple[np.ndarray, np.ndarray]:
    """(R e3 at the chunk's points (..., 2n + 1, 3), node quaternions (..., n + 1, 4)) from the
    start quaternion ``q0`` (..., 4) and the four components (..., 2n) of the step quaternions: the
    first n the full steps, chained from q0 to the nodes; the last n the half steps, applied to
    each node but the last for the midpoints.

    The same products and R e3 in the layout that suits the size: for one flight the Hamilton
    and third-column tables on its few rows (a handful of array operations, the chain on plain
    floats); for N flights the component formulas on contiguous (N, points) arrays (the least
    memory traffic).
    """
    if q0.ndim == 1:
        dq = np.empty((2 * n, 4))
        dq[:, 0], dq[:, 1], dq[:, 2], dq[:, 3] = steps
        nodes = [tuple(q0.tolist())]
        for d in dq[:n].tolist():
            nodes.append(quat_times(nodes[-1], d))
        q_nodes = np.array(nodes)
        left = (q_nodes[:n] @ _HAMILTON_FLAT).reshape(n, 4, 4)
        q_pts = np.concatenate((q_nodes, np.einsum("nik,nk->ni", left, dq[n:])))
        third = (q_pts @ _THIRD_COLUMN_FLAT).reshape(-1, 3, 4)
        return np.einsum("nij,nj->ni", third, q_pts), q_nodes
    per_step = np.ascontiguousarray(np.moveaxis(np.array(steps)[..., :n], -1, 0))  # (n, 4, ...)
    nodes = [tuple(np.moveaxis(q0, -1, 0))]
    for d in per_step:
        nodes.append(quat_times(nodes[-1], tuple(d)))
    q_nodes = np.moveaxis(np.array(nodes), 0, -1)  # (4, ..., n + 1)
    mids = quat_times(tuple(q_nodes[..., :n]), tuple(x[..., n:] for x in steps))
    r_e3 = np.empty((3,) + q0.shape[:-1] + (2 * n + 1,))
    r_e3[..., :n + 1], r_e3[..., n + 1:] = thrust_axis(*q_nodes), thrust_axis(*mids)
    return np.moveaxis(r_e3, 0, -1), np.moveaxis(q_nodes, 0, -1)


def _rate_chunk_nodes(magnus: np.ndarray, decay: np.ndarray, weights: np.ndarray, n: int,
                      q0: np.ndarray, basis: np.ndarray, thrust: Any, dthrust: Any,
                      accel_per_N: Any, v0: np.ndarray, p0: np.ndarray,
                      g: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rate plant's free flight over a chunk of n steps (no floor, no disturbance step):
    the node quaternions (..., n + 1, 4) (not normalised), velocities and positions
    (..., n + 1, 3).

    The lags' exact solution for the constant command: w(s) = w_cmd + d e^(-lam s) [rad/s] with
    ``basis`` the columns (w_cmd, d, w_cmd x d) (..., 3, 3), T(s) = ``thrust`` + ``dthrust``
    e^(-lam s) [N]; ``magnus``, ``decay``, ``weights`` as in :class:`_ChunkCoefficients`;
    ``g`` = g e3 + b [m/s^2]. One flight (q0 (4,), basis (3, 3), numbers) or N at once (leading
    axis; thrust, dthrust, accel_per_N as (N, 1) columns, magnus and decay per flight or one
    shared row).
    """
    # eq. (4c): per-step rotation vectors (full steps, then half steps), two-term Magnus.
    omega = basis @ magnus
    ox, oy, oz = omega[..., 0, :], omega[..., 1, :], omega[..., 2, :]
    theta = np.sqrt(ox * ox + oy * oy + oz * oz)
    half = 0.5 * theta
    k = np.sin(half) / np.maximum(theta, 1e-300)
    r_e3, q_nodes = _rotation_points(q0, (np.cos(half), ox * k, oy * k, oz * k), n)
    # eq. (4b): thrust along -R e3, lagged, times the efficiency; then the known terms.
    terms = np.empty(r_e3.shape[:-2] + (2 * n + 4, 3))
    terms[..., :2 * n + 1, :] = r_e3 * ((-accel_per_N) * (thrust + dthrust * decay))[..., None]
    terms[..., 2 * n + 1, :], terms[..., 2 * n + 2, :], terms[..., 2 * n + 3, :] = v0, p0, g
    nodes_vp = weights @ terms  # eqs. (4a), (4b)
    return q_nodes, nodes_vp[..., :n + 1, :], nodes_vp[..., n + 1:, :]


class RatePlant(_PlantBase):
    """The identified Blade mQX (NOTES.md): thrust and body-rate commands through first-order lags.

    The commanded thrust is clipped to [0, max_thrust_N] and each body rate to +-max_rate_rad_s
    (only with ``plant.saturate``); each then drives a lag x' = lam (x_cmd - x), lam =
    ``vehicle.lag_rad_s`` (only with ``plant.lag``; otherwise the command acts at once). The lagged
    rate drives eq. (4c) and the lagged thrust eq. (4b), times ``thrust_efficiency``.
    """

    _command_type = RateCommand
    _command_field = "body_rates"

    def __init__(self, vehicle: VehicleConfig, plant: PlantConfig, t0: float = 0.0,
                 state: PlantState | None = None) -> None:
        super().__init__(vehicle, plant, t0, state)
        self._lam = vehicle.lag_rad_s
        self._max_rate = vehicle.max_rate_rad_s
        self._cache: dict[object, _ChunkCoefficients] = {}
        self._step_rows: dict[float, tuple[float, ...]] = {}
        self._tables: dict[object, np.ndarray] = {}

    def thrust_path(self, command: RateCommand | TorqueCommand, steps: int) -> list[float]:
        """As :meth:`_PlantBase.thrust_path`, through the thrust lag (with ``plant.lag``)."""
        thrust = self._held_thrust(command)
        if not self.plant.lag:
            return [thrust] * steps
        decay = math.exp(-self._lam * self._grid.h)
        d = self._state.thrust_N - thrust
        out = []
        for _ in range(steps):
            d *= decay
            out.append(thrust + d)
        return out

    def _coefficients(self, key: object, hs: np.ndarray) -> _ChunkCoefficients:
        return bounded_cache(self._cache, key, lambda: _chunk_coefficients(hs, self._lam))

    def _integrate(self, key: object, hs: np.ndarray, thrust: float, rates: list[float],
                   t_end: float, nodes: bool) -> PlantPath | None:
        st = self._state
        if self.plant.saturate:
            rates = [min(max(r, -m), m) for r, m in zip(rates, self._max_rate, strict=True)]
        if not self.plant.lag:
            st.w = np.array(rates)
            st.thrust_N = thrust
        compiled = load_rate_step()
        if compiled is None and len(hs) == 1 and not (
                self._disturbance.times and self._disturbance.jumps_in(st.t, t_end)):
            self._one_step(float(hs[0]), thrust, rates)
            return _one_row(st) if nodes else None
        if compiled is not None:  # every chunk, one step too: the same arithmetic at any length
            return self._compiled_chunk(compiled, key, hs, thrust, rates, t_end, nodes)
        coef = self._coefficients(key, hs)
        n = coef.n
        # The lags' exact solution for a constant command: w(s) = wc + d e^(-lam s), likewise T.
        cx, cy, cz = rates
        dx, dy, dz = (st.w[0] - cx, st.w[1] - cy, st.w[2] - cz)
        dthrust = st.thrust_N - thrust
        basis = np.array(((cx, dx, cy * dz - cz * dy), (cy, dy, cz * dx - cx * dz),
                          (cz, dz, cx * dy - cy * dx)))
        q_nodes, v_nodes, p_nodes = _rate_chunk_nodes(
            coef.magnus, coef.decay, coef.weights, n, st.q, basis, thrust, dthrust,
            self._accel_per_N, st.v, st.p, self._gravity_and_disturbance(st.t))
        walked = self._translate(hs, t_end, v_nodes, p_nodes, nodes)
        path = None
        if walked is not None:
            q_after = q_nodes[1:] / np.sqrt(np.sum(q_nodes[1:] * q_nodes[1:], axis=1))[:, None]
            decay = coef.decay[1:n + 1]
            path = PlantPath(*walked, q_after, np.array(rates) + np.outer(decay, (dx, dy, dz)),
                             thrust + dthrust * decay)
        q_end = q_nodes[-1]
        st.q = q_end / math.sqrt(sum(qi * qi for qi in q_end.tolist()))
        e_end = float(coef.decay[n])
        st.w = np.array((cx + dx * e_end, cy + dy * e_end, cz + dz * e_end))
        st.thrust_N = thrust + dthrust * e_end
        return path

    def _translate(self, hs: np.ndarray, t_end: float, v_nodes: np.ndarray,
                   p_nodes: np.ndarray, nodes: bool) -> tuple[np.ndarray, np.ndarray] | None:
        """Set p, v at the chunk's end from its free-flight nodes (n + 1, 3): the disturbance
        steps inside it added, the floor walked where it matters; with ``nodes``, return the
        positions and velocities after each step (n, 3)."""
        st = self._state
        if self._disturbance.times:
            self._disturbance.add_jumps(st.t, t_end, np.concatenate(([0.0], np.cumsum(hs))),
                                        v_nodes, p_nodes)
        if not nodes:
            st.p, st.v = _translation(self.plant.floor, st.p, st.v, hs, v_nodes, p_nodes)
            return None
        p_after, v_after = _translation_nodes(self.plant.floor, st.p, st.v, hs, v_nodes, p_nodes)
        st.p, st.v = p_after[-1].copy(), v_after[-1].copy()
        return p_after, v_after

    def _compiled_chunk(self, chunk: compiled_rate.Chunk, key: object, hs: np.ndarray,
                        thrust: float, rates: list[float], t_end: float,
                        nodes: bool) -> PlantPath | None:
        """:meth:`_integrate` by the compiled step: the state after the last step is the
        step's own output, so a chunk of n steps ends where n chunks of one step do, bit for
        bit."""
        st = self._state
        out = self._compiled_nodes(chunk, key, hs, thrust, rates)
        walked = self._translate(hs, t_end, out[:, compiled_rate.X_V], out[:, compiled_rate.X_P],
                                 nodes)
        path = None
        if walked is not None:
            path = PlantPath(*walked, out[1:, compiled_rate.X_Q], out[1:, compiled_rate.X_W],
                             out[1:, compiled_rate.X_T])
        end = out[-1]
        st.q, st.w = end[compiled_rate.X_Q].copy(), end[compiled_rate.X_W].copy()
        st.thrust_N = float(end[compiled_rate.X_T])
        return path

    def _compiled_nodes(self, chunk: compiled_rate.Chunk, key: object, hs: np.ndarray,
                        thrust: float, rates: list[float]) -> np.ndarray:
        """The chunk's nodes (n + 1, :data:`~gcs_hybrid.sim.compiled_rate.NX`) in free flight,
        start included, by the compiled step (:mod:`gcs_hybrid.sim.compiled_rate`)."""
        st = self._state
        table = bounded_cache(self._tables, key, lambda: compiled_rate.step_table(hs, self._lam))
        return compiled_rate.flight_nodes(
            chunk, (st.q, st.w, st.v, st.p, st.thrust_N), (rates, thrust), self._accel_per_N,
            self._gravity_and_disturbance(st.t), table)

    def _step_row(self, h: float) -> tuple[float, ...]:
        """The coefficients of a step of ``h`` [s] (:func:`step_coefficients`), cached."""
        return bounded_cache(self._step_rows, h, lambda: step_coefficients(h, self._lam))

    def _one_step(self, h: float, thrust: float, rates: list[float]) -> None:
        """A chunk of one step (the SITL vehicle's physics grid) where nothing is compiled:
        :func:`rate_step` on plain floats, which costs a fraction of NumPy's chunk."""
        st = self._state
        v0, p0 = st.v.tolist(), st.p.tolist()
        q, w, v1, p1, st.thrust_N = rate_step(
            st.q.tolist(), st.w.tolist(), v0, p0, st.thrust_N, rates, thrust, h,
            self._step_row(h), self._accel_per_N, self._gravity_and_disturbance(st.t).tolist())
        if self.plant.floor and max(p0[2], p1[2]) >= 0.0:
            dv = np.array([v1]) - np.array([v0])
            dp = np.array([p1]) - np.array([p0]) - np.array([v0]) * h
            p_after, v_after = _walk_with_floor(st.p, st.v, np.array([h]), dv, dp)
            st.p, st.v = p_after[0], v_after[0]
        else:
            st.p, st.v = np.array(p1), np.array(v1)
        st.q, st.w = np.array(q), np.array(w)


class TorquePlant(_PlantBase):
    """The rigid body of eqs. (4a)-(4d), J = diag(inertia_kg_m2): thrust and torque act at once.

    The thrust is clipped to [0, max_thrust_N] with ``plant.saturate``; the torque is not limited.
    Integrated by classical RK4 per step (quaternion normalised after each step); gravity and the
    piecewise-constant disturbance enter p and v exactly.
    """

    _command_type = TorqueCommand
    _command_field = "torque_Nm"

    def __init__(self, vehicle: VehicleConfig, plant: PlantConfig, t0: float = 0.0,
                 state: PlantState | None = None) -> None:
        super().__init__(vehicle, plant, t0, state)
        self._J = tuple(float(j) for j in vehicle.inertia_kg_m2)

    def _integrate(self, key: object, hs: np.ndarray, thrust: float, torque: list[float],
                   t_end: float, nodes: bool) -> PlantPath | None:
        st = self._state
        st.thrust_N = thrust
        k = -self._accel_per_N * thrust
        q, w, v, p = st.q.tolist(), st.w.tolist(), st.v.tolist(), st.p.tolist()
        n = len(hs)
        v_nodes = np.empty((n + 1, 3))
        p_nodes = np.empty((n + 1, 3))
        q_after, w_after = np.empty((n, 4)), np.empty((n, 3))
        v_nodes[0], p_nodes[0] = st.v, st.p
        for i, h in enumerate(hs.tolist()):
            q, w, v, p = _torque_step(q, w, v, p, h, self._J, torque, k, math.sqrt)
            v_nodes[i + 1], p_nodes[i + 1] = v, p
            q_after[i], w_after[i] = q, w
        offsets = np.concatenate(([0.0], np.cumsum(hs)))
        g = self._gravity_and_disturbance(st.t)
        v_nodes += np.outer(offsets, g)
        p_nodes += np.outer(0.5 * offsets**2, g)
        self._disturbance.add_jumps(st.t, t_end, offsets, v_nodes, p_nodes)
        p_after, v_after = _translation_nodes(self.plant.floor, st.p, st.v, hs, v_nodes, p_nodes)
        st.p, st.v = p_after[-1].copy(), v_after[-1].copy()
        st.q = np.array(q)
        st.w = np.array(w)
        return PlantPath(p_after, v_after, q_after, w_after, np.full(n, thrust)) if nodes else None


def _torque_rates(q: Sequence[Any], w: Sequence[Any], inertia: Sequence[Any],
                  torque: Sequence[Any], k: Any) -> tuple[list[Any], list[Any], list[Any]]:
    """(q', w', thrust acceleration) of eqs. (4b)-(4d) without g e3 + b, component by component
    (floats, or arrays of N flights alike); ``k`` = -thrust efficiency T / m [m/s^2]."""
    qw, qx, qy, qz = q
    wx, wy, wz = w
    jx, jy, jz = inertia
    mx, my, mz = torque
    dq = [0.5 * (-qx * wx - qy * wy - qz * wz), 0.5 * (qw * wx + qy * wz - qz * wy),
          0.5 * (qw * wy + qz * wx - qx * wz), 0.5 * (qw * wz + qx * wy - qy * wx)]
    # eq. (4d): J w' = M - w x J w
    dw = [(mx - (wy * jz * wz - wz * jy * wy)) / jx,
          (my - (wz * jx * wx - wx * jz * wz)) / jy,
          (mz - (wx * jy * wy - wy * jx * wx)) / jz]
    # eq. (4b) without g e3 + b: -R e3 T / m
    a = [k * 2.0 * (qx * qz + qw * qy), k * 2.0 * (qy * qz - qw * qx),
         k * (qw * qw - qx * qx - qy * qy + qz * qz)]
    return dq, dw, a


def _torque_step(q: Sequence[Any], w: Sequence[Any], v: Sequence[Any], p: Sequence[Any],
                 h: float, inertia: Sequence[Any], torque: Sequence[Any], k: Any,
                 sqrt: Callable[[Any], Any]) -> tuple[list[Any], ...]:
    """One classical RK4 step of ``h`` [s] of the torque plant (quaternion normalised after it)
    on components (floats, or arrays of N flights with ``sqrt`` = np.sqrt): new q, w, v, p."""
    dq1, dw1, a1 = _torque_rates(q, w, inertia, torque, k)
    q2 = [qi + 0.5 * h * di for qi, di in zip(q, dq1, strict=True)]
    w2 = [wi + 0.5 * h * di for wi, di in zip(w, dw1, strict=True)]
    dq2, dw2, a2 = _torque_rates(q2, w2, inertia, torque, k)
    q3 = [qi + 0.5 * h * di for qi, di in zip(q, dq2, strict=True)]
    w3 = [wi + 0.5 * h * di for wi, di in zip(w, dw2, strict=True)]
    dq3, dw3, a3 = _torque_rates(q3, w3, inertia, torque, k)
    q4 = [qi + h * di for qi, di in zip(q, dq3, strict=True)]
    w4 = [wi + h * di for wi, di in zip(w, dw3, strict=True)]
    dq4, dw4, a4 = _torque_rates(q4, w4, inertia, torque, k)
    q = [qi + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
         for qi, b1, b2, b3, b4 in zip(q, dq1, dq2, dq3, dq4, strict=True)]
    norm = sqrt(sum(qi * qi for qi in q))
    q = [qi / norm for qi in q]
    w = [wi + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
         for wi, b1, b2, b3, b4 in zip(w, dw1, dw2, dw3, dw4, strict=True)]
    # RK4 for p' = v, v' = a(s): the stage velocities are v + c h a_prev.
    p = [pi + h * vi + h * h / 6.0 * (b1 + b2 + b3)
         for pi, vi, b1, b2, b3 in zip(p, v, a1, a2, a3, strict=True)]
    v = [vi + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
         for vi, b1, b2, b3, b4 in zip(v, a1, a2, a3, a4, strict=True)]
    return q, w, v, p


def make_plant(vehicle: VehicleConfig, plant: PlantConfig,
               t0: float = 0.0) -> RatePlant | TorquePlant:
    """The plant ``plant.model`` names (``rate`` or ``torque``), starting at ``t0`` [s] from the
    configured initial state."""
    if plant.model == "rate":
        return RatePlant(vehicle, plant, t0)
    if plant.model == "torque":
        return TorquePlant(vehicle, plant, t0)
    raise ValueError(f"plant.model: expected 'rate' or 'torque', got {plant.model!r}")
