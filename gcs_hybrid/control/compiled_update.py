"""The whole sampled-data update of the hybrid law as one compiled call.

What :class:`~gcs_hybrid.control.controller.HybridController` does per step, in the order its
Python shell does it (:class:`~gcs_hybrid.control.controller.LawEvaluator` and the zero-order
hold), traced with CasADi and generated as C with the kernel's own functions inlined:

1. the zero-order hold of z, b1, b2 over the time since the last update, from the last flow;
2. the errors p0 = p - p_d, v0 = v - v_d (eq. 11) and R1 = R R0^T (eq. 21, the kernel's
   ``attitude``);
3. the quaternion of R1 (Shepperd's method, as :func:`gcs_hybrid.rotations.quat_from_rotation`:
   the largest of tr, r00, r11, r22, the first on a tie; eta >= 0) and its lifting with memory
   (eq. 55, as :func:`gcs_hybrid.control.path_lifting.lift`);
4. the jump of h: eq. (26) at the kinematic level, the full level's rule
   (:func:`gcs_hybrid.control.hybrid_logic.full_level_jump`, from the flow at h), or h =
   sign(eta1) for the discontinuous baseline;
5. the flow at the new h (the kernel's ``flow``);
6. what the input checks need: |R^T R - I| (largest entry), det R, and the sum of the measured
   inputs (not finite if one of them is not).

Inputs ``u`` (:data:`UPDATE_INPUTS`): the measurement, the reference sample, and the controller's
state laid out as the update's own output :data:`STATE_OUT` after ``dt`` [s], so one copy carries
the state to the next call. Gains ``g``: the kernel's (:data:`~gcs_hybrid.control.kernel.GAINS`)
then :data:`LOGIC_GAINS`. Output: the kernel's flow outputs at the new h
(:data:`~gcs_hybrid.control.kernel.OUTPUTS`), then :data:`UPDATE_OUTPUTS`.

One controller's step (:class:`CompiledUpdate`) runs ``update_held`` instead, through one C
entry ``update_step``: the same function but for its flow outputs, which it gives at the h it is
given even where h jumps; on a jump the entry calls it again at -h (the jump map: the flow at the
new h, eq. 26), so a step without a jump does not evaluate the flow twice. The batch
(:func:`load_update`) runs ``update`` itself.

The Python shell stays as the reference the tests hold this to (``tests/test_compiled_update.py``)
and as the path where nothing compiles.
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable
from functools import cache, partial
from typing import Any

import numpy as np

from gcs_hybrid.control.kernel import (
    GAINS,
    INPUTS,
    NG,
    NY,
    Y,
    batch_entries,
    build_functions,
    ctypes_entry,
    field_slices,
)
from gcs_hybrid.control.kernel_cache import compiled_library
from gcs_hybrid.control.params import ControlParams, gain_vector
from gcs_hybrid.rotations import ROTATION_TOL

#: The measurement: position [m], velocity [m/s] (NED), R row-major (body -> NED), w [rad/s FRD].
MEASUREMENT = (("p", 3), ("v", 3), ("R", 9), ("w", 3))
#: The reference sample (:class:`~gcs_hybrid.reference.trajectory.ReferenceSample`).
REFERENCE = (("p_d", 3), ("v_d", 3), ("a_d", 3), ("j_d", 3), ("s_d", 3), ("R_d", 9),
             ("w_d", 3), ("wdot_d", 3))
#: The controller's state after an update: (z, b1, b2) at it, their flow there, h, the lifting's
#: memory q_hat and whether it has one (1.0 / 0.0).
STATE_OUT = (("zb", 9), ("zb_dot", 9), ("h", 1), ("q_hat", 4), ("memory", 1))
UPDATE_INPUTS = MEASUREMENT + REFERENCE + (("dt", 1),) + STATE_OUT
#: The jump logic's gains after the kernel's: alpha (eq. 55), delta (eq. 26), the full level's
#: rule (use_v2 1.0 / 0.0, rise_bound), the sign switch of the discontinuous baseline (1.0 / 0.0).
LOGIC_GAINS = (("alpha", 1), ("delta", 1), ("use_v2", 1), ("rise_bound", 1), ("sign_switch", 1))
UPDATE_OUTPUTS = STATE_OUT + (("q1", 4), ("jumped", 1), ("orthogonality", 1), ("det", 1),
                              ("measured_sum", 1))


def _shifted(fields: tuple[tuple[str, int], ...], start: int) -> dict[str, slice]:
    return {name: slice(sl.start + start, sl.stop + start)
            for name, sl in field_slices(fields).items()}


U = field_slices(UPDATE_INPUTS)
GU = _shifted(LOGIC_GAINS, NG)
#: The update's outputs beyond the flow's NY (indices into the whole output vector).
UO = _shifted(UPDATE_OUTPUTS, NY)
NU, NGU, NO = U["memory"].stop, GU["sign_switch"].stop, UO["measured_sum"].stop
_K = field_slices(GAINS)["k"].start
_ORTHOGONALITY, _DET = UO["orthogonality"].start, UO["det"].start
_SUM, _JUMPED = UO["measured_sum"].start, UO["jumped"].start
_DT, _H = U["dt"].start, U["h"].start
#: ``np.concatenate`` without its ``__array_function__`` dispatch (the private
#: ``_implementation`` of NumPy's dispatcher, there since NumPy 1.17; ``np.concatenate`` itself
#: where it is not): measured 0.2-0.8 us of the step's packing of its inputs, the same copy.
_concatenate = getattr(np.concatenate, "_implementation", np.concatenate)


def _shepperd(ca: Any, r: Any) -> Any:
    """A unit quaternion of the rotation ``r`` (3x3 SX), as ``quat_from_rotation``."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = (r[i, j] for i in range(3) for j in range(3))
    tr = r00 + r11 + r22
    c1 = r00 > tr
    best = ca.if_else(c1, r00, tr)
    c2 = r11 > best
    best = ca.if_else(c2, r11, best)
    c3 = r22 > best
    s0 = 2.0 * ca.sqrt(1.0 + tr)
    s1 = 2.0 * ca.sqrt(1.0 + r00 - r11 - r22)
    s2 = 2.0 * ca.sqrt(1.0 - r00 + r11 - r22)
    s3 = 2.0 * ca.sqrt(1.0 - r00 - r11 + r22)
    branches = (
        [0.25 * s0, (r21 - r12) / s0, (r02 - r20) / s0, (r10 - r01) / s0],
        [(r21 - r12) / s1, 0.25 * s1, (r01 + r10) / s1, (r02 + r20) / s1],
        [(r02 - r20) / s2, (r01 + r10) / s2, 0.25 * s2, (r12 + r21) / s2],
        [(r10 - r01) / s3, (r02 + r20) / s3, (r12 + r21) / s3, 0.25 * s3])
    q = [ca.if_else(c3, d, ca.if_else(c2, c, ca.if_else(c1, b, a)))
         for a, b, c, d in zip(*branches, strict=True)]
    a, b, c, d = q
    scale = ca.if_else(a >= 0, 1.0, -1.0) / ca.sqrt(a * a + b * b + c * c + d * d)
    return ca.vertcat(*(x * scale for x in q))


