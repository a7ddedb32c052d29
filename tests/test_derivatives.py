"""Every derivative the controller uses agrees with central differences on random states.

Time derivatives are taken along the nominal plant (eqs. 4a-4d) driven by the law's own output,
never along a v0' the law computes itself: p0' = v0, v0' = -R e3 T/m + g e3 - p_d'' + b with
the commanded thrust T, R' = R S(w), z' and b1' as the law gives them, the reference along its
own derivatives. b is the estimate the derivative is defined with: b1 for w_{0,1} (eqs. 22-23),
b2 for w1dot_{1,2} (eq. 42). The states have random nonzero z, b1, b2 and either h.

Checked: the kinematic level's rate command (eq. 29) with R0's rate along that flow and w1*
(eq. 30); D_v0 R0 (eq. 25); the law's b1' against the paper's Gamma form (eq. 27); the gradients
of Vbar0 (eq. 18); w1dot_{1,2} and D_v0(w1) of the full level's differentiation; and the full
level's torque, rate command and b2' (eqs. 41, 43, 45) against the rate of the law's own w1.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from types import SimpleNamespace

import numpy as np
import pytest

from gcs_hybrid.config import config_from_dict
from gcs_hybrid.control.controller import ControllerState, Evaluation, control_law
from gcs_hybrid.control.full_level import FlowInputs, w1_derivatives
from gcs_hybrid.control.kinematic_level import attitude_command, kinematic_terms, r0_rate_jacobian
from gcs_hybrid.control.params import ControlParams
from gcs_hybrid.control.position_loop import grad_p0_vbar0, grad_v0_vbar0, vbar0
from gcs_hybrid.rotations import E3, rotation_from_vector, skew, vee
from tests.randomstates import random_reference, random_state

#: Its module-scoped fixtures are computed once: the whole module on one worker.
pytestmark = pytest.mark.xdist_group("test_derivatives")

N_STATES = 100
H = 1e-6


def _params(level: str) -> ControlParams:
    """The configured gains, no lag compensation: the nominal plant takes T = m |mu| (eq. 13)."""
    return ControlParams.from_config(
        config_from_dict({}, {"controller.level": level, "controller.compensate_lag": False}))


@pytest.fixture(scope="module")
def params() -> ControlParams:
    return _params("full")


@dataclass(frozen=True)
class Point:
    """What the law is a function of: the vehicle's p, v, R, w, the reference sample and the
    controller's state (z, b1, b2, h, the lift's memory)."""

    p: np.ndarray
    v: np.ndarray
    R: np.ndarray
    w: np.ndarray
    ref: SimpleNamespace
    st: ControllerState

    @property
    def p0(self) -> np.ndarray:
        return self.p - self.ref.p

    @property
    def v0(self) -> np.ndarray:
        return self.v - self.ref.v


def _law(P: ControlParams, x: Point) -> Evaluation:
    """The flow map at x with x's h (no jump)."""
    return control_law(P, 0.0, x.p, x.v, x.R, x.w, x.ref, x.st, allow_jump=False)


def _random_point(P: ControlParams, rng: np.random.Generator, h: int) -> Point:
    """A random state with nonzero z, b1, b2; the lift's memory is the q1 it gives, so that
    points nearby lift q1 with the same sign."""
    s = random_state(rng)
    z, b1, b2 = rng.normal(scale=0.5, size=(3, 3))
    x = Point(s["p"], s["v"], s["R"], s["w"], random_reference(rng),
              ControllerState(h=h, z=z, b1=b1, b2=b2))
    return replace(x, st=_law(P, x).state)


def _plant_v_dot(P: ControlParams, x: Point, thrust: float, b: np.ndarray) -> np.ndarray:
    """v' = -R e3 T/m + g e3 + b (eq. 4b)."""
    return -x.R[:, 2] * thrust / P.mass + P.grav * E3 + b


def _moved(P: ControlParams, x: Point, b: np.ndarray, dt: float) -> Point:
    """x moved by dt seconds, to first order, along the nominal plant driven by the law's thrust
    with the disturbance b, z' and b1' the law's, R' = R S(w), the reference along its rates."""
    ev = _law(P, x)
    r = x.ref
    ref = SimpleNamespace(t=r.t + dt, p=r.p + dt * r.v, v=r.v + dt * r.a, a=r.a + dt * r.j,
                          j=r.j + dt * r.s, s=r.s, R=r.R @ rotation_from_vector(dt * r.w),
                          w=r.w + dt * r.wdot, wdot=r.wdot)
    st = replace(x.st, z=x.st.z + dt * ev.z_dot, b1=x.st.b1 + dt * ev.b1_dot)
    return Point(x.p + dt * x.v, x.v + dt * _plant_v_dot(P, x, ev.command.thrust, b),
                 x.R @ rotation_from_vector(dt * x.w), x.w, ref, st)


