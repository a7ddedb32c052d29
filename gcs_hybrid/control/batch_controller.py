"""The hybrid controller for many flights at once: the compiled update called on n rows per step
(or the kernel's two functions with the discrete logic, the path lifting, the jumps of h and the
sampled-data integration of z, b1, b2, on numpy arrays over the flights).

Flight i of a :class:`BatchHybridController` gives the commands a
:class:`.controller.HybridController` of the same config would give (to round-off),
for the same sequence of times and states: the batched simulator's flights are the single
simulator's flights. Shapes: n flights; vectors (n, 3) NED / FRD, rotations (n, 3, 3) body ->
NED, SI units.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gcs_hybrid.config import Config
from gcs_hybrid.control.compiled_update import (
    GU,
    NO,
    UO,
    batch_inputs,
    load_update,
    update_gains,
)
from gcs_hybrid.control.hybrid_logic import full_level_jump, kinematic_jump, sign_jump
from gcs_hybrid.control.kernel import NR1, NX, NY, G, X, Y, load_kernel
from gcs_hybrid.control.params import ControlParams, gain_vector
from gcs_hybrid.control.path_lifting import lift_batch
from gcs_hybrid.reference.trajectory import ReferenceSample

_ZB = slice(X["z"].start, X["b2"].stop)  #: (z, b1, b2) in the kernel's input
_ZB_DOT = slice(Y["z_dot"].start, Y["b2_dot"].stop)  #: (z', b1', b2') in its output


@dataclass(frozen=True)
class BatchCommand:
    """Per flight: collective thrust (n,) [N], body-rate command (n, 3) [rad/s FRD], torque
    (n, 3) [N m FRD] at the full level (None at the kinematic level), whether h jumped (n,)."""

    thrust: np.ndarray
    body_rates: np.ndarray
    torque: np.ndarray | None
    jumped: np.ndarray


def _common(cfgs: Sequence[Config], what: str, get: object) -> object:
    values = {get(c) for c in cfgs}
    if len(values) != 1:
        raise ValueError(f"{what}: the flights of one batch need the same value, got "
                         f"{sorted(values)}")
    return values.pop()


def elapsed(last_t: np.ndarray, idx: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Time [s] from each flight's last update (``last_t`` (n,), NaN before its first) to its
    update at ``t`` (for the rows ``idx``), 0 at a first update; a one-line ValueError when a
    time does not advance."""
    last = last_t[idx]
    seen = ~np.isnan(last)
    dt = np.where(seen, t - last, 0.0)
    if np.any(seen & ~(dt > 0)):
        i = int(idx[np.flatnonzero(seen & ~(dt > 0))[0]])
        raise ValueError(f"t: flight {i}: expected a time after the previous update "
                         f"({last_t[i]!r} s), got {t[np.searchsorted(idx, i)]!r}")
    return dt