def build_update(level: str, saturation: str, flip: bool = True) -> Any:
    """The CasADi function ``update(u, g) -> out`` of the module doc; with ``flip=False``,
    ``update_held``: the same outputs but the flow's (y and z', b1', b2'), given at the h in
    ``u`` whether or not h jumps (its h and jumped still say the jump)."""
    import casadi as ca

    attitude, flow = build_functions(level, saturation)
    u, g = ca.SX.sym("u", NU), ca.SX.sym("g", NGU)
    s = {name: u[sl] for name, sl in U.items()}
    kg = g[:NG]
    alpha, delta, use_v2, rise_bound, sign_switch = (g[sl] for sl in GU.values())
    zb = s["zb"] + s["dt"] * s["zb_dot"]  # zero-order hold of z', b1', b2'
    head = ca.vertcat(s["p"] - s["p_d"], s["v"] - s["v_d"], zb, s["R"], s["w"],  # eq. (11)
                      s["a_d"], s["j_d"], s["s_d"], s["R_d"], s["w_d"], s["wdot_d"])
    assert head.numel() == sum(n for name, n in INPUTS if name not in ("q1", "h"))
    h, q_hat, memory = s["h"], s["q_hat"], s["memory"]
    R1 = ca.reshape(attitude(ca.vertcat(head, ca.DM.zeros(5)), kg), 3, 3).T  # eq. (21)
    q = _shepperd(ca, R1)
    q = ca.if_else(ca.logic_and(memory, ca.dot(q_hat, q) < 0.0), -q, q)  # Phi(q_hat, R1)
    d = q_hat - q
    anchor = ca.logic_or(ca.logic_not(memory), ca.sqrt(ca.dot(d, d)) >= alpha)  # eq. (55)
    q_hat_new = ca.if_else(anchor, q, q_hat)
    eta1 = q[0]
    y_h = flow(ca.vertcat(head, q, h), kg)
    paper = h * eta1 <= -delta  # eqs. (26), (44b)
    if level == "full":
        w_tilde, dw1 = y_h[Y["w_tilde"]], y_h[Y["dw1"]]
        k = kg[_K]
        dv2 = 4.0 * k * h * eta1 - ca.dot(w_tilde, dw1) + 0.5 * ca.dot(dw1, dw1)
        rule = ca.logic_or(ca.logic_and(use_v2, dv2 <= -4.0 * k * delta),
                           ca.logic_and(paper, dv2 <= rise_bound))
    else:
        rule = paper
    jump = ca.if_else(sign_switch, h * eta1 < 0, rule)
    y = ca.if_else(jump, flow(ca.vertcat(head, q, -h), kg), y_h) if flip else y_h
    R = ca.reshape(s["R"], 3, 3).T
    orthogonality = ca.mmax(ca.fabs(R.T @ R - ca.DM.eye(3)))
    out = ca.vertcat(y, zb, y[Y["z_dot"].start:Y["b2_dot"].stop], ca.if_else(jump, -h, h),
                     q_hat_new, 1.0, q, jump, orthogonality, ca.det(R),
                     ca.sum1(u[:U["w"].stop]))
    return ca.Function("update" if flip else "update_held", [u, g], [out])


