"""The compiled control kernel: the flow maps of :mod:`gcs_hybrid.control.flow_map` as two
CasADi functions with exact derivatives, generated as C, compiled once and called through one
flat buffer per evaluation (or per batch of evaluations).

- ``attitude(x, g) -> R1``: R R0^T (row-major), which the path lifting needs before the rest.
- ``flow(x, g) -> y``: everything else at the logic value h and the lifted q1 given in ``x``.

``x`` is laid out as :data:`INPUTS`, ``g`` as :data:`GAINS`, ``y`` as :data:`OUTPUTS` (matrices
row-major). The full level's w1dot_{1,2} (the derivative of w1 along the flow with b2 for b,
eq. 42) and D_v0(w1) (R held fixed) are CasADi's forward-mode AD of ``kinematic_w1``, with q1 as
a function of R and R0 through q1' = 1/2 Pi(q1) R0 (w - w0) (eq. 24).

Every process traces the law from the modules it imported and generates the C; the compiled
library is cached (:mod:`gcs_hybrid.control.kernel_cache`) under the user's cache directory
(``$XDG_CACHE_HOME`` or ``~/.cache``, then ``gcs-hybrid/kernels``), keyed by that C text, the
compiler and its version, the flags and the CPU architecture, and verified (size and SHA-256)
before it is loaded: a later start imports CasADi and generates the C (about 50 ms), then loads
the library it names, so the law that runs is always the law this process imported. Without a
C compiler, or with nowhere to compile, the same functions run on CasADi's own virtual machine
(slower, same numbers), after one warning line.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

from gcs_hybrid.control import flow_map as fm
from gcs_hybrid.control.kernel_cache import compiled_library

#: The kernel's input vector x: (name, size). R and R_d are row-major 3x3.
INPUTS = (("p0", 3), ("v0", 3), ("z", 3), ("b1", 3), ("b2", 3), ("R", 9), ("w", 3),
          ("a_d", 3), ("j_d", 3), ("s_d", 3), ("R_d", 9), ("w_d", 3), ("wdot_d", 3),
          ("q1", 4), ("h", 1))
#: The gain vector g (fields of :class:`~gcs_hybrid.control.flow_map.Gains`).
GAINS = (("kp", 1), ("kv", 1), ("kz", 1), ("beta", 1), ("K", 1), ("kV0", 1), ("k", 1),
         ("kq", 1), ("kb1", 1), ("kb2", 1), ("kw", 1), ("mass", 1), ("grav", 1), ("lam", 1),
         ("J", 3), ("lag", 1))
#: The flow function's output vector y. ``rates``: w1 (kinematic level) or the rate command
#: (full level); ``torque``, ``b2_dot``, ``w_tilde``, ``dw1`` are zero at the kinematic level.
OUTPUTS = (("thrust", 1), ("rates", 3), ("torque", 3), ("z_dot", 3), ("b1_dot", 3),
           ("b2_dot", 3), ("mu", 3), ("R0", 9), ("w1", 3), ("w_tilde", 3), ("dw1", 3),
           ("lyapunov", 1))
LEVELS = ("kinematic", "full")
SATURATIONS = ("atan", "tanh")


def field_slices(fields: tuple[tuple[str, int], ...]) -> dict[str, slice]:
    out, i = {}, 0
    for name, n in fields:
        out[name] = slice(i, i + n)
        i += n
    return out


X = field_slices(INPUTS)
G = field_slices(GAINS)
Y = field_slices(OUTPUTS)
NX, NG, NY = X["h"].stop, G["lag"].stop, Y["lyapunov"].stop
NR1 = 9


class _CasadiOps:
    """:class:`~gcs_hybrid.control.flow_map.Ops` on CasADi SX column vectors and matrices."""

    def __init__(self, ca: Any) -> None:
        self.ca = ca
        self.atan, self.tanh, self.log, self.exp = ca.atan, ca.tanh, ca.log, ca.exp
        self.sqrt, self.fabs, self.dot, self.cross = ca.sqrt, ca.fabs, ca.dot, ca.cross
        self.skew, self.sum, self.vec = ca.skew, ca.sum1, ca.vertcat

    def outer(self, a: Any, b: Any) -> Any:
        return a @ b.T

    def col(self, m: Any, i: int) -> Any:
        return m[:, i]

    def cols_scaled(self, m: Any, s: Any) -> Any:
        return m @ self.ca.diag(s)

    def eye3(self) -> Any:
        return self.ca.SX.eye(3)

    def e3(self) -> Any:
        return self.ca.DM([0.0, 0.0, 1.0])


def _matrix(ca: Any, flat: Any) -> Any:
    """Row-major 9-vector -> 3x3."""
    return ca.reshape(flat, 3, 3).T


def _flat(ca: Any, m: Any) -> Any:
    """3x3 -> row-major 9-vector."""
    return ca.reshape(m.T, 9, 1)


def _vee(ca: Any, m: Any) -> Any:
    return 0.5 * ca.vertcat(m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1])


def build_functions(level: str, saturation: str) -> tuple[Any, Any]:
    """The CasADi functions (attitude, flow) of the law at ``level`` with ``saturation``."""
    import casadi as ca

    o = _CasadiOps(ca)
    s = {name: ca.SX.sym(name, n) for name, n in INPUTS}
    gs = {name: ca.SX.sym(name, n) for name, n in GAINS}
    x_in, g_in = ca.vertcat(*s.values()), ca.vertcat(*gs.values())
    g = fm.Gains(**gs)
    sat = fm.Saturation(o, saturation, g.K)
    R, R_d = _matrix(ca, s["R"]), _matrix(ca, s["R_d"])
    x = fm.KinematicInputs(s["p0"], s["v0"], s["z"], s["b1"], R, s["a_d"], s["j_d"], R_d,
                           s["w_d"])
    q1, h, w = s["q1"], s["h"], s["w"]
    kin = fm.kinematic_w1(o, g, sat, x, q1, h)
    R0 = kin.att.R0
    attitude_fn = ca.Function("attitude", [x_in, g_in], [_flat(ca, R @ R0.T)])  # eq. (21)
    eta1, eps1 = q1[0], q1[1:4]
    b1_dot = fm.b1_rate(o, g, sat, kin, R_d, eps1, h)
    lyap = g.kV0 * g.kz * fm.vbar0(o, g, sat, x.p0, x.v0) + 2.0 * g.k * (1.0 - h * eta1)
    zero3 = ca.DM.zeros(3)
    if level == "kinematic":
        rates, torque, b2_dot, w_tilde, dw1 = kin.w1, zero3, zero3, zero3, zero3
    else:
        w1_dot, dv0_w1 = _w1_derivatives(ca, o, g, s, x, kin, b1_dot)
        out = fm.full_level_output(o, g, w, kin.w1, w1_dot, dv0_w1, R0, eps1, h)
        rates, torque, b2_dot, w_tilde = out.rate_command, out.torque, out.b2_dot, out.w_tilde
        dw1 = 2.0 * R0.T @ (kin.w1_star + g.kq * h * eps1)  # w1(-h) - w1(h) (hybrid_logic)
        lyap = lyap + 0.5 * ca.dot(w_tilde, w_tilde)  # eq. (46) without the b~ terms
    y = ca.vertcat(fm.thrust(o, g, kin), rates, torque, kin.z_dot, b1_dot, b2_dot, kin.att.mu,
                   _flat(ca, R0), kin.w1, w_tilde, dw1, lyap)
    return attitude_fn, ca.Function("flow", [x_in, g_in], [y])


def _w1_derivatives(ca: Any, o: Any, g: fm.Gains, s: dict[str, Any], x: fm.KinematicInputs,
                    kin: fm.Kinematic, b1_dot: Any) -> tuple[Any, Any]:
    """(w1dot_{1,2}, D_v0 w1) by forward-mode AD of w1 (eqs. 42, 45b)."""
    R0, q1, w = kin.att.R0, s["q1"], s["w"]
    R0_flat = _flat(ca, R0)
    # The flow of w1's arguments, with b2 for b in v0' (eq. 42).
    v0_dot = fm.flow_v0_dot(o, g, x.R, kin.att.mu_norm, x.a_d, s["b2"])
    args = [s["p0"], s["v0"], s["z"], s["b1"], s["R"], s["a_d"], s["j_d"], s["R_d"], s["w_d"]]
    rates = [x.v0, v0_dot, kin.z_dot, b1_dot, _flat(ca, x.R @ ca.skew(w)), x.j_d, s["s_d"],
             _flat(ca, x.R_d @ ca.skew(x.w_d)), s["wdot_d"]]
    arg, rate = ca.vertcat(*args), ca.vertcat(*rates)
    w0 = _vee(ca, R0.T @ _matrix(ca, ca.jtimes(R0_flat, arg, rate)))  # R0's rate on this flow
    q1_dot = fm.error_quaternion_rate(o, q1, R0, w, w0)  # eq. (24)
    w1_dot = ca.jtimes(kin.w1, arg, rate) + ca.jtimes(kin.w1, q1, q1_dot)
    d_r0 = ca.jacobian(R0_flat, s["v0"])
    dq1 = ca.horzcat(*[fm.error_quaternion_rate(o, q1, R0, ca.DM.zeros(3),
                                                _vee(ca, R0.T @ _matrix(ca, d_r0[:, j])))
                       for j in range(3)])
    dv0_w1 = ca.jacobian(kin.w1, s["v0"]) + ca.jacobian(kin.w1, q1) @ dq1
    return w1_dot, dv0_w1


# --- compiled form -------------------------------------------------------------------------

_WRAPPER = """
/* Batched entry points: n evaluations, row i of x, g (stride 0: shared) and out. */
#define BATCH(NAME, SZ_IW, SZ_W) \\
int NAME##_batch(int n, const casadi_real* x, int sx, const casadi_real* g, int sg, \\
                 casadi_real* out, int so) { \\
  const casadi_real* arg[2]; casadi_real* res[1]; \\
  casadi_int iw[SZ_IW + 1]; casadi_real w[SZ_W + 1]; int i; \\
  for (i = 0; i < n; ++i) { \\
    arg[0] = x + (long)i * sx; arg[1] = g + (long)i * sg; res[0] = out + (long)i * so; \\
    if (NAME(arg, res, iw, w, 0)) return 1; \\
  } \\
  return 0; \\
}
"""


def batch_entries(functions: tuple[Any, ...]) -> str:
    """The C of the batched entry points ``<name>_batch`` of ``functions``."""
    return _WRAPPER + "".join(f"BATCH({f.name()}, {f.sz_iw()}, {f.sz_w()})\n" for f in functions)


Call = Any  #: a function (x, g, out) -> None on float64 buffers
Bound = Any  #: a function () -> None evaluating on buffers fixed beforehand


@dataclass(frozen=True)
class Kernel:
    """The law's two functions for one level and saturation, callable on flat float64 buffers.

    ``attitude(x, g, out)`` and ``flow(x, g, out)`` take arrays of shape (NX,), (NG,), (NR1,) /
    (NY,), or (n, NX), (n, NG) or (NG,), (n, NR1) / (n, NY) for n evaluations at once; they write
    ``out`` in place. Arrays must be C-contiguous float64. ``bind_attitude`` / ``bind_flow`` fix
    the buffers once and return a function of no arguments (the cheapest call, for a loop that
    reuses its buffers)."""

    level: str
    saturation: str
    compiled: bool
    attitude: Call
    flow: Call
    bind_attitude: Any
    bind_flow: Any


def ctypes_entry(fn: Any, nx: int, ng: int, nout: int) -> tuple[Call, Any]:
    """``(call, bind)`` of a batched entry point ``fn`` of :func:`batch_entries` taking inputs
    of width ``nx`` and ``ng`` and giving outputs of width ``nout`` (see :class:`Kernel`)."""
    fn.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_int,
                   ctypes.c_void_p, ctypes.c_int]
    fn.restype = ctypes.c_int

    def args(x: np.ndarray, g: np.ndarray, out: np.ndarray) -> tuple:
        _check_buffers(x, g, out, nx, ng, nout)
        n = 1 if x.ndim == 1 else x.shape[0]
        return (n, x.ctypes.data, nx, g.ctypes.data, 0 if g.ndim == 1 else ng, out.ctypes.data,
                nout)

    def call(x: np.ndarray, g: np.ndarray, out: np.ndarray) -> None:
        if fn(*args(x, g, out)):
            raise RuntimeError("the control kernel failed")

    def bind(x: np.ndarray, g: np.ndarray, out: np.ndarray) -> Bound:
        a = args(x, g, out)
        return lambda: fn(*a)

    return call, bind


def _check_buffers(x: np.ndarray, g: np.ndarray, out: np.ndarray, nx: int, ng: int,
                   nout: int) -> None:
    n = 1 if x.ndim == 1 else x.shape[0]
    for name, a, width in (("x", x, nx), ("g", g, ng), ("out", out, nout)):
        if a.dtype != np.float64 or not a.flags.c_contiguous or a.shape[-1] != width:
            raise ValueError(f"kernel buffer {name}: expected C-contiguous float64 of width "
                             f"{width}, got {a.dtype} {a.shape}")
    if (out.ndim == 1 and n != 1) or (out.ndim == 2 and out.shape[0] != n) or (
            g.ndim == 2 and g.shape[0] != n):
        raise ValueError(f"kernel buffers: {n} inputs, gains {g.shape}, outputs {out.shape}")


def _casadi_entry(f: Any) -> tuple[Call, Any]:
    def call(x: np.ndarray, g: np.ndarray, out: np.ndarray) -> None:
        if x.ndim == 1:
            out[:] = np.asarray(f(x, g)).ravel()
            return
        gm = np.broadcast_to(g, (x.shape[0], g.shape[-1]))
        out[:] = np.asarray(f.map(x.shape[0])(x.T, gm.T)).T

    def bind(x: np.ndarray, g: np.ndarray, out: np.ndarray) -> Bound:
        return lambda: call(x, g, out)

    return call, bind


@cache
def load_kernel(level: str, saturation: str = "atan") -> Kernel:
    """The kernel for ``level`` (kinematic or full) and ``saturation`` (atan or tanh): traced
    and generated as C at every first use in a process, compiled when the cache holds no
    verified library of that C (:func:`~gcs_hybrid.control.kernel_cache.compiled_library`),
    on CasADi's virtual machine where nothing can be compiled."""
    if level not in LEVELS:
        raise ValueError(f"controller.level: expected one of {LEVELS}, got {level!r}")
    if saturation not in SATURATIONS:
        raise ValueError(f"gains.saturation: expected one of {SATURATIONS}, got {saturation!r}")
    att, flow = build_functions(level, saturation)
    lib = compiled_library(f"hybrid_{level}_{saturation}", [att, flow],
                           batch_entries((att, flow)))
    if lib is None:
        return Kernel(level, saturation, False, *_pair(_casadi_entry(att), _casadi_entry(flow)))
    return Kernel(level, saturation, True,
                  *_pair(ctypes_entry(lib.attitude_batch, NX, NG, NR1),
                         ctypes_entry(lib.flow_batch, NX, NG, NY)))


def _pair(att: tuple[Call, Any], flow: tuple[Call, Any]) -> tuple[Any, ...]:
    return att[0], flow[0], att[1], flow[1]
