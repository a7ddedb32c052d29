"""The hybrid controller for many flights at once: a STAND-IN that loops over one
:class:`~gcs_hybrid.controller.HybridController` per flight.

It has the interface of the compiled ``BatchHybridController`` being written separately and is
to be replaced by that file as it is: flight i gives exactly the commands its single controller
gives. Shapes: n flights; vectors (n, 3) NED / FRD, rotations (n, 3, 3) body -> NED, SI units.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .config import Config
from .controller import HybridController
from .trajectory import ReferenceSample


@dataclass(frozen=True)
class BatchReference:
    """The reference of each flight at its control time: the fields of
    :class:`~gcs_hybrid.trajectory.ReferenceSample` stacked, p..s (n, 3), R (n, 3, 3), w, wdot
    (n, 3)."""

    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    j: np.ndarray
    s: np.ndarray
    R: np.ndarray
    w: np.ndarray
    wdot: np.ndarray


@dataclass(frozen=True)
class BatchCommand:
    """Per flight: collective thrust (n,) [N], body-rate command (n, 3) [rad/s FRD], torque
    (n, 3) [N m FRD] at the full level (None at the kinematic level), whether h jumped (n,)."""

    thrust: np.ndarray
    body_rates: np.ndarray
    torque: np.ndarray | None
    jumped: np.ndarray


class BatchHybridController:
    """n sampled-data hybrid controllers (one per config, all of one ``controller.level``)
    advanced together. ``update`` evaluates the flights marked ``active``; the others keep their
    state and last command. After an update: ``h``, ``eta1``, ``lyapunov``, ``jumps`` (n,),
    ``z``, ``b1``, ``b2`` (n, 3) (NaN lyapunov and eta1 before a flight's first update)."""

    def __init__(self, cfgs: Sequence[Config], h0: Sequence[int] | None = None) -> None:
        if not cfgs:
            raise ValueError("cfgs: expected at least one config")
        levels = {c.controller.level for c in cfgs}
        if len(levels) != 1:
            raise ValueError(f"controller.level: the flights of one batch need the same value, "
                             f"got {sorted(levels)}")
        n = len(cfgs)
        starts = [None] * n if h0 is None else list(h0)
        if len(starts) != n:
            raise ValueError(f"h0: expected {n} values of +1 or -1, got {h0!r}")
        self._ctrls = [HybridController(c, h) for c, h in zip(cfgs, starts, strict=True)]
        full = levels.pop() == "full"
        self.h = np.array([c.state.h for c in self._ctrls], dtype=int)
        self.eta1 = np.full(n, np.nan)
        self.lyapunov = np.full(n, np.nan)
        self.jumps = np.zeros(n, dtype=int)
        self.z = np.zeros((n, 3))
        self.b1 = np.zeros((n, 3))
        self.b2 = np.zeros((n, 3))
        self.thrust = np.zeros(n)
        self.body_rates = np.zeros((n, 3))
        self.torque = np.zeros((n, 3)) if full else None
        self.jumped = np.zeros(n, dtype=bool)

    def update(self, t: np.ndarray, p: np.ndarray, v: np.ndarray, R: np.ndarray, w: np.ndarray,
               ref: BatchReference, active: np.ndarray | None = None) -> BatchCommand:
        """The commands at times ``t`` (n,) [s] for the flights in ``active`` (all if None);
        inputs are for all n flights (rows of inactive flights are not read)."""
        n = len(self.h)
        t = np.broadcast_to(np.asarray(t, dtype=float), (n,))
        self.jumped[:] = False
        for i in range(n) if active is None else np.flatnonzero(active).tolist():
            ctrl = self._ctrls[i]
            sample = ReferenceSample(float(t[i]), ref.p[i], ref.v[i], ref.a[i], ref.j[i],
                                     ref.s[i], ref.R[i], ref.w[i], ref.wdot[i])
            cmd = ctrl.update(float(t[i]), p[i], v[i], R[i], w[i], sample)
            st = ctrl.state
            self.h[i], self.eta1[i], self.jumps[i] = st.h, st.eta1, st.jumps
            self.lyapunov[i] = np.nan if st.lyapunov is None else st.lyapunov
            self.z[i], self.b1[i], self.b2[i] = st.z, st.b1, st.b2
            self.thrust[i], self.body_rates[i] = cmd.thrust, cmd.body_rates
            if self.torque is not None:
                self.torque[i] = cmd.torque
            self.jumped[i] = ctrl.last.jumped
        return BatchCommand(self.thrust.copy(), self.body_rates.copy(),
                            None if self.torque is None else self.torque.copy(),
                            self.jumped.copy())