#: ``update_step(buffers)``, ``buffers`` the addresses of ``u, g, out, clock`` (one argument: each
#: costs a foreign call about 40 ns): one update on them at the time ``clock[0]`` [s],
#: ``clock[1]`` the last update's (NaN: none yet): dt from them (0 at the first), the update
#: (``update_held``, called again at -h where h jumps), then the input checks of
#: :meth:`CompiledUpdate.step` and, if they pass, the state carried into ``u`` and the time into
#: ``clock[1]``, in C: -3 if the time is not after the last (nothing changed), -1 if it is not
#: finite or the checks fail (nothing carried), else whether h jumped (0 or 1).
STEP_ENTRY = """
#include <math.h>
static int held(casadi_real* u, const casadi_real* g, casadi_real* out) {
  const casadi_real* arg[2]; casadi_real* res[1];
  casadi_int iw[%(SZ_IW)d + 1]; casadi_real w[%(SZ_W)d + 1];
  arg[0] = u; arg[1] = g; res[0] = out;
  return update_held(arg, res, iw, w, 0);
}
int update_step(casadi_real** buffers) {
  casadi_real *u = buffers[0], *out = buffers[2], *clock = buffers[3];
  const casadi_real *g = buffers[1], t = clock[0], last = clock[1], h = u[%(H_IN)d];
  int k, failed;
  if (!isfinite(t)) return -1;
  if (!isnan(last) && !(t > last)) return -3;
  u[%(DT)d] = isnan(last) ? 0.0 : t - last;  /* the zero-order hold's interval */
  if (held(u, g, out)) return -2;
  if (out[%(JUMPED)d] != 0.0) {  /* jumped at h: the flow at -h, h <- -h (its own jump not taken) */
    u[%(H_IN)d] = -h; failed = held(u, g, out); u[%(H_IN)d] = h;
    if (failed) return -2;
    out[%(H_OUT)d] = -h; out[%(JUMPED)d] = 1.0;
  }
  if (!(out[%(ORTH)d] <= %(TOL)r && out[%(DET)d] >= 0.0 && isfinite(out[%(SUM)d]))) return -1;
  for (k = 0; k < %(N)d; ++k) u[%(IN)d + k] = out[%(OUT)d + k];
  clock[1] = t;
  return out[%(JUMPED)d] != 0.0;
}
"""


