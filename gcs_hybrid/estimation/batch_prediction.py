"""The batched latency compensation (:func:`~gcs_hybrid.estimation.prediction.predict_batch`)
as one compiled call for all the flights it predicts.

:class:`BatchPredictor` is bound once to a :class:`~gcs_hybrid.estimation.prediction.BatchHistory`
(its table: a flight's commands are the rows of a ring,
:data:`~gcs_hybrid.estimation.compiled_prediction.ENTRY`, filled from the right) and to each
flight's lag, mass and gravity; a prediction of M flights fills M rows of inputs and calls the
compiled ``predict_rings`` once (the single flight's ``predict_ring`` on each flight's ring, in
C). Where nothing compiles it runs the NumPy :func:`predict_batch`, which stays the oracle the
compiled one is tested against (``tests/test_batch_prediction.py``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gcs_hybrid.estimation.compiled_prediction import NX, NY, X, Y, load_batch_prediction
from gcs_hybrid.estimation.prediction import BatchHistory, PredictedState, predict_batch

_STATE = slice(0, X["R"].stop)  #: p, v, R of an input row


class BatchPredictor:
    """:func:`predict_batch` on ``history`` with each flight's ``lam`` [rad/s], ``mass`` [kg]
    and ``grav`` [m/s^2] (N,), integrating with steps of at most ``max_step`` [s]; compiled
    (:func:`load_batch_prediction`) where it can be and ``compiled`` is true."""

    def __init__(self, history: BatchHistory, lam: np.ndarray, mass: np.ndarray,
                 grav: np.ndarray, max_step: float = 0.01, compiled: bool = True) -> None:
        self.history = history
        self._lam, self._mass, self._grav = lam, mass, grav
        self.max_step = max_step
        self._fn: Any | None = load_batch_prediction() if compiled else None
        self._gains = np.ascontiguousarray(np.column_stack((lam, mass, grav)), dtype=float)
        n = len(lam)
        self._x, self._out = np.zeros((n, NX)), np.zeros((n, NY))

    @property
    def compiled(self) -> bool:
        return self._fn is not None

    def predict(self, idx: np.ndarray, p: np.ndarray, v: np.ndarray, R: np.ndarray,
                t_from: np.ndarray, t_to: float | np.ndarray) -> PredictedState:
        """Predict flights ``idx`` (M,) from p, v (M, 3) [m, m/s NED], R (M, 3, 3) at
        ``t_from`` (M,) to ``t_to`` [s] (a number or (M,)). Compiled, the arrays are views of
        a buffer that the next prediction overwrites."""
        m = len(idx)
        t_to = np.broadcast_to(np.asarray(t_to, dtype=float), (m,))
        if self._fn is None:
            return predict_batch(p, v, R, t_from, t_to, self.history, idx, self._lam[idx],
                                 self._mass[idx], self._grav[idx], self.max_step)
        h = self.history
        table = h.table
        if not table.flags.c_contiguous or table.dtype != np.float64:
            raise ValueError("batch prediction: expected the history's table C-contiguous "
                             f"float64, got {table.dtype}")
        x, out = self._x[:m], self._out[:m]
        rows = np.ascontiguousarray(idx, dtype=np.int64)
        count = h.count[rows]
        x[:, _STATE] = np.concatenate((p, v, R.reshape(m, 9)), axis=1)
        x[:, X["t_from"].start], x[:, X["t_to"].start] = t_from, t_to
        x[:, X["max_step"].start] = self.max_step
        x[:, X["first"].start], x[:, X["count"].start] = h.size - count, count
        if self._fn(m, x.ctypes.data, self._gains.ctypes.data, table.ctypes.data, h.size,
                    rows.ctypes.data, out.ctypes.data):
            raise RuntimeError("the compiled batch prediction failed")
        return PredictedState(t_to, out[:, Y["p"]], out[:, Y["v"]],
                              out[:, Y["R"]].reshape(m, 3, 3), out[:, Y["rates"]],
                              out[:, Y["thrust"].start])