class BatchHybridController:
    """n sampled-data hybrid controllers (one per config) advanced together.

    All configs share ``controller.kind`` (hybrid or discontinuous: the jump rule),
    ``controller.level`` and ``gains.saturation`` (one kernel); every numeric
    gain and vehicle constant may differ. ``update`` evaluates the flights marked ``active``;
    the others keep their state and last command. Each update is one compiled call over the
    active flights (:mod:`gcs_hybrid.control.compiled_update`); ``compiled=False``, or where
    nothing compiles, the kernel's two functions with the discrete logic on NumPy."""

    def __init__(self, cfgs: Sequence[Config], h0: Sequence[int] | None = None,
                 compiled: bool = True) -> None:
        if not cfgs:
            raise ValueError("cfgs: expected at least one config")
        level = _common(cfgs, "controller.level", lambda c: c.controller.level)
        saturation = _common(cfgs, "gains.saturation", lambda c: c.gains.saturation)
        kind = _common(cfgs, "controller.kind", lambda c: c.controller.kind)
        self._sign = kind == "discontinuous"
        params = [ControlParams.from_config(c) for c in cfgs]
        n = len(cfgs)
        h = np.array([c.controller.h0 for c in cfgs] if h0 is None else list(h0), dtype=int)
        if h.shape != (n,) or not np.all(np.abs(h) == 1):
            raise ValueError(f"h0: expected {n} values of +1 or -1, got {h0!r}")
        self._kernel = load_kernel(level, saturation)
        entry = load_update(level, saturation) if compiled else None
        self._compiled = None if entry is None else entry[0]
        self._gu = np.array([update_gains(P) for P in params])
        self._full = level == "full"
        self._g = np.array([gain_vector(P) for P in params])
        self.h = h
        self.zb = np.zeros((n, 9))
        self.zb_dot = np.zeros((n, 9))
        self.q_hat = np.zeros((n, 4))
        self._has_memory = np.zeros(n, dtype=bool)
        self.eta1 = np.full(n, np.nan)
        self.lyapunov = np.full(n, np.nan)
        self.jumps = np.zeros(n, dtype=int)
        self._t = np.full(n, np.nan)
        self.thrust = np.zeros(n)
        self.body_rates = np.zeros((n, 3))
        self.torque = np.zeros((n, 3)) if self._full else None
        self.jumped = np.zeros(n, dtype=bool)

    @property
    def z(self) -> np.ndarray:
        return self.zb[:, 0:3]

    @property
    def b1(self) -> np.ndarray:
        return self.zb[:, 3:6]

    @property
    def b2(self) -> np.ndarray:
        return self.zb[:, 6:9]

    def update(self, t: np.ndarray, p: np.ndarray, v: np.ndarray, R: np.ndarray, w: np.ndarray,
               ref: ReferenceSample, active: np.ndarray | None = None) -> BatchCommand:
        """The commands at times ``t`` (n,) [s] for the flights in ``active`` (all if None);
        inputs are for all n flights (rows of inactive flights are not read), ``ref`` each
        flight's reference sample stacked (p..s (n, 3), R (n, 3, 3), w, wdot (n, 3))."""
        n = len(self.h)
        idx = np.arange(n) if active is None else np.flatnonzero(active)
        if len(idx):
            self._update_rows(idx, np.broadcast_to(np.asarray(t, dtype=float), (n,))[idx],
                              *(a.take(idx, axis=0) for a in (p, v, R, w)), ref)
        return BatchCommand(self.thrust.copy(), self.body_rates.copy(),
                            None if self.torque is None else self.torque.copy(),
                            self.jumped.copy())

    def _update_rows(self, idx: np.ndarray, t: np.ndarray, p: np.ndarray, v: np.ndarray,
                     R: np.ndarray, w: np.ndarray, ref: ReferenceSample) -> None:
        dt = elapsed(self._t, idx, t)
        if self._compiled is None:
            jump = self._numpy_rows(idx, dt, p, v, R, w, ref)
        else:
            jump = self._compiled_rows(idx, dt, p, v, R, w, ref)
        self.jumps[idx] += jump
        self.jumped[idx] = jump
        self._t[idx] = t

    def _compiled_rows(self, idx: np.ndarray, dt: np.ndarray, p: np.ndarray, v: np.ndarray,
                       R: np.ndarray, w: np.ndarray, ref: ReferenceSample) -> np.ndarray:
        """The update of flights ``idx`` as one compiled call over them
        (:mod:`gcs_hybrid.control.compiled_update`); whether each jumped."""
        u = batch_inputs(p, v, R, w, ref, idx, dt, self.zb.take(idx, axis=0),
                         self.zb_dot.take(idx, axis=0), self.h[idx],
                         self.q_hat.take(idx, axis=0), self._has_memory[idx])
        y = np.empty((len(idx), NO))
        self._compiled(u, self._gu.take(idx, axis=0), y)
        self.h[idx] = y[:, UO["h"].start].astype(int)
        self.zb[idx], self.zb_dot[idx] = y[:, UO["zb"]], y[:, UO["zb_dot"]]
        self.q_hat[idx], self._has_memory[idx] = y[:, UO["q_hat"]], True
        self._outputs(idx, y, y[:, UO["q1"].start])
        return y[:, UO["jumped"].start] != 0.0

    def _outputs(self, idx: np.ndarray, y: np.ndarray, eta1: np.ndarray) -> None:
        """The commands, eta1 and V of flights ``idx`` from their flow outputs ``y``."""
        self.eta1[idx], self.lyapunov[idx] = eta1, y[:, Y["lyapunov"]].ravel()
        self.thrust[idx] = y[:, 0]
        self.body_rates[idx] = y[:, Y["rates"]]
        if self.torque is not None:
            self.torque[idx] = y[:, Y["torque"]]

    def _numpy_rows(self, idx: np.ndarray, dt: np.ndarray, p: np.ndarray, v: np.ndarray,
                    R: np.ndarray, w: np.ndarray, ref: ReferenceSample) -> np.ndarray:
        """:meth:`_compiled_rows` on the kernel's two functions, the discrete logic on NumPy
        (where the update cannot be compiled)."""
        m = len(idx)
        zb = self.zb[idx] + dt[:, None] * self.zb_dot[idx]  # zero-order hold of z', b1', b2'
        x = np.empty((m, NX))
        x[:, X["p0"]] = p - ref.p[idx]  # eq. (11)
        x[:, X["v0"]] = v - ref.v[idx]
        x[:, _ZB] = zb
        x[:, X["R"]] = R.reshape(m, 9)
        x[:, X["w"]] = w
        for name, field in (("a_d", ref.a), ("j_d", ref.j), ("s_d", ref.s), ("w_d", ref.w),
                            ("wdot_d", ref.wdot)):
            x[:, X[name]] = field[idx]
        x[:, X["R_d"]] = ref.R[idx].reshape(m, 9)
        g, gu = self._g[idx], self._gu[idx]
        r1 = np.empty((m, NR1))
        self._kernel.attitude(x, g, r1)
        q1, q_hat = lift_batch(self.q_hat[idx], self._has_memory[idx], r1.reshape(m, 3, 3),
                               gu[:, GU["alpha"].start])  # eqs. (21), (55)
        x[:, X["q1"]] = q1
        eta1, h, delta = q1[:, 0], self.h[idx], gu[:, GU["delta"].start]
        y = np.empty((m, NY))
        if self._full and not self._sign:
            x[:, -1] = h
            self._kernel.flow(x, g, y)
            jump = full_level_jump(h, eta1, g[:, G["k"].start], delta, y[:, Y["w_tilde"]],
                                   y[:, Y["dw1"]], gu[:, GU["use_v2"].start] != 0.0,
                                   gu[:, GU["rise_bound"].start])
            h = np.where(jump, -h, h)
            if np.any(jump):
                j = np.flatnonzero(jump)
                x[j, -1] = h[j]
                yj = np.empty((len(j), NY))
                self._kernel.flow(np.ascontiguousarray(x[j]), np.ascontiguousarray(g[j]), yj)
                y[j] = yj
        else:
            jump = sign_jump(h, eta1) if self._sign else kinematic_jump(h, eta1, delta)
            h = np.where(jump, -h, h)
            x[:, -1] = h
            self._kernel.flow(x, g, y)
        self.h[idx], self.zb[idx], self.zb_dot[idx] = h, zb, y[:, _ZB_DOT]
        self.q_hat[idx], self._has_memory[idx] = q_hat, True
        self._outputs(idx, y, eta1)
        return jump
