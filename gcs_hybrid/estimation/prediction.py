"""Latency compensation: predict the state from the mocap capture time to the control time.

The pose measured at capture time t_c is integrated forward with the nominal model (4a)-(4c), using
the modelled actuator response (:mod:`.actuator_model`) to the commands that were in
force over [t_c, t] (the disturbance is not known and left out: over 20 ms a 1 m/s^2 error moves
the estimate by 0.2 mm).

:func:`predict` runs one flight from its command history (a sequence of
:class:`ActuatorState`); :func:`predict_batch` runs N flights at once from a
:class:`BatchHistory`, step for step the same.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gcs_hybrid.estimation.actuator_model import ActuatorState, actuator_at
from gcs_hybrid.rotations import E3, rotation_from_vector


@dataclass(frozen=True)
class PredictedState:
    """p [m], v [m/s] (NED), R (body -> NED), w [rad/s FRD], modelled thrust [N], at time t
    (or N of each: (N,), (N, 3), (N, 3, 3))."""

    t: float | np.ndarray
    p: np.ndarray
    v: np.ndarray
    R: np.ndarray
    w: np.ndarray
    thrust: float | np.ndarray


def actuator_state_at(history: Sequence[ActuatorState], t: float, lam: float) -> ActuatorState:
    """The modelled actuator at time ``t`` from the command history (oldest first)."""
    for s in reversed(history):
        if s.t <= t:
            return actuator_at(s, t, lam)
    return history[0]


def _midpoint_step(p: np.ndarray, v: np.ndarray, R: np.ndarray, dt: float | np.ndarray,
                   rates: np.ndarray, thrust: float | np.ndarray, mass: float | np.ndarray,
                   grav: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One step of ``dt`` [s] of eqs. (4a)-(4c) driven by the actuator's body rate [rad/s] and
    thrust [N] at the step's middle: the rotation by the exact exponential of the midpoint rate,
    thrust along -R e3 at the midpoint attitude. ``dt``, ``thrust``, ``mass`` [kg], ``grav``
    [m/s^2] are numbers, or (N, 1) columns for N flights (p, v (N, 3), R (N, 3, 3))."""
    half = rotation_from_vector(0.5 * dt * rates)
    R_mid = R @ half
    a = -R_mid[..., 2] * thrust / mass + grav * E3  # eq. (4b), without the disturbance
    return p + dt * v + 0.5 * dt * dt * a, v + dt * a, R_mid @ half


#: An interval within this fraction of a step of k steps of ``max_step`` takes k steps, not k + 1:
#: the round-off of clock times (4.04 - 4.02 = 0.020000000000000462 s) must not add a substep.
STEP_COUNT_TOL = 1e-9


def predict(p: np.ndarray, v: np.ndarray, R: np.ndarray, t_from: float, t_to: float,
            history: Sequence[ActuatorState], lam: float, mass: float, grav: float,
            max_step: float = 0.01) -> PredictedState:
    """Integrate p, v, R from ``t_from`` to ``t_to`` under the modelled actuator response
    (midpoint rule; rotation by the exact exponential of the midpoint rate)."""
    t = t_from
    switches = [s.t for s in history if t_from < s.t < t_to]
    knots = sorted({t_from, t_to, *switches})
    for t0, t1 in zip(knots, knots[1:], strict=False):
        n = max(1, int(np.ceil((t1 - t0) / max_step - STEP_COUNT_TOL)))
        dt = (t1 - t0) / n
        for i in range(n):
            t = t0 + i * dt
            mid = actuator_state_at(history, t + 0.5 * dt, lam)
            p, v, R = _midpoint_step(p, v, R, dt, mid.rates, mid.thrust, mass, grav)
    end = actuator_state_at(history, t_to, lam)
    return PredictedState(t_to, p, v, R, end.rates, end.thrust)


#: The columns of a :class:`BatchHistory` row: the :class:`ActuatorState` fields in order,
#: (name, width) (as :data:`gcs_hybrid.estimation.compiled_prediction.ENTRY`).
_COLUMNS = (("t", 1), ("thrust", 1), ("rates", 3), ("thrust_cmd", 1), ("rates_cmd", 3))


