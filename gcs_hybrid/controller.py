"""The hybrid controller: :func:`control_law` (pure) and :class:`HybridController` (its
sampled-data shell, ``update(t, p, v, R, w, ref) -> Command``).

Inputs are NED / FRD and SI: position p [m], velocity v [m/s], attitude R (body -> NED), body
rate w [rad/s], and a reference sample (p_d and four derivatives, R_d, w_d, wdot_d).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .config import Config
from .full_level import FlowInputs, flow_v0_dot, full_level_output, w1_derivatives
from .hybrid_logic import full_level_jump, kinematic_jump
from .kinematic_level import (
    AttitudeCommand,
    KinematicTerms,
    attitude_command,
    estimator1_rate,
    kinematic_terms,
    r0_rate_jacobian,
    thrust_rate,
)
from .params import ControlParams
from .path_lifting import lift
from .position_loop import integral_rate, vbar0
from .rotations import check_rotation

_ZERO3 = np.zeros(3)


@dataclass(frozen=True)
class ControllerState:
    """The controller's own state x_c = (z, h, b1, b2, q_hat) (Section 6) and what it last saw.

    ``lyapunov`` is the part of V1 (eq. 31) or V2 (eq. 46) that does not need the unknown b:
    kV0 kz Vbar0 + 2k (1 - h eta1) (+ 1/2 |w~|^2 at the full level); None before the first update.
    """

    h: int
    z: np.ndarray = field(default_factory=lambda: np.zeros(3))
    b1: np.ndarray = field(default_factory=lambda: np.zeros(3))
    b2: np.ndarray = field(default_factory=lambda: np.zeros(3))
    q_hat: np.ndarray | None = None
    q1: np.ndarray | None = None
    eta1: float = math.nan
    lyapunov: float | None = None
    jumps: int = 0


@dataclass(frozen=True)
class Command:
    """What to send: collective thrust [N], body-rate command [rad/s FRD], torque [N m FRD]
    (full level only; None at the kinematic level)."""

    t: float
    thrust: float
    body_rates: np.ndarray
    torque: np.ndarray | None


@dataclass(frozen=True)
class Evaluation:
    """One evaluation of the control law: the command, the state after any jump of h, and the
    flow of the controller's continuous states (z', b1', b2')."""

    command: Command
    state: ControllerState
    z_dot: np.ndarray
    b1_dot: np.ndarray
    b2_dot: np.ndarray
    jumped: bool
    mu: np.ndarray
    R0: np.ndarray
    w1: np.ndarray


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
    """The hybrid feedback at one instant (pure: no clock, no integration of z, b1, b2).

    With ``allow_jump=False`` it evaluates the flow map with the current h even in the jump set
    (for analysis: the value of V just before a jump)."""
    p0, v0 = p - ref.p, v - ref.v  # eq. (11)
    cmd = attitude_command(P, p0, v0, st.z, ref.a, ref.R)
    q1, q_hat = lift(st.q_hat, R @ cmd.R0.T, P.alpha)  # eq. (21), (55)
    eta1, eps1 = float(q1[0]), q1[1:]
    omega = r0_rate_jacobian(P, cmd, p0, v0, ref.R)
    h = st.h
    if P.level == "kinematic":
        jump = allow_jump and kinematic_jump(h, eta1, P.delta)
        h = -h if jump else h
        kin = _kinematic(P, cmd, p0, v0, st, R, ref, h, q1)
        b1_dot = estimator1_rate(P, cmd, omega, h, eps1)
        w1, mu_dot, z_dot = kin.w1, kin.mu_dot, kin.z_dot
        rates, torque, b2_dot, w_tilde = w1, None, _ZERO3, None
    else:
        z_dot = integral_rate(P.pos, p0, v0)
        b1_dot = estimator1_rate(P, cmd, omega, h, eps1)
        w1, w1_dot, dv0_w1, w1_star, mu_dot = _full(P, cmd, p0, v0, st, R, w, ref, h, q1, z_dot,
                                                    b1_dot)
        dw1 = 2.0 * cmd.R0.T @ (w1_star + P.kq * h * eps1)
        jump = allow_jump and full_level_jump(h, eta1, P.k, P.delta, w - w1, dw1)
        if jump:
            h = -h
            b1_dot = estimator1_rate(P, cmd, omega, h, eps1)
            w1, w1_dot, dv0_w1, w1_star, mu_dot = _full(P, cmd, p0, v0, st, R, w, ref, h, q1,
                                                        z_dot, b1_dot)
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


def _vector(name: str, x: Any) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected 3 finite numbers, got {x!r}")
    return a


class HybridController:
    """Sampled-data hybrid controller. ``update`` integrates z, b1, b2 from the previous call's
    flow (zero-order hold over the timestamps it is given) and evaluates the control law."""

    def __init__(self, cfg: Config, h0: int | None = None) -> None:
        self.params = ControlParams.from_config(cfg)
        h = cfg.controller.h0 if h0 is None else h0
        if h not in (-1, 1):
            raise ValueError(f"h0: expected +1 or -1, got {h!r}")
        self._state = ControllerState(h=h)
        self._last: Evaluation | None = None

    @property
    def state(self) -> ControllerState:
        return self._state

    @property
    def last(self) -> Evaluation | None:
        """The last evaluation (command, flow of the states, mu, R0, w1), or None."""
        return self._last

    def update(self, t: float, p: Any, v: Any, R: Any, w: Any, ref: Any) -> Command:
        """The command for time ``t`` [s] from the state (p, v, R, w) and the reference sample."""
        if not math.isfinite(t):
            raise ValueError(f"t: expected a finite time, got {t!r}")
        p, v, w = _vector("p", p), _vector("v", v), _vector("w", w)
        R = np.asarray(R, dtype=float)
        check_rotation(R, "R")
        st = self._state
        if self._last is not None:
            dt = t - self._last.command.t
            if dt <= 0:
                raise ValueError(f"t: expected a time after the previous update "
                                 f"({self._last.command.t!r} s), got {t!r}")
            last = self._last
            st = replace(st, z=st.z + dt * last.z_dot, b1=st.b1 + dt * last.b1_dot,
                         b2=st.b2 + dt * last.b2_dot)
        ev = control_law(self.params, t, p, v, R, w, ref, st)
        self._state, self._last = ev.state, ev
        return ev.command
