"""The commands a flight sent, for its predictions: the last few as rows of one preallocated
table (a ring), so that a control step appends its command and predicts without allocating."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import overload

import numpy as np

from gcs_hybrid.config import VehicleConfig
from gcs_hybrid.estimation.actuator_model import ActuatorState
from gcs_hybrid.estimation.compiled_prediction import (
    NE,
    CompiledPrediction,
    E,
    load_prediction,
)
from gcs_hybrid.estimation.prediction import PredictedState, predict

MAX_STEP_S = 0.01  #: the prediction's longest integration step [s] (as :func:`predict`'s)
_THRUST, _THRUST_CMD = E["thrust"].start, E["thrust_cmd"].start


class CommandHistory(Sequence[ActuatorState]):
    """The last ``size`` commands (oldest first) of a vehicle, each an :class:`ActuatorState`
    (read back as one, a copy), kept as the rows of :attr:`table`
    (:data:`~gcs_hybrid.estimation.compiled_prediction.ENTRY`). :meth:`predict` is
    :func:`~gcs_hybrid.estimation.prediction.predict` on them, compiled where it can be."""

    def __init__(self, size: int, vehicle: VehicleConfig) -> None:
        if size < 1:
            raise ValueError(f"history size: expected at least 1 command, got {size!r}")
        self.table = np.zeros((size, NE))
        self._first = self._count = 0
        self._lam, self._mass, self._grav = vehicle.lag_rad_s, vehicle.mass_kg, vehicle.gravity_m_s2
        self._max_thrust, self._max_rates = vehicle.max_thrust_N, vehicle.max_rate_rad_s
        fn = load_prediction()
        self._compiled = None if fn is None else CompiledPrediction(
            fn, self.table, self._lam, self._mass, self._grav)

    def __len__(self) -> int:
        return self._count

    def _row(self, i: int) -> int:
        """The table row of command ``i`` (negative: from the newest)."""
        j = i + self._count if i < 0 else i
        if not 0 <= j < self._count:
            raise IndexError(f"command history index {i} out of range ({self._count} commands)")
        return (self._first + j) % len(self.table)

    @overload
    def __getitem__(self, i: int) -> ActuatorState: ...

    @overload
    def __getitem__(self, i: slice) -> Sequence[ActuatorState]: ...

    def __getitem__(self, i: int | slice) -> ActuatorState | Sequence[ActuatorState]:
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(self._count))]
        t, thrust, r0, r1, r2, thrust_cmd, c0, c1, c2 = self.table[self._row(i)].tolist()
        return ActuatorState(t, thrust, np.array((r0, r1, r2)), thrust_cmd, np.array((c0, c1, c2)))

    @property
    def thrust(self) -> float:
        """The modelled thrust [N] at the newest command's time."""
        return self.table.item(self._row(-1), _THRUST)

    @property
    def thrust_cmd(self) -> float:
        """The newest command's (clipped) thrust [N]."""
        return self.table.item(self._row(-1), _THRUST_CMD)

    def _push(self, row: tuple[float, ...]) -> None:
        size = len(self.table)
        if self._count < size:
            slot = (self._first + self._count) % size
            self._count += 1
        else:
            slot, self._first = self._first, (self._first + 1) % size
        self.table[slot] = row

    def append(self, s: ActuatorState) -> None:
        """Add ``s`` as the newest command (dropping the oldest of a full history)."""
        r, c = np.asarray(s.rates, dtype=float), np.asarray(s.rates_cmd, dtype=float)
        self._push((float(s.t), float(s.thrust), *r.tolist(), float(s.thrust_cmd), *c.tolist()))

    def command(self, t: float, thrust: float, rates: np.ndarray) -> None:
        """:func:`~gcs_hybrid.estimation.actuator_model.actuator_command` appended: the newest
        command's response propagated to ``t`` [s] (not before its time), switched to
        ``thrust`` [N] and body ``rates`` [rad/s FRD] clipped as the vehicle does."""
        t0, th, r0, r1, r2, th_c, c0, c1, c2 = self.table[self._row(-1)].tolist()
        decay = math.exp(-self._lam * (t - t0))
        x, y, z = rates.tolist()
        mx, my, mz = self._max_rates
        self._push((t, th_c + (th - th_c) * decay, c0 + (r0 - c0) * decay,
                    c1 + (r1 - c1) * decay, c2 + (r2 - c2) * decay,
                    min(max(thrust, 0.0), self._max_thrust), min(max(x, -mx), mx),
                    min(max(y, -my), my), min(max(z, -mz), mz)))

    def predict(self, p: np.ndarray, v: np.ndarray, R: np.ndarray, t_from: float,
                t_to: float) -> PredictedState:
        """:func:`~gcs_hybrid.estimation.prediction.predict` from (p, v, R) at ``t_from`` to
        ``t_to`` [s] under these commands, with the vehicle's lag, mass and gravity. Compiled,
        its arrays are views of one buffer that the next prediction overwrites."""
        if not self._count:
            raise ValueError("prediction: expected a command sent before, got an empty history")
        c = self._compiled
        if c is None:
            return predict(p, v, R, t_from, t_to, self, self._lam, self._mass, self._grav,
                           MAX_STEP_S)
        c.run(p, v, R, t_from, t_to, self._first, self._count, MAX_STEP_S)
        return PredictedState(t_to, c.p, c.v, c.R, c.rates, c.thrust)