@cache
def _library(level: str, saturation: str) -> Any | None:
    """The compiled update's library for the batch (``update_batch``), or None."""
    f = build_update(level, saturation)
    return compiled_library(f"update_{level}_{saturation}", [f], batch_entries((f,)))


@cache
def step_library(level: str, saturation: str) -> Any | None:
    """The compiled update's library for one controller (``update_step``, for
    :func:`bind_step`), or None where nothing compiles."""
    f = build_update(level, saturation, flip=False)
    step = STEP_ENTRY % {
        "SZ_IW": f.sz_iw(), "SZ_W": f.sz_w(), "ORTH": _ORTHOGONALITY, "TOL": ROTATION_TOL,
        "DET": _DET, "SUM": _SUM, "JUMPED": _JUMPED, "N": UO["memory"].stop - UO["zb"].start,
        "IN": U["zb"].start, "OUT": UO["zb"].start, "H_IN": _H, "H_OUT": UO["h"].start,
        "DT": _DT}
    return compiled_library(f"update_step_{level}_{saturation}", [f], step)


@cache
def load_update(level: str, saturation: str) -> tuple[Any, Any] | None:
    """``(call, bind)`` of the compiled update for ``level`` and ``saturation`` (as
    :func:`~gcs_hybrid.control.kernel.ctypes_entry`'s), or None where nothing compiles (the
    Python shell then runs)."""
    lib = _library(level, saturation)
    return None if lib is None else ctypes_entry(lib.update_batch, NU, NGU, NO)


Step = Callable[[], int]  #: ``update_step`` on buffers fixed beforehand: its status


def bind_step(lib: Any, u: np.ndarray, g: np.ndarray, out: np.ndarray,
              clock: np.ndarray) -> Step:
    """``update_step`` of ``lib`` (:func:`step_library`) on float64 buffers ``u`` (NU,), ``g``
    (NGU,), ``out`` (NO,), ``clock`` (2,): a function of no arguments, the foreign function with
    its arguments converted once (no ``argtypes`` to convert at every call)."""
    for name, a, n in (("u", u, NU), ("g", g, NGU), ("out", out, NO), ("clock", clock, 2)):
        if a.dtype != np.float64 or not a.flags.c_contiguous or a.shape != (n,):
            raise ValueError(f"update buffer {name}: expected C-contiguous float64 of shape "
                             f"({n},), got {a.dtype} {a.shape}")
    fn = lib.update_step
    fn.restype = ctypes.c_int
    return partial(fn, (ctypes.c_void_p * 4)(*(a.ctypes.data for a in (u, g, out, clock))))


