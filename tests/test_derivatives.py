"""Every derivative the controller uses agrees with central differences on random states.

Checked: R0's angular velocity (eq. 23) and its v0 Jacobian (D_v0 R0, eq. 25), the gradient of
Vbar0 (eq. 18), w_{0,1}, w1dot_{1,2} (eq. 42) and D_v0(w1), and the rewritten b1' against the
paper's Gamma form (eq. 27).
"""

from __future__ import annotations

import numpy as np
import pytest

from gcs_hybrid.config import config_from_dict
from gcs_hybrid.full_level import FlowInputs, flow_v0_dot, w1_derivatives
from gcs_hybrid.kinematic_level import (
    attitude_command,
    estimator1_rate,
    kinematic_terms,
    r0_rate_jacobian,
)
from gcs_hybrid.params import ControlParams
from gcs_hybrid.path_lifting import lift
from gcs_hybrid.position_loop import grad_p0_vbar0, grad_v0_vbar0, vbar0
from gcs_hybrid.rotations import quat_from_axis_angle, quat_to_matrix, skew, vee
from tests.randomstates import random_reference, random_state

N_STATES = 100
H = 1e-6


def _expm(w: np.ndarray) -> np.ndarray:
    return quat_to_matrix(quat_from_axis_angle(w))


@pytest.fixture(scope="module")
def params() -> ControlParams:
    return ControlParams.from_config(config_from_dict({}, {"controller.level": "full"}))


def _inputs(P: ControlParams, rng: np.random.Generator) -> FlowInputs:
    ref = random_reference(rng)
    s = random_state(rng)
    p0, v0 = s["p"] - ref.p, s["v"] - ref.v
    z, b1, b2 = rng.normal(scale=0.5, size=(3, 3))
    cmd = attitude_command(P, p0, v0, z, ref.a, ref.R)
    return FlowInputs(p0=p0, v0=v0, z=z, b1=b1, R=s["R"], a_d=ref.a, j_d=ref.j, R_d=ref.R,
                      w_d=ref.w, v0_dot=flow_v0_dot(P, s["R"], cmd.att.mu_norm, ref.a, b2),
                      z_dot=rng.normal(size=3), b1_dot=rng.normal(size=3), w=s["w"], s_d=ref.s,
                      wdot_d=ref.wdot)


def _advance(x: FlowInputs, h: float) -> FlowInputs:
    """The inputs moved by h seconds along their flow (to first order, exactly on SO(3))."""
    return FlowInputs(p0=x.p0 + h * x.v0, v0=x.v0 + h * x.v0_dot, z=x.z + h * x.z_dot,
                      b1=x.b1 + h * x.b1_dot, R=x.R @ _expm(h * x.w), a_d=x.a_d + h * x.j_d,
                      j_d=x.j_d + h * x.s_d, R_d=x.R_d @ _expm(h * x.w_d), w_d=x.w_d + h * x.wdot_d,
                      v0_dot=x.v0_dot, z_dot=x.z_dot, b1_dot=x.b1_dot, w=x.w, s_d=x.s_d,
                      wdot_d=x.wdot_d)


def _w1(P: ControlParams, x: FlowInputs, h: int, q_ref: np.ndarray) -> np.ndarray:
    cmd = attitude_command(P, x.p0, x.v0, x.z, x.a_d, x.R_d)
    q1, _ = lift(q_ref, x.R @ cmd.R0.T, P.alpha)
    return kinematic_terms(P, cmd, x.p0, x.v0, x.z, x.b1, x.R, x.a_d, x.j_d, x.R_d, x.w_d, h,
                           q1).w1


def _q1(P: ControlParams, x: FlowInputs) -> np.ndarray:
    cmd = attitude_command(P, x.p0, x.v0, x.z, x.a_d, x.R_d)
    return lift(None, x.R @ cmd.R0.T, P.alpha)[0]


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b))))


