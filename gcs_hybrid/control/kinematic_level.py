"""Attitude kinematics level (Section 5, eqs. 21-31): the angular-velocity command w1.

The functions work on plain arrays and on :class:`.autodiff.Jet` values, so that the
full level can differentiate w1 exactly. All vectors NED unless said body (FRD).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs_hybrid.control.autodiff import column, cross, transpose, value
from gcs_hybrid.control.desired_attitude import (
    DesiredAttitude,
    body_rate,
    body_rate_jacobian_mu,
    desired_attitude,
)
from gcs_hybrid.control.params import ControlParams
from gcs_hybrid.control.position_loop import grad_v0_vbar0_from, virtual_input
from gcs_hybrid.rotations import E3


@dataclass
class AttitudeCommand:
    """mu (eq. 17) and R0 (eq. 15) for the current errors."""

    mu: Any
    att: DesiredAttitude

    @property
    def R0(self) -> Any:
        return self.att.R0


def attitude_command(P: ControlParams, p0: Any, v0: Any, z: Any, a_d: Any,
                     R_d: Any) -> AttitudeCommand:
    """mu (eq. 17) and the commanded attitude R0 (eqs. 15-16)."""
    mu = virtual_input(P.pos, p0, v0, z, a_d, P.grav)
    return AttitudeCommand(mu, desired_attitude(mu, R_d))


@dataclass
class KinematicTerms:
    """Everything the kinematic level computes at one state."""

    v0_dot: Any  #: v0' with b1 for b and the commanded thrust (eq. 12b) [m/s^2]
    grad_v: Any  #: D_v0(Vbar0)^T (eq. 18)
    z_dot: Any  #: z' (after eq. 17)
    mu_dot: Any  #: mu' (with b1 for b)
    w01: Any  #: w_{0,1}: R0's angular velocity with b1 for b (eq. 23 with b = b1) [rad/s body]
    w1_star: Any  #: eq. (30)
    w1: Any  #: the angular-velocity command (eq. 29) [rad/s body]


def kinematic_terms(P: ControlParams, cmd: AttitudeCommand, p0: Any, v0: Any, z: Any, b1: Any,
                    R: Any, a_d: Any, j_d: Any, R_d: Any, w_d: Any, h: int,
                    q1: Any) -> KinematicTerms:
    """w1 and its ingredients, given the lifted error quaternion q1 of R R0^T (eq. 21)."""
    pos = P.pos
    mu = cmd.mu
    v0_dot = -column(R, 2) * cmd.att.mu_norm + P.grav * E3 - a_d + b1  # eq. (12b), T = m|mu|
    rt = pos.kp * p0 + pos.kv * v0
    ds = pos.sat.deriv(rt)
    grad_v = grad_v0_vbar0_from(pos, pos.sat(rt), ds, v0)
    z_dot = pos.kz * grad_v  # z' = kz L^T D_v0(Vbar0)^T (after eq. 17)
    mu_dot = -ds * (pos.kp * v0 + pos.kv * v0_dot) - pos.sat.deriv(z) * z_dot + j_d
    w01 = body_rate(cmd.att, mu_dot, R_d, w_d)  # eq. (23), b = b1
    eta1, eps1 = q1[0], q1[1:]
    g0 = pos.kz * grad_v  # D_v0(V0)^T = kz D_v0(Vbar0)^T
    w1_star = (2.0 * P.kV0 / (P.k * h)) * (eta1 * cross(mu, g0)
                                           - cross(mu, cross(eps1, g0)))  # eq. (30)
    w1 = w01 + transpose(cmd.R0) @ (-w1_star - P.kq * h * eps1)  # eq. (29)
    return KinematicTerms(v0_dot, grad_v, z_dot, mu_dot, w01, w1_star, w1)


def r0_rate_jacobian(P: ControlParams, cmd: AttitudeCommand, p0: np.ndarray, v0: np.ndarray,
                     R_d: np.ndarray) -> np.ndarray:
    """Omega = d w0 / d v0' (3x3): R0's angular velocity per unit v0', so that
    D_v0(R0) e_j = vec(R0 S(Omega e_j)) and w_{0,1} - w0 = Omega b~1 (eq. 25)."""
    rt = P.pos.kp * p0 + P.pos.kv * v0
    return body_rate_jacobian_mu(cmd.att, R_d) * (-P.pos.kv * P.pos.sat.deriv(rt))


def estimator1_rate(P: ControlParams, cmd: AttitudeCommand, omega: np.ndarray, h: int,
                    eps1: np.ndarray) -> np.ndarray:
    """b1' = 1/2 kb1 k h D_v0(R0)^T Gamma(R0) eps1 (eq. 27) = -kb1 k h Omega^T R0^T eps1,
    using Gamma(R0) eps1 = vec(-S(eps1) R0) and <R0 S(a), S(b) R0> = 2 a . R0^T b."""
    return -P.kb1 * P.k * h * omega.T @ (value(cmd.R0).T @ eps1)  # eq. (27)


def thrust_rate(P: ControlParams, cmd: AttitudeCommand, mu_dot: np.ndarray) -> float:
    """T' = m (mu . mu') / |mu| [N/s], the derivative of eq. (13)."""
    return float(P.mass * (value(cmd.mu) @ value(mu_dot)) / value(cmd.att.mu_norm))