def batch_inputs(p: np.ndarray, v: np.ndarray, R: np.ndarray, w: np.ndarray, ref: Any,
                 idx: np.ndarray, dt: np.ndarray, zb: np.ndarray, zb_dot: np.ndarray,
                 h: np.ndarray, q_hat: np.ndarray, memory: np.ndarray) -> np.ndarray:
    """The update's input rows (m, NU) of m flights: measurements p, v, w (m, 3), R (m, 3, 3);
    rows ``idx`` of the stacked reference ``ref``; the times since their last update dt (m,)
    [s]; their states zb, zb_dot (m, 9), h (m,), q_hat (m, 4), memory (m,) (bool)."""
    m = len(idx)
    u = np.empty((m, NU))

    def take(a: np.ndarray) -> np.ndarray:  # rows idx (a copy: faster than a[idx] on rows)
        return a.take(idx, axis=0)

    for name, value in (("p", p), ("v", v), ("w", w), ("p_d", take(ref.p)), ("v_d", take(ref.v)),
                        ("a_d", take(ref.a)), ("j_d", take(ref.j)), ("s_d", take(ref.s)),
                        ("w_d", take(ref.w)), ("wdot_d", take(ref.wdot)), ("zb", zb),
                        ("zb_dot", zb_dot), ("q_hat", q_hat)):
        u[:, U[name]] = value
    u[:, U["R"]], u[:, U["R_d"]] = R.reshape(m, 9), take(ref.R).reshape(m, 9)
    u[:, U["dt"].start], u[:, U["h"].start], u[:, U["memory"].start] = dt, h, memory
    return u


def update_gains(P: ControlParams) -> np.ndarray:
    """The update's gain vector (NGU,) of ``P``: the kernel's, then :data:`LOGIC_GAINS`."""
    g = np.zeros(NGU)
    g[:NG] = gain_vector(P)
    g[GU["alpha"]], g[GU["delta"]] = P.alpha, P.delta
    g[GU["use_v2"]], g[GU["rise_bound"]] = float(P.use_v2), P.rise_bound
    g[GU["sign_switch"]] = float(P.sign_switch)
    return g


class CompiledUpdate:
    """The compiled update of one controller on buffers of its own: the gains ``P`` fixed, the
    state carried from call to call inside the input buffer (h from ``h0``, z = b1 = b2 = 0,
    no lifting memory yet)."""

    def __init__(self, lib: Any, P: ControlParams, h0: int) -> None:
        self._u, self._g, self.out = np.zeros(NU), update_gains(P), np.zeros(NO)
        self._u[_H] = h0
        self._measured = self._u[:_DT]  # the measurement and the reference, in order
        self._state_in = self._u[U["zb"].start:]
        self._state_out = self.out[UO["zb"].start:UO["memory"].stop]
        self._clock = np.array([math.nan, math.nan])  # this update's time, the last's [s]
        self._step = bind_step(lib, self._u, self._g, self.out, self._clock)

    @property
    def t(self) -> float | None:
        """The time [s] of the last update committed (None: none yet)."""
        last = self._clock.item(1)
        return None if math.isnan(last) else last

    @classmethod
    def create(cls, P: ControlParams, h0: int) -> CompiledUpdate | None:
        """The compiled update of ``P``'s law, or None where nothing compiles."""
        lib = step_library(P.level, P.pos.sat.name)
        return None if lib is None else cls(lib, P, h0)

    def step(self, t: float, p: np.ndarray, v: np.ndarray, R: np.ndarray, w: np.ndarray,
             ref: Any) -> int:
        """Evaluate the update at time ``t`` [s] (the zero-order hold over the time since the
        last, none at the first) on float64 inputs of the right shapes, into :attr:`out`, and
        commit it if the inputs pass its checks: -1 if they may be bad (R further than 1e-6
        from a rotation, or something not finite, ``t`` too: nothing committed, the caller
        checks and may :meth:`commit`), else whether h jumped (0 or 1). A one-line ValueError
        if ``t`` is not after the last update's time (nothing committed)."""
        _concatenate((p, v, R.ravel(), w, ref.p, ref.v, ref.a, ref.j, ref.s, ref.R.ravel(),
                      ref.w, ref.wdot), out=self._measured)
        self._clock[0] = t
        status = self._step()
        if status == -3:
            raise ValueError(f"t: expected a time after the previous update ({self.t!r} s), "
                             f"got {t!r}")
        return status

    def commit(self, t: float) -> bool:
        """Take the state the last :meth:`step` computed (its checks failed), as the update at
        time ``t`` [s]; whether h jumped in it."""
        self._state_in[:] = self._state_out
        self._clock[1] = t
        return bool(self.out[_JUMPED])
