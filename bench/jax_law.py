"""The law's two kernel functions (attitude, flow) in JAX, for the AD-library comparison of
:mod:`bench.bench_ad_backends` only: the product's kernel is CasADi's
(:mod:`gcs_hybrid.control.kernel`).

Built from the same definition, :mod:`gcs_hybrid.control.flow_map`, with a JAX
:class:`~gcs_hybrid.control.flow_map.Ops` on arrays of shape (3,) and (3, 3), on the kernel's flat
layouts (``x``: INPUTS, ``g``: GAINS, ``y``: OUTPUTS, matrices row-major). The full level's
w1dot_{1,2} and D_v0 w1 are taken by ``jax.jvp`` / ``jax.jacfwd`` as ``kernel._w1_derivatives``
takes them with CasADi: w1 as a function of its kinematic arguments and of q1, q1 itself moving
with R and R0 through q1' = 1/2 Pi(q1) R0 (w - w0) (eq. 24). Float64 throughout.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp

from gcs_hybrid.control import flow_map as fm
from gcs_hybrid.control.kernel import GAINS, INPUTS, LEVELS, SATURATIONS

jax.config.update("jax_enable_x64", True)

Array = jax.Array
Fields = dict[str, Array]
#: The arguments w1 is differentiated in (flat R and R_d, as the CasADi kernel's ``arg``).
W1_ARGS = ("p0", "v0", "z", "b1", "R", "a_d", "j_d", "R_d", "w_d")


class JaxOps:
    """:class:`~gcs_hybrid.control.flow_map.Ops` on jax.numpy arrays: scalars, (3,), (3, 3)."""

    atan = staticmethod(jnp.arctan)
    tanh = staticmethod(jnp.tanh)
    log = staticmethod(jnp.log)
    exp = staticmethod(jnp.exp)
    sqrt = staticmethod(jnp.sqrt)
    fabs = staticmethod(jnp.abs)
    dot = staticmethod(jnp.dot)
    cross = staticmethod(jnp.cross)
    outer = staticmethod(jnp.outer)
    sum = staticmethod(jnp.sum)

    @staticmethod
    def skew(a: Array) -> Array:
        """S(a), S(a) b = a x b."""
        return jnp.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])

    @staticmethod
    def col(m: Array, i: int) -> Array:
        """Column i of m."""
        return m[:, i]

    @staticmethod
    def vec(*xs: Array) -> Array:
        """Scalars and vectors stacked into one vector."""
        return jnp.concatenate([jnp.atleast_1d(x) for x in xs])

    @staticmethod
    def cols_scaled(m: Array, s: Array) -> Array:
        """m diag(s)."""
        return m * s

    @staticmethod
    def eye3() -> Array:
        """The 3x3 identity."""
        return jnp.eye(3)

    @staticmethod
    def e3() -> Array:
        """[0, 0, 1]."""
        return jnp.array([0.0, 0.0, 1.0])


OPS = JaxOps()


def _fields(v: Array, layout: tuple[tuple[str, int], ...]) -> Fields:
    """The named parts of a flat vector (fields of size 1 as scalars)."""
    out, i = {}, 0
    for name, n in layout:
        out[name] = v[i] if n == 1 else v[i:i + n]
        i += n
    return out


def _vee(m: Array) -> Array:
    return 0.5 * jnp.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])


def _inputs(a: Fields) -> fm.KinematicInputs:
    """w1's arguments (``W1_ARGS``, R and R_d row-major flat) as flow_map's inputs."""
    return fm.KinematicInputs(a["p0"], a["v0"], a["z"], a["b1"], a["R"].reshape(3, 3), a["a_d"],
                              a["j_d"], a["R_d"].reshape(3, 3), a["w_d"])


def _attitude(x: Array, gv: Array, saturation: str) -> Array:
    """R R0^T row-major (eq. 21)."""
    s, g = _fields(x, INPUTS), fm.Gains(**_fields(gv, GAINS))
    xi = _inputs(s)
    return (xi.R @ fm.attitude(OPS, g, fm.Saturation(OPS, saturation, g.K), xi).R0.T).ravel()


def _flow(x: Array, gv: Array, level: str, saturation: str) -> Array:
    """The kernel's ``flow`` (OUTPUTS), as ``kernel.build_functions`` defines it."""
    s, g = _fields(x, INPUTS), fm.Gains(**_fields(gv, GAINS))
    sat = fm.Saturation(OPS, saturation, g.K)
    xi = _inputs(s)
    q1, h, w = s["q1"], s["h"], s["w"]
    kin = fm.kinematic_w1(OPS, g, sat, xi, q1, h)
    R0 = kin.att.R0
    eta1, eps1 = q1[0], q1[1:4]
    b1_dot = fm.b1_rate(OPS, g, sat, kin, xi.R_d, eps1, h)
    lyap = g.kV0 * g.kz * fm.vbar0(OPS, g, sat, xi.p0, xi.v0) + 2.0 * g.k * (1.0 - h * eta1)
    zero3 = jnp.zeros(3)
    if level == "kinematic":
        rates, torque, b2_dot, w_tilde, dw1 = kin.w1, zero3, zero3, zero3, zero3
    else:
        w1_dot, dv0_w1 = _w1_derivatives(g, sat, s, kin, b1_dot)
        out = fm.full_level_output(OPS, g, w, kin.w1, w1_dot, dv0_w1, R0, eps1, h)
        rates, torque, b2_dot, w_tilde = out.rate_command, out.torque, out.b2_dot, out.w_tilde
        dw1 = 2.0 * R0.T @ (kin.w1_star + g.kq * h * eps1)
        lyap = lyap + 0.5 * jnp.dot(w_tilde, w_tilde)
    return OPS.vec(fm.thrust(OPS, g, kin), rates, torque, kin.z_dot, b1_dot, b2_dot, kin.att.mu,
                 R0.ravel(), kin.w1, w_tilde, dw1, lyap)