def _rate(P: ControlParams, f, x: Point, b: np.ndarray) -> np.ndarray:
    """d/dt f(x) along the plant flow with the disturbance b (central difference)."""
    return (f(_moved(P, x, b, H)) - f(_moved(P, x, b, -H))) / (2 * H)


def _r0(P: ControlParams, x: Point) -> np.ndarray:
    return _law(P, x).R0


def _v0_derivative(P: ControlParams, f, x: Point) -> np.ndarray:
    """D_v0 f at x, R and everything else held (central differences, one column per axis)."""
    cols = []
    for j in range(3):
        e = np.eye(3)[j] * H
        cols.append((f(replace(x, v=x.v + e)) - f(replace(x, v=x.v - e))) / (2 * H))
    return np.stack(cols, axis=-1)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b))))


@pytest.mark.parametrize("h", [1, -1])
def test_kinematic_rate_command_is_eq29_with_r0s_rate_along_the_plant_flow(h):
    """w1 = w_{0,1} + R0^T (-w1* - kq h eps1) (eq. 29): w_{0,1} = vee(R0^T R0') along the plant
    flow with b1 for b (eqs. 22-23), w1* = (2 kV0 / (k h)) (eta1 S(mu) - S(mu) S(eps1))
    D_v0(V0)^T, D_v0(V0) = kz D_v0(Vbar0) (eq. 30)."""
    P = _params("kinematic")
    rng = np.random.default_rng(9 + h)
    for _ in range(N_STATES):
        x = _random_point(P, rng, h)
        ev = _law(P, x)
        w01 = vee(ev.R0.T @ _rate(P, lambda y: _r0(P, y), x, x.st.b1))
        eta1, eps1, mu = ev.state.eta1, ev.state.q1[1:], ev.mu
        g0 = P.pos.kz * grad_v0_vbar0(P.pos, x.p0, x.v0)
        w1_star = (2 * P.kV0 / (P.k * h)) * (eta1 * np.cross(mu, g0)
                                             - np.cross(mu, np.cross(eps1, g0)))
        expected = w01 + ev.R0.T @ (-w1_star - P.kq * h * eps1)
        rates = ev.command.body_rates
        assert _rel(rates, expected) < 1e-6, (
            f"rate command {rates} != eq. (29) {expected} with R0's rate along the plant flow "
            f"(b1 = {x.st.b1.round(3)})")
        assert np.array_equal(ev.w1, ev.command.body_rates)


def test_r0_v0_jacobian_matches_central_differences():
    """D_v0(R0) e_j = vec(R0 S(Omega e_j)) (eq. 25), Omega = r0_rate_jacobian."""
    P = _params("kinematic")  # R0 is the same at both levels
    rng = np.random.default_rng(10)
    for _ in range(N_STATES):
        x = _random_point(P, rng, 1)
        cmd = attitude_command(P, x.p0, x.v0, x.st.z, x.ref.a, x.ref.R)
        omega = r0_rate_jacobian(P, cmd, x.p0, x.v0, x.ref.R)
        dR0 = _v0_derivative(P, lambda y: _r0(P, y), x)
        for j in range(3):
            assert _rel(cmd.R0 @ skew(omega[:, j]), dR0[..., j]) < 1e-6


@pytest.mark.parametrize("level", ["kinematic", "full"])
def test_b1_rate_equals_the_papers_gamma_form(level):
    """b1' = 1/2 kb1 k h D_v0(R0)^T Gamma(R0) eps1 (eq. 27), Gamma(R) = [S(Re1); S(Re2); S(Re3)],
    D_v0(R0) the 9x3 Jacobian of the column-stacked vec(R0)."""
    P = _params(level)
    rng = np.random.default_rng(11)
    for _ in range(N_STATES):
        x = _random_point(P, rng, int(rng.choice([-1, 1])))
        ev = _law(P, x)
        D = _v0_derivative(P, lambda y: _r0(P, y), x).transpose(1, 0, 2).reshape(9, 3)
        gamma = np.vstack([skew(ev.R0[:, i]) for i in range(3)])
        paper = 0.5 * P.kb1 * P.k * x.st.h * D.T @ gamma @ ev.state.q1[1:]
        assert _rel(ev.b1_dot, paper) < 1e-6