def test_r0_rate_and_v0_jacobian_match_central_differences(params):
    rng = np.random.default_rng(10)
    P = params
    for _ in range(N_STATES):
        x = _inputs(P, rng)
        cmd = attitude_command(P, x.p0, x.v0, x.z, x.a_d, x.R_d)
        q1 = _q1(P, x)
        kin = kinematic_terms(P, cmd, x.p0, x.v0, x.z, x.b1, x.R, x.a_d, x.j_d, x.R_d, x.w_d, 1,
                              q1)
        # dR0/dt along the flow with b1 in v0' (eq. 23): w_{0,1}.
        xb1 = FlowInputs(**{**x.__dict__, "v0_dot": kin.v0_dot, "z_dot": kin.z_dot})
        plus, minus = _advance(xb1, H), _advance(xb1, -H)
        r0p = attitude_command(P, plus.p0, plus.v0, plus.z, plus.a_d, plus.R_d).R0
        r0m = attitude_command(P, minus.p0, minus.v0, minus.z, minus.a_d, minus.R_d).R0
        assert _rel(kin.w01, vee(cmd.R0.T @ (r0p - r0m) / (2 * H))) < 1e-6
        # D_v0(R0): vec(R0 S(Omega e_j)) (eq. 25).
        omega = r0_rate_jacobian(P, cmd, x.p0, x.v0, x.R_d)
        for j in range(3):
            e = np.eye(3)[j] * H
            dR0 = (attitude_command(P, x.p0, x.v0 + e, x.z, x.a_d, x.R_d).R0
                   - attitude_command(P, x.p0, x.v0 - e, x.z, x.a_d, x.R_d).R0) / (2 * H)
            assert _rel(cmd.R0 @ skew(omega[:, j]), dR0) < 1e-6


def test_b1_rate_equals_the_papers_gamma_form(params):
    """b1' = 1/2 kb1 k h D_v0(R0)^T Gamma(R0) eps1 (eq. 27), Gamma(R) = [S(Re1); S(Re2); S(Re3)],
    D_v0(R0) the 9x3 Jacobian of the column-stacked vec(R0)."""
    rng = np.random.default_rng(11)
    P = params
    for _ in range(N_STATES):
        x = _inputs(P, rng)
        h = int(rng.choice([-1, 1]))
        cmd = attitude_command(P, x.p0, x.v0, x.z, x.a_d, x.R_d)
        eps1 = _q1(P, x)[1:]
        D = np.zeros((9, 3))
        for j in range(3):
            e = np.eye(3)[j] * H
            dR0 = (attitude_command(P, x.p0, x.v0 + e, x.z, x.a_d, x.R_d).R0
                   - attitude_command(P, x.p0, x.v0 - e, x.z, x.a_d, x.R_d).R0) / (2 * H)
            D[:, j] = dR0.T.reshape(9)  # vec: columns stacked
        gamma = np.vstack([skew(cmd.R0[:, i]) for i in range(3)])
        paper = 0.5 * P.kb1 * P.k * h * D.T @ gamma @ eps1
        ours = estimator1_rate(P, cmd, r0_rate_jacobian(P, cmd, x.p0, x.v0, x.R_d), h, eps1)
        assert _rel(ours, paper) < 1e-6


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


@pytest.mark.parametrize("h", [1, -1])
def test_w1_dot_and_dv0_w1_match_central_differences(params, h):
    rng = np.random.default_rng(13 + h)
    P = params
    for _ in range(N_STATES):
        x = _inputs(P, rng)
        q1 = _q1(P, x)
        w1, w1_dot, dv0_w1, _, _ = w1_derivatives(P, x, h, q1)
        assert _rel(w1, _w1(P, x, h, q1)) < 1e-12
        fd = (_w1(P, _advance(x, H), h, q1) - _w1(P, _advance(x, -H), h, q1)) / (2 * H)
        assert _rel(w1_dot, fd) < 1e-5
        for j in range(3):
            e = np.eye(3)[j] * H
            xp = FlowInputs(**{**x.__dict__, "v0": x.v0 + e})
            xm = FlowInputs(**{**x.__dict__, "v0": x.v0 - e})
            assert _rel(dv0_w1[:, j], (_w1(P, xp, h, q1) - _w1(P, xm, h, q1)) / (2 * H)) < 1e-5
