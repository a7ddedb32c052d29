"""What the batched baselines share: the flights' mask, the time since each flight's last
update, and the logged state of the hybrid law (h, z, b1, b2, lyapunov: NaN, jumps: 0)."""

from __future__ import annotations

import numpy as np

from gcs_hybrid.control.batch_controller import BatchCommand, elapsed
from gcs_hybrid.reference.trajectory import ReferenceSample


def reference_rows(ref: ReferenceSample, idx: np.ndarray) -> ReferenceSample:
    """The rows ``idx`` of a stacked reference sample."""
    return ReferenceSample(ref.t, ref.p[idx], ref.v[idx], ref.a[idx], ref.j[idx], ref.s[idx],
                           ref.R[idx], ref.w[idx], ref.wdot[idx])


class BatchBaseline:
    """n flights of one baseline law advanced together, as
    :class:`gcs_hybrid.control.batch_controller.BatchHybridController`: ``update`` evaluates
    the flights marked ``active``, the others keep their state and last command.

    A subclass gives ``_law(idx, dt, p, v, R, w, ref) -> (thrust (m,) [N], body rates (m, 3)
    [rad/s FRD], eta1 (m,))`` for the rows ``idx`` (``dt`` [s] since each one's last update, 0
    at its first) and keeps its own states per flight. ``eta1`` is the scalar part of the
    attitude error quaternion about the law's desired attitude, >= 0 (the laws have no h)."""

    def __init__(self, n: int) -> None:
        if n < 1:
            raise ValueError("cfgs: expected at least one config")
        self.h = np.full(n, np.nan)
        self.eta1 = np.full(n, np.nan)
        self.z, self.b1, self.b2 = (np.full((n, 3), np.nan) for _ in range(3))
        self.lyapunov = np.full(n, np.nan)
        self.jumps = np.zeros(n, dtype=int)
        self.thrust = np.zeros(n)
        self.body_rates = np.zeros((n, 3))
        self.torque = None
        self.jumped = np.zeros(n, dtype=bool)
        self._t = np.full(n, np.nan)

    def update(self, t: np.ndarray, p: np.ndarray, v: np.ndarray, R: np.ndarray, w: np.ndarray,
               ref: ReferenceSample, active: np.ndarray | None = None) -> BatchCommand:
        """The commands at times ``t`` (n,) [s] for the flights in ``active`` (all if None);
        shapes as :meth:`BatchHybridController.update`."""
        n = len(self._t)
        idx = np.arange(n) if active is None else np.flatnonzero(active)
        if len(idx):
            t = np.broadcast_to(np.asarray(t, dtype=float), (n,))[idx]
            dt = elapsed(self._t, idx, t)
            thrust, rates, eta1 = self._law(idx, dt, p[idx], v[idx], R[idx], w[idx],
                                            reference_rows(ref, idx))
            self.thrust[idx], self.body_rates[idx], self.eta1[idx] = thrust, rates, eta1
            self._t[idx] = t
        return BatchCommand(self.thrust.copy(), self.body_rates.copy(), None,
                            self.jumped.copy())

    def _law(self, idx: np.ndarray, dt: np.ndarray, p: np.ndarray, v: np.ndarray,
             R: np.ndarray, w: np.ndarray,
             ref: ReferenceSample) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError


def unit(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(x / |x|, |x|) row by row on (n, 3)."""
    norm = np.linalg.norm(x, axis=-1)
    return x / norm[:, None], norm


def unit_rate(u: np.ndarray, norm: np.ndarray, x_dot: np.ndarray) -> np.ndarray:
    """d/dt (x / |x|) from the unit vector u = x / |x|, |x| and x'."""
    return (x_dot - u * np.einsum("ij,ij->i", u, x_dot)[:, None]) / norm[:, None]