class BatchHistory:
    """The last ``size`` commands of each of N flights, oldest first, as the rows of one table
    (N, size, 9) (:data:`_COLUMNS`), read as one :class:`ActuatorState` of (N, size) and
    (N, size, 3) views (``states``). A flight with fewer commands has its slots filled from the
    right; the empty ones have t = NaN."""

    def __init__(self, first: ActuatorState, size: int) -> None:
        n = len(first.t)
        self.size = size
        self.table = np.full((n, size, sum(w for _, w in _COLUMNS)), np.nan)
        views, col = [], 0
        #: Each field's columns of a row: an index (a number) or a slice (3 numbers).
        self._columns: list[int | slice] = []
        for name, width in _COLUMNS:
            self._columns.append(col if width == 1 else slice(col, col + width))
            views.append(self.table[..., self._columns[-1]])
            self.table[:, -1, col:col + width] = np.reshape(
                np.asarray(getattr(first, name), dtype=float), (n, width))
            col += width
        self.states = ActuatorState(*views)
        self.count = np.ones(n, dtype=np.int64)

    def newest(self, idx: np.ndarray) -> ActuatorState:
        """The newest command of flights ``idx``: fields (M,) and (M, 3)."""
        row = self.table[:, -1].take(idx, axis=0)
        return ActuatorState(*(row[:, col] for col in self._columns))

    def append(self, idx: np.ndarray, new: ActuatorState) -> None:
        """Add one command to each of flights ``idx`` (distinct), dropping the oldest of a full
        history."""
        table = self.table
        flat = table.reshape(len(table), -1)  # a flight's slots in one row: shift by a slot
        width = table.shape[-1]
        if len(idx) == len(table):  # every flight: each row shifts within itself, in any order
            flat[:, :-width] = flat[:, width:].copy()
        else:
            flat[idx, :-width] = flat.take(idx, axis=0)[:, width:]
        row = np.empty((len(idx), table.shape[-1]))
        col = 0
        for name, width in _COLUMNS:  # a field may be one number for all (the time)
            row[:, col:col + width] = np.reshape(getattr(new, name), (-1, width))
            col += width
        table[idx, -1] = row
        self.count[idx] = np.minimum(self.count[idx] + 1, self.size)

    def at(self, idx: np.ndarray, t: np.ndarray, lam: np.ndarray) -> ActuatorState:
        """:func:`actuator_state_at` for flights ``idx`` at times ``t`` (M,) [s]: the newest
        command at or before t propagated to t, or the oldest one if none is that early."""
        s = self.states
        n_before = np.sum(s.t[idx] <= t[:, None], axis=1)  # NaN slots never count
        oldest = self.size - self.count[idx]
        j = oldest + np.maximum(n_before - 1, 0)
        pick = ActuatorState(s.t[idx, j], s.thrust[idx, j], s.rates[idx, j],
                             s.thrust_cmd[idx, j], s.rates_cmd[idx, j])
        now = actuator_at(pick, t, lam)
        early = n_before == 0
        return ActuatorState(np.where(early, pick.t, t), np.where(early, pick.thrust, now.thrust),
                             np.where(early[:, None], pick.rates, now.rates), pick.thrust_cmd,
                             pick.rates_cmd)


def predict_batch(p: np.ndarray, v: np.ndarray, R: np.ndarray, t_from: np.ndarray,
                  t_to: np.ndarray, history: BatchHistory, idx: np.ndarray, lam: np.ndarray,
                  mass: np.ndarray, grav: np.ndarray, max_step: float = 0.01) -> PredictedState:
    """:func:`predict` for flights ``idx`` of ``history`` at once: p, v (M, 3), R (M, 3, 3),
    times t_from, t_to (M,) [s], and each flight's lam [rad/s], mass [kg], grav [m/s^2] (M,)."""
    hist_t = history.states.t[idx]
    inside = (t_from[:, None] < hist_t) & (hist_t < t_to[:, None])
    # Each row: t_from, the command switches inside, t_to, then NaN (sorted last).
    knots = np.sort(np.column_stack((t_from, np.where(inside, hist_t, np.nan), t_to)), axis=1)
    mass_c, grav_c = mass[:, None], grav[:, None]
    for j in range(int(np.max(np.sum(~np.isnan(knots), axis=1))) - 1):
        t0, t1 = knots[:, j], knots[:, j + 1]
        valid = t1 > t0  # NaN: no such interval; equal ends: none in the sorted set either
        n = np.where(valid, np.maximum(1, np.ceil(
            np.where(valid, t1 - t0, 0.0) / max_step - STEP_COUNT_TOL)), 0)
        dt = np.where(valid, t1 - t0, 0.0) / np.maximum(n, 1)
        for i in range(int(n.max(initial=0))):
            go = i < n
            mid = history.at(idx, t0 + i * dt + 0.5 * dt, lam)
            p1, v1, R1 = _midpoint_step(p, v, R, dt[:, None], mid.rates, mid.thrust[:, None],
                                        mass_c, grav_c)
            if go.all():
                p, v, R = p1, v1, R1
            else:
                p, v = np.where(go[:, None], p1, p), np.where(go[:, None], v1, v)
                R = np.where(go[:, None, None], R1, R)
    end = history.at(idx, t_to, lam)
    return PredictedState(t_to, p, v, R, end.rates, end.thrust)
