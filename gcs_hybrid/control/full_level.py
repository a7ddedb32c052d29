"""Full dynamics level (Section 6, eqs. 41-46): backstepping through the body rate.

w1dot_{1,2} (the time derivative of w1 along the flow, with b2 for b, eq. 42) and D_v0(w1) (R
held fixed) come from forward-mode automatic differentiation of the kinematic level: one pass
with four seed directions, the flow and the three v0 axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs_hybrid.control.autodiff import Jet
from gcs_hybrid.control.kinematic_level import attitude_command, kinematic_terms
from gcs_hybrid.control.params import ControlParams
from gcs_hybrid.control.path_lifting import error_quaternion
from gcs_hybrid.rotations import E3, skew


@dataclass(frozen=True)
class FlowInputs:
    """The state the kinematic level is a function of, and its time derivative.

    Values: p0, v0 (eq. 11), z, b1, R (measured), a_d = p_d'', j_d = p_d''', R_d, w_d.
    Rates along the flow: v0' (with b2), z', b1', w (measured, R' = R S(w)), s_d = p_d'''',
    wdot_d."""

    p0: np.ndarray
    v0: np.ndarray
    z: np.ndarray
    b1: np.ndarray
    R: np.ndarray
    a_d: np.ndarray
    j_d: np.ndarray
    R_d: np.ndarray
    w_d: np.ndarray
    v0_dot: np.ndarray
    z_dot: np.ndarray
    b1_dot: np.ndarray
    w: np.ndarray
    s_d: np.ndarray
    wdot_d: np.ndarray


def _seed(val: np.ndarray, flow: np.ndarray) -> Jet:
    """A Jet whose first tangent is the flow rate and whose three v0 tangents are zero."""
    tan = np.zeros((4,) + val.shape)
    tan[0] = flow
    return Jet(val, tan)


def w1_derivatives(P: ControlParams, x: FlowInputs, h: int,
                   q1: np.ndarray) -> tuple[np.ndarray, ...]:
    """(w1, w1dot_{1,2}, D_v0(w1), w1*, mu') at the state ``x``: w1 and its derivatives exact, by
    forward-mode AD; w1* (eq. 30) and mu' (with b1) are values of the same pass."""
    v0_tan = np.zeros((4, 3))
    v0_tan[0] = x.v0_dot
    v0_tan[1:] = np.eye(3)
    p0 = _seed(x.p0, x.v0)
    v0 = Jet(x.v0, v0_tan)
    z = _seed(x.z, x.z_dot)
    b1 = _seed(x.b1, x.b1_dot)
    R = _seed(x.R, x.R @ skew(x.w))
    a_d = _seed(x.a_d, x.j_d)
    j_d = _seed(x.j_d, x.s_d)
    R_d = _seed(x.R_d, x.R_d @ skew(x.w_d))
    w_d = _seed(x.w_d, x.wdot_d)
    cmd = attitude_command(P, p0, v0, z, a_d, R_d)
    q1_jet = error_quaternion(q1, R, cmd.R0)
    kin = kinematic_terms(P, cmd, p0, v0, z, b1, R, a_d, j_d, R_d, w_d, h, q1_jet)
    w1 = kin.w1
    return w1.val, w1.tan[0], w1.tan[1:].T, kin.w1_star.val, kin.mu_dot.val


def flow_v0_dot(P: ControlParams, R: np.ndarray, mu_norm: float, a_d: np.ndarray,
                b: np.ndarray) -> np.ndarray:
    """v0' = -R e3 |mu| + g e3 - p_d'' + b for the commanded thrust T = m |mu| (eq. 12b)."""
    return -R[:, 2] * mu_norm + P.grav * E3 - a_d + b  # eq. (12b)


@dataclass(frozen=True)
class FullLevelOutput:
    """u (eq. 45a), the torque M (eq. 41), the rate command for the first-order vehicle, b2'."""

    w_tilde: np.ndarray  #: w - w1 [rad/s body]
    u: np.ndarray  #: eq. (45a) [rad/s^2]
    torque: np.ndarray  #: eq. (41) [N m body]
    rate_command: np.ndarray  #: w + (w1dot_{1,2} + u)/lam [rad/s body]
    b2_dot: np.ndarray  #: eq. (45b)


def full_level_output(P: ControlParams, w: np.ndarray, w1: np.ndarray, w1_dot: np.ndarray,
                      dv0_w1: np.ndarray, R0: np.ndarray, h: int,
                      eps1: np.ndarray) -> FullLevelOutput:
    """The control law of Section 6 given w1 and its exact derivatives."""
    w_tilde = w - w1
    u = -P.kw * w_tilde - P.k * h * R0.T @ eps1  # eq. (45a)
    w_dot = w1_dot + u  # eq. (43)
    torque = skew(w) @ P.inertia @ w + P.inertia @ w_dot  # eq. (41) (eq. 56 misprints J^-1)
    rate_command = w + w_dot / P.lam  # w' = lam (w_cmd - w) = w1dot_{1,2} + u
    b2_dot = -P.kb2 * dv0_w1.T @ w_tilde  # eq. (45b), with kb2 as V2 (eq. 46) needs
    return FullLevelOutput(w_tilde, u, torque, rate_command, b2_dot)
