"""The law in interpreted Python with the hand-made forward-mode AD (``autodiff.Jet``): the
independent implementation the compiled kernel is tested against (``tests/test_kernel.py``).

Same signature and result as :func:`.controller.control_law`; built from the modules
that spell each equation out on numpy arrays (``position_loop``, ``desired_attitude``,
``kinematic_level``, ``full_level``, ``hybrid_logic``, ``path_lifting``). Too slow to fly with
(about 0.4 ms per evaluation at the kinematic level, 1.3 ms at the full level on CI's machine).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from gcs_hybrid.control.controller import Command, ControllerState, Evaluation
from gcs_hybrid.control.full_level import FlowInputs, flow_v0_dot, full_level_output, w1_derivatives
from gcs_hybrid.control.hybrid_logic import full_level_jump, kinematic_jump, sign_jump
from gcs_hybrid.control.kinematic_level import (
    AttitudeCommand,
    KinematicTerms,
    attitude_command,
    estimator1_rate,
    kinematic_terms,
    r0_rate_jacobian,
    thrust_rate,
)
from gcs_hybrid.control.params import ControlParams
from gcs_hybrid.control.path_lifting import lift
from gcs_hybrid.control.position_loop import integral_rate, vbar0

_ZERO3 = np.zeros(3)


def _kinematic(P: ControlParams, cmd: AttitudeCommand, p0: np.ndarray, v0: np.ndarray,
               st: ControllerState, R: np.ndarray, ref: Any, h: int,
               q1: np.ndarray) -> KinematicTerms:
    return kinematic_terms(P, cmd, p0, v0, st.z, st.b1, R, ref.a, ref.j, ref.R, ref.w, h, q1)


def _full(P: ControlParams, cmd: AttitudeCommand, p0: np.ndarray, v0: np.ndarray,
          st: ControllerState, R: np.ndarray, w: np.ndarray, ref: Any, h: int, q1: np.ndarray,
          z_dot: np.ndarray, b1_dot: np.ndarray) -> tuple[np.ndarray, ...]:
    x = FlowInputs(p0=p0, v0=v0, z=st.z, b1=st.b1, R=R, a_d=ref.a, j_d=ref.j, R_d=ref.R,
                   w_d=ref.w, v0_dot=flow_v0_dot(P, R, cmd.att.mu_norm, ref.a, st.b2),
                   z_dot=z_dot, b1_dot=b1_dot, w=w, s_d=ref.s, wdot_d=ref.wdot)
    return w1_derivatives(P, x, h, q1)


def control_law(P: ControlParams, t: float, p: np.ndarray, v: np.ndarray, R: np.ndarray,
                w: np.ndarray, ref: Any, st: ControllerState,
                allow_jump: bool = True) -> Evaluation:
    """The hybrid feedback at one instant, as :func:`gcs_hybrid.control.controller.control_law`."""
    p0, v0 = p - ref.p, v - ref.v  # eq. (11)
    cmd = attitude_command(P, p0, v0, st.z, ref.a, ref.R)
    q1, q_hat = lift(st.q_hat, R @ cmd.R0.T, P.alpha)  # eq. (21), (55)
    eta1, eps1 = float(q1[0]), q1[1:]
    omega = r0_rate_jacobian(P, cmd, p0, v0, ref.R)
    h = st.h
    if P.sign_switch:  # the discontinuous baseline: h = sign(eta1), at either level
        jump = allow_jump and bool(sign_jump(h, eta1))
    elif P.level == "kinematic":
        jump = allow_jump and bool(kinematic_jump(h, eta1, P.delta))
    else:
        jump = None  # the full level's rule needs the flow at h
    h = -h if jump else h
    if P.level == "kinematic":
        kin = _kinematic(P, cmd, p0, v0, st, R, ref, h, q1)
        b1_dot = estimator1_rate(P, cmd, omega, h, eps1)
        w1, mu_dot, z_dot = kin.w1, kin.mu_dot, kin.z_dot
        rates, torque, b2_dot, w_tilde = w1, None, _ZERO3, None
    else:
        z_dot = integral_rate(P.pos, p0, v0)
        b1_dot = estimator1_rate(P, cmd, omega, h, eps1)
        w1, w1_dot, dv0_w1, w1_star, mu_dot = _full(P, cmd, p0, v0, st, R, w, ref, h, q1, z_dot,
                                                    b1_dot)
        if jump is None:
            dw1 = 2.0 * cmd.R0.T @ (w1_star + P.kq * h * eps1)
            jump = allow_jump and bool(full_level_jump(h, eta1, P.k, P.delta, w - w1, dw1,
                                                       P.use_v2, P.rise_bound))
            if jump:
                h = -h
                b1_dot = estimator1_rate(P, cmd, omega, h, eps1)
                w1, w1_dot, dv0_w1, w1_star, mu_dot = _full(P, cmd, p0, v0, st, R, w, ref, h,
                                                            q1, z_dot, b1_dot)
        out = full_level_output(P, w, w1, w1_dot, dv0_w1, cmd.R0, h, eps1)
        rates, torque, b2_dot, w_tilde = out.rate_command, out.torque, out.b2_dot, out.w_tilde
    thrust = P.mass * float(cmd.att.mu_norm)  # eq. (13)
    if P.compensate_lag:
        thrust += thrust_rate(P, cmd, mu_dot) / P.lam
    v_lyap = P.kV0 * P.pos.kz * vbar0(P.pos, p0, v0) + 2.0 * P.k * (1.0 - h * eta1)
    if w_tilde is not None:
        v_lyap += 0.5 * w_tilde @ w_tilde
    new_state = replace(st, h=h, q_hat=q_hat, q1=q1, eta1=eta1, lyapunov=float(v_lyap),
                        jumps=st.jumps + int(jump))
    return Evaluation(Command(t, thrust, rates, torque), new_state, z_dot, b1_dot, b2_dot,
                      jump, cmd.mu, cmd.R0, w1)
