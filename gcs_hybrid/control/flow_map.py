"""The smooth part of the hybrid law: the flow maps of both levels (eqs. 11-45), written once
over an array backend, so that one definition gives the compiled kernel (CasADi SX, exact AD and
C code) and can be traced by other AD libraries for comparison.

Everything here is a function of symbols: 3-vectors, 3x3 matrices and scalars of the backend
``ops`` (see :class:`Ops`). The discrete parts of the law (the jumps of h, the path lifting with
memory, the sampled-data integration of z, b1, b2) are not here; they stay in plain Python
(:mod:`.controller`). The time derivatives the full level needs (w1dot_{1,2}, D_v0 w1)
are taken by the backend's AD from :func:`kinematic_w1`, not written by hand.

Frames as everywhere: NED inertial, FRD body; R maps body to NED, R' = R S(w).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

Sym = Any  #: a backend scalar, 3-vector or 3x3 matrix


class Ops(Protocol):
    """The few operations of an array backend the law is written with."""

    def atan(self, x: Sym) -> Sym: ...
    def tanh(self, x: Sym) -> Sym: ...
    def log(self, x: Sym) -> Sym: ...
    def exp(self, x: Sym) -> Sym: ...
    def sqrt(self, x: Sym) -> Sym: ...
    def fabs(self, x: Sym) -> Sym: ...
    def dot(self, a: Sym, b: Sym) -> Sym: ...
    def cross(self, a: Sym, b: Sym) -> Sym: ...
    def outer(self, a: Sym, b: Sym) -> Sym: ...
    def skew(self, a: Sym) -> Sym: ...
    def col(self, m: Sym, i: int) -> Sym: ...
    def sum(self, a: Sym) -> Sym: ...
    def vec(self, *xs: Sym) -> Sym: ...
    def cols_scaled(self, m: Sym, s: Sym) -> Sym: ...  #: m diag(s)
    def eye3(self) -> Sym: ...
    def e3(self) -> Sym: ...


@dataclass(frozen=True)
class Gains:
    """The law's numbers (Section 7 names), symbols or floats: position loop kp, kv, kz, beta and
    the saturation level K; kV0, k, kq, kb1, kb2, kw; mass [kg], gravity [m/s^2], the identified
    lag lam [rad/s], the diagonal inertia J [kg m^2] and the lag-compensation switch (0 or 1)."""

    kp: Sym
    kv: Sym
    kz: Sym
    beta: Sym
    K: Sym
    kV0: Sym
    k: Sym
    kq: Sym
    kb1: Sym
    kb2: Sym
    kw: Sym
    mass: Sym
    grav: Sym
    lam: Sym
    J: Sym
    lag: Sym


@dataclass(frozen=True)
class Saturation:
    """A K-saturation (Definition 1) on the backend, elementwise: ``atan`` (the paper's,
    (2K/pi) atan s) or ``tanh`` (K tanh(s/K))."""

    ops: Ops
    kind: str
    K: Sym

    def __call__(self, s: Sym) -> Sym:
        if self.kind == "atan":
            return (2.0 * self.K / math.pi) * self.ops.atan(s)
        return self.K * self.ops.tanh(s / self.K)

    def deriv(self, s: Sym) -> Sym:
        if self.kind == "atan":
            return (2.0 * self.K / math.pi) / (1.0 + s * s)
        t = self.ops.tanh(s / self.K)
        return 1.0 - t * t

    def integral(self, s: Sym) -> Sym:
        """int_0^s sigma_K (the tanh one as K^2 ln cosh(s/K), overflow-free)."""
        o = self.ops
        if self.kind == "atan":
            return (2.0 * self.K / math.pi) * (s * o.atan(s) - 0.5 * o.log(1.0 + s * s))
        x = o.fabs(s) / self.K
        return self.K * self.K * (x + o.log(1.0 + o.exp(-2.0 * x)) - math.log(2.0))


@dataclass(frozen=True)
class KinematicInputs:
    """What w1 is a function of: p0, v0 (eq. 11), z, b1, the measured R, and the reference
    p_d'', p_d''', R_d, w_d; with q1, the lifted error quaternion of R R0^T (eq. 21)."""

    p0: Sym
    v0: Sym
    z: Sym
    b1: Sym
    R: Sym
    a_d: Sym
    j_d: Sym
    R_d: Sym
    w_d: Sym


@dataclass(frozen=True)
class Attitude:
    """mu (eq. 17) and the commanded attitude R0 (eqs. 15-16) with its ingredients."""

    rt: Sym  #: kp p0 + kv v0
    mu: Sym  #: eq. (17) [m/s^2]
    mu_norm: Sym  #: |mu|
    n: Sym  #: -mu/|mu| = R0 e3
    a: Sym  #: R_d e3
    gamma: Sym  #: a x n (eq. 16)
    c: Sym  #: a . n
    R0: Sym  #: eq. (15)


def attitude(o: Ops, g: Gains, sat: Saturation, x: KinematicInputs) -> Attitude:
    """mu = -Sigma_K(kp p0 + kv v0) - Sigma_K(z) - g e3 + p_d'' and R0 = Rot(a -> n) R_d."""
    rt = g.kp * x.p0 + g.kv * x.v0
    mu = -sat(rt) - sat(x.z) - g.grav * o.e3() + x.a_d  # eq. (17)
    mu_norm = o.sqrt(o.dot(mu, mu))
    n = -mu / mu_norm
    a = o.col(x.R_d, 2)
    gamma = o.cross(a, n)  # eq. (16)
    c = o.dot(a, n)
    S = o.skew(gamma)
    Q = o.eye3() + S + (S @ S) / (1.0 + c)  # eq. (15)
    return Attitude(rt, mu, mu_norm, n, a, gamma, c, Q @ x.R_d)


def vbar0_gradient(g: Gains, s: Sym, ds: Sym, v0: Sym) -> Sym:
    """D_v0(Vbar0)^T of eq. (18) from s = Sigma_K(rt), ds = Sigma_K'(rt)."""
    p11, p12, p22 = g.kv * g.beta / g.kp, -g.beta, g.kp  # P of eq. (18)
    return g.kv * ds * (p11 * s + p12 * v0) + (p12 + g.kv) * s + p22 * v0


def vbar0(o: Ops, g: Gains, sat: Saturation, p0: Sym, v0: Sym) -> Sym:
    """Vbar0 = sum_i 1/2 [s_i, v0_i] P [s_i, v0_i]^T + int_0^{rt_i} sigma_K (eq. 18)."""
    rt = g.kp * p0 + g.kv * v0
    s = sat(rt)
    p11, p12, p22 = g.kv * g.beta / g.kp, -g.beta, g.kp
    quad = p11 * o.dot(s, s) + 2.0 * p12 * o.dot(s, v0) + p22 * o.dot(v0, v0)
    return 0.5 * quad + o.sum(sat.integral(rt))  # eq. (18)


def r0_body_rate(o: Ops, att: Attitude, mu_dot: Sym, R_d: Sym, w_d: Sym) -> Sym:
    """w0 = vee(R0^T R0') [rad/s body] (eq. 23) from mu' (closed form of Rot(a -> n)'s
    quaternion [1 + c, gamma]: w_Q = ((1 + c) gamma' - c' gamma - gamma x gamma') / (1 + c))."""
    n_dot = -(mu_dot - att.n * o.dot(att.n, mu_dot)) / att.mu_norm
    a_dot = R_d @ o.cross(w_d, o.e3())
    gamma_dot = o.cross(a_dot, att.n) + o.cross(att.a, n_dot)
    c_dot = o.dot(a_dot, att.n) + o.dot(att.a, n_dot)
    w_q = ((1.0 + att.c) * gamma_dot - c_dot * att.gamma
           - o.cross(att.gamma, gamma_dot)) / (1.0 + att.c)
    return R_d.T @ w_q + w_d  # eq. (23)


def r0_rate_per_v0_dot(o: Ops, g: Gains, sat: Saturation, att: Attitude, R_d: Sym) -> Sym:
    """Omega = d w0 / d v0' (3x3): w_Q = M n', M = S(a) - (gamma a^T + a gamma^T)/(1 + c),
    n' = -(I - n n^T) mu'/|mu|, and d mu'/d v0' = -kv Sigma_K'(rt) (eq. 25's D_v0 R0)."""
    M = o.skew(att.a) - (o.outer(att.gamma, att.a) + o.outer(att.a, att.gamma)) / (1.0 + att.c)
    d_mu = R_d.T @ ((o.outer(M @ att.n, att.n) - M) / att.mu_norm)
    return o.cols_scaled(d_mu, -g.kv * sat.deriv(att.rt))


@dataclass(frozen=True)
class Kinematic:
    """The kinematic level at one state (eqs. 12b, 17-30)."""

    att: Attitude
    v0_dot: Sym  #: v0' with b1 for b, T = m|mu| (eq. 12b)
    z_dot: Sym  #: z' = kz D_v0(Vbar0)^T
    mu_dot: Sym  #: mu' with b1 for b
    w01: Sym  #: w_{0,1} (eq. 23 with b = b1)
    w1_star: Sym  #: eq. (30)
    w1: Sym  #: eq. (29) [rad/s body]


def kinematic_w1(o: Ops, g: Gains, sat: Saturation, x: KinematicInputs, q1: Sym,
                 h: Sym) -> Kinematic:
    """w1 and its ingredients (eqs. 21-30) for the lifted error quaternion q1 = [eta1, eps1]."""
    att = attitude(o, g, sat, x)
    v0_dot = -o.col(x.R, 2) * att.mu_norm + g.grav * o.e3() - x.a_d + x.b1  # eq. (12b)
    ds = sat.deriv(att.rt)
    grad_v = vbar0_gradient(g, sat(att.rt), ds, x.v0)
    z_dot = g.kz * grad_v  # z' = kz L^T D_v0(Vbar0)^T (after eq. 17)
    mu_dot = -ds * (g.kp * x.v0 + g.kv * v0_dot) - sat.deriv(x.z) * z_dot + x.j_d
    w01 = r0_body_rate(o, att, mu_dot, x.R_d, x.w_d)  # eq. (23), b = b1
    eta1, eps1 = q1[0], q1[1:4]
    g0 = g.kz * grad_v  # D_v0(V0)^T = kz D_v0(Vbar0)^T
    w1_star = (2.0 * g.kV0 / (g.k * h)) * (eta1 * o.cross(att.mu, g0)
                                           - o.cross(att.mu, o.cross(eps1, g0)))  # eq. (30)
    w1 = w01 + att.R0.T @ (-w1_star - g.kq * h * eps1)  # eq. (29)
    return Kinematic(att, v0_dot, z_dot, mu_dot, w01, w1_star, w1)


def b1_rate(o: Ops, g: Gains, sat: Saturation, kin: Kinematic, R_d: Sym, eps1: Sym,
            h: Sym) -> Sym:
    """b1' = 1/2 kb1 k h D_v0(R0)^T Gamma(R0) eps1 (eq. 27) = -kb1 k h Omega^T R0^T eps1."""
    omega = r0_rate_per_v0_dot(o, g, sat, kin.att, R_d)
    return -g.kb1 * g.k * h * (omega.T @ (kin.att.R0.T @ eps1))  # eq. (27)


def flow_v0_dot(o: Ops, g: Gains, R: Sym, mu_norm: Sym, a_d: Sym, b: Sym) -> Sym:
    """v0' = -R e3 |mu| + g e3 - p_d'' + b for the commanded thrust T = m|mu| (eq. 12b)."""
    return -o.col(R, 2) * mu_norm + g.grav * o.e3() - a_d + b  # eq. (12b)


def error_quaternion_rate(o: Ops, q1: Sym, R0: Sym, w: Sym, w0: Sym) -> Sym:
    """q1' = 1/2 Pi(q1) R0 (w - w0) for q1 of R R0^T (eq. 24), Pi(q) = [-eps^T; eta I + S(eps)]."""
    eta, eps = q1[0], q1[1:4]
    u = R0 @ (w - w0)
    return 0.5 * o.vec(-o.dot(eps, u), eta * u + o.cross(eps, u))


@dataclass(frozen=True)
class FullOutput:
    """u (eq. 45a), the torque (eq. 41), the rate command for the first-order vehicle, b2'."""

    w_tilde: Sym
    torque: Sym
    rate_command: Sym
    b2_dot: Sym


def full_level_output(o: Ops, g: Gains, w: Sym, w1: Sym, w1_dot: Sym, dv0_w1: Sym, R0: Sym,
                      eps1: Sym, h: Sym) -> FullOutput:
    """Section 6's law given w1 and its exact derivatives w1dot_{1,2} and D_v0(w1)."""
    w_tilde = w - w1
    u = -g.kw * w_tilde - g.k * h * (R0.T @ eps1)  # eq. (45a)
    w_dot = w1_dot + u  # eq. (43)
    torque = o.cross(w, g.J * w) + g.J * w_dot  # eq. (41), J diagonal (eq. 56 misprints J^-1)
    rate_command = w + w_dot / g.lam  # w' = lam (w_cmd - w) = w1dot_{1,2} + u
    b2_dot = -g.kb2 * (dv0_w1.T @ w_tilde)  # eq. (45b), with kb2 as V2 (eq. 46) needs
    return FullOutput(w_tilde, torque, rate_command, b2_dot)


def thrust(o: Ops, g: Gains, kin: Kinematic) -> Sym:
    """T = m|mu| (eq. 13), plus T'/lam with T' = m mu.mu'/|mu| when lag compensation is on."""
    t_dot = g.mass * o.dot(kin.att.mu, kin.mu_dot) / kin.att.mu_norm
    return g.mass * kin.att.mu_norm + g.lag * t_dot / g.lam  # eq. (13)