def _w1_derivatives(g: fm.Gains, sat: fm.Saturation, s: Fields, kin: fm.Kinematic,
                    b1_dot: Array) -> tuple[Array, Array]:
    """(w1dot_{1,2}, D_v0 w1) by forward-mode AD of w1 (eqs. 42, 45b), as the CasADi kernel."""
    R0, q1, w, h = kin.att.R0, s["q1"], s["w"], s["h"]
    args = {name: s[name] for name in W1_ARGS}
    R, R_d = args["R"].reshape(3, 3), args["R_d"].reshape(3, 3)

    def r0(a: Fields) -> Array:
        return fm.attitude(OPS, g, sat, _inputs(a)).R0

    def w1(a: Fields, q: Array) -> Array:
        return fm.kinematic_w1(OPS, g, sat, _inputs(a), q, h).w1

    # The flow of w1's arguments, with b2 for b in v0' (eq. 42).
    v0_dot = fm.flow_v0_dot(OPS, g, R, kin.att.mu_norm, s["a_d"], s["b2"])
    rate = {"p0": s["v0"], "v0": v0_dot, "z": kin.z_dot, "b1": b1_dot,
            "R": (R @ OPS.skew(w)).ravel(), "a_d": s["j_d"], "j_d": s["s_d"],
            "R_d": (R_d @ OPS.skew(s["w_d"])).ravel(), "w_d": s["wdot_d"]}
    w0 = _vee(R0.T @ jax.jvp(r0, (args,), (rate,))[1])  # R0's rate on this flow
    q1_dot = fm.error_quaternion_rate(OPS, q1, R0, w, w0)  # eq. (24)
    w1_dot = jax.jvp(w1, (args, q1), (rate, q1_dot))[1]  # along (arg, q1) at once

    def with_v0(v0: Array) -> Fields:
        return {**args, "v0": v0}

    d_r0 = jax.jacfwd(lambda v0: r0(with_v0(v0)))(s["v0"])  # (3, 3, 3): dR0 / dv0_j
    dq1 = jnp.stack([fm.error_quaternion_rate(OPS, q1, R0, jnp.zeros(3), _vee(R0.T @ d_r0[..., j]))
                     for j in range(3)], axis=1)
    dv0_w1 = (jax.jacfwd(lambda v0: w1(with_v0(v0), q1))(s["v0"])
              + jax.jacfwd(lambda q: w1(args, q))(q1) @ dq1)
    return w1_dot, dv0_w1


JaxFn = Callable[[Array, Array], Array]


@dataclass(frozen=True)
class JaxLaw:
    """The law for one level and saturation, jitted: ``attitude(x, g) -> (NR1,)`` and
    ``flow(x, g) -> (NY,)`` on flat float64 arrays; ``flow_batch(x, g)`` on x of shape (n, NX)
    with g shared (``jax.vmap``), -> (n, NY)."""

    level: str
    saturation: str
    attitude: JaxFn
    flow: JaxFn
    flow_batch: JaxFn


def jax_law(level: str, saturation: str = "atan") -> JaxLaw:
    """The jitted JAX law at ``level`` with ``saturation`` (compiled on first call)."""
    if level not in LEVELS or saturation not in SATURATIONS:
        raise ValueError(f"expected a level of {LEVELS} and a saturation of {SATURATIONS}, "
                         f"got {level!r}, {saturation!r}")
    flow = partial(_flow, level=level, saturation=saturation)
    return JaxLaw(level, saturation, jax.jit(partial(_attitude, saturation=saturation)),
                  jax.jit(flow), jax.jit(jax.vmap(flow, in_axes=(0, None))))