def test_vbar0_gradients_match_central_differences(params):
    rng = np.random.default_rng(12)
    g = params.pos
    for _ in range(N_STATES):
        p0, v0 = rng.normal(scale=2.0, size=(2, 3))
        for grad, which in ((grad_v0_vbar0(g, p0, v0), 1), (grad_p0_vbar0(g, p0, v0), 0)):
            fd = np.zeros(3)
            for j in range(3):
                e = np.eye(3)[j] * H
                args_p = [p0 + e, v0] if which == 0 else [p0, v0 + e]
                args_m = [p0 - e, v0] if which == 0 else [p0, v0 - e]
                fd[j] = (vbar0(g, *args_p) - vbar0(g, *args_m)) / (2 * H)
            assert _rel(grad, fd) < 1e-6


def _kinematic_w1(P: ControlParams, x: Point) -> np.ndarray:
    """w1 (eq. 29) from the kinematic level's own function, q1 lifted with x's memory."""
    ev = _law(P, x)
    cmd = attitude_command(P, x.p0, x.v0, x.st.z, x.ref.a, x.ref.R)
    r = x.ref
    return kinematic_terms(P, cmd, x.p0, x.v0, x.st.z, x.st.b1, x.R, r.a, r.j, r.R, r.w,
                           x.st.h, ev.state.q1).w1


@pytest.mark.parametrize("h", [1, -1])
def test_w1_dot_and_dv0_w1_match_central_differences(params, h):
    """The forward-mode differentiation of w1: w1dot_{1,2} along the plant flow with b2 for b
    (eq. 42) and D_v0(w1) with R held."""
    rng = np.random.default_rng(13 + h)
    P = params
    for _ in range(N_STATES):
        x = _random_point(P, rng, h)
        ev = _law(P, x)
        r, st = x.ref, x.st
        flow = FlowInputs(p0=x.p0, v0=x.v0, z=st.z, b1=st.b1, R=x.R, a_d=r.a, j_d=r.j, R_d=r.R,
                          w_d=r.w, v0_dot=_plant_v_dot(P, x, ev.command.thrust, st.b2) - r.a,
                          z_dot=ev.z_dot, b1_dot=ev.b1_dot, w=x.w, s_d=r.s, wdot_d=r.wdot)
        w1, w1_dot, dv0_w1, _, _ = w1_derivatives(P, flow, h, ev.state.q1)
        assert _rel(w1, _kinematic_w1(P, x)) < 1e-12
        assert _rel(w1_dot, _rate(P, lambda y: _kinematic_w1(P, y), x, st.b2)) < 1e-5
        assert _rel(dv0_w1, _v0_derivative(P, lambda y: _kinematic_w1(P, y), x)) < 1e-5


@pytest.mark.parametrize("h", [1, -1])
def test_full_level_asks_for_the_rate_of_w1_along_the_plant_flow_with_b2(params, h):
    """The torque M (eq. 41) gives w' = J^-1 (M - w x J w) = w1dot_{1,2} + u (eq. 43), the rate
    command w + (w1dot_{1,2} + u)/lam gives the same w' to the first-order vehicle, and
    b2' = -kb2 D_v0(w1)^T w~ (eq. 45b); w1dot_{1,2} is the rate of the law's w1 along the plant
    flow with b2 for b, u = -kw w~ - k h R0^T eps1 (eq. 45a), w~ = w - w1."""
    rng = np.random.default_rng(15 + h)
    P = params
    J = P.inertia
    for _ in range(N_STATES):
        x = _random_point(P, rng, h)
        ev = _law(P, x)
        w1_dot = _rate(P, lambda y: _law(P, y).w1, x, x.st.b2)
        w_tilde = x.w - ev.w1
        u = -P.kw * w_tilde - P.k * h * ev.R0.T @ ev.state.q1[1:]
        w_dot = np.linalg.solve(J, ev.command.torque - np.cross(x.w, J @ x.w))
        assert _rel(w_dot, w1_dot + u) < 1e-5, (
            f"the torque gives w' = {w_dot}, w1's rate along the plant flow + u = {w1_dot + u} "
            f"(b2 = {x.st.b2.round(3)})")
        lag_w_dot = P.lam * (ev.command.body_rates - x.w)
        assert _rel(lag_w_dot, w1_dot + u) < 1e-5, (
            f"the rate command gives w' = {lag_w_dot}, w1's rate along the plant flow + u = "
            f"{w1_dot + u} (b2 = {x.st.b2.round(3)})")
        dv0_w1 = _v0_derivative(P, lambda y: _law(P, y).w1, x)
        assert _rel(ev.b2_dot, -P.kb2 * dv0_w1.T @ w_tilde) < 1e-5
