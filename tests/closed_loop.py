"""The nominal closed loop in continuous time, for the Lyapunov checks.

Nominal model (NOTES.md, "Checks that decide"): no saturation, no actuator lag, L = I, a known
constant b. Kinematic level: the vehicle's body rate is w1 (R' = R S(w1)). Full level: the torque
plant (4d) driven by M of eq. (41), which gives w' = w1dot_{1,2} + u. The controller's states z,
b1, b2 flow with it; RK4 integrates everything, and h jumps between steps when the controller
says so (its memory q_hat too).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from gcs_hybrid.control.controller import ControllerState, Evaluation, LawEvaluator
from gcs_hybrid.control.params import ControlParams
from gcs_hybrid.control.position_loop import v0_lyapunov
from gcs_hybrid.rotations import E3, pi_matrix, quat_to_matrix, skew


@dataclass
class Loop:
    """Closed-loop state X = (p, v, q, w, z, b1, b2) and the controller's discrete state."""

    P: ControlParams
    ref: object
    b: np.ndarray
    X: np.ndarray
    st: ControllerState
    t: float = 0.0
    #: settle()'s evaluation and the (t, X, st) it holds for: step() reuses it as its first stage.
    _settled: tuple[float, np.ndarray, ControllerState, Evaluation] | None = field(
        default=None, repr=False)
    _law: LawEvaluator | None = field(default=None, repr=False)

    def _eval(self, t: float, X: np.ndarray, allow_jump: bool = True) -> Evaluation:
        q = X[6:10] / np.linalg.norm(X[6:10])
        st = replace(self.st, z=X[13:16], b1=X[16:19], b2=X[19:22])
        if self._law is None:  # control_law builds one per call: the same law, its buffers kept
            self._law = LawEvaluator(self.P)
        return self._law.evaluate(t, X[0:3], X[3:6], quat_to_matrix(q), X[10:13], self.ref(t), st,
                                  allow_jump)

    def rate(self, t: float, X: np.ndarray, allow_jump: bool = True,
             ev: Evaluation | None = None) -> tuple[np.ndarray, Evaluation]:
        """dX/dt of the nominal closed loop and the law's evaluation at (t, X) (``ev`` if given).
        With ``allow_jump=False`` the flow map keeps the current h even in the jump set."""
        ev = self._eval(t, X, allow_jump) if ev is None else ev
        P = self.P
        q, w = X[6:10] / np.linalg.norm(X[6:10]), X[10:13]
        R = quat_to_matrix(q)
        if P.level == "kinematic":
            w_body, w_dot = ev.command.body_rates, np.zeros(3)
        else:
            J = P.inertia
            w_body = w
            w_dot = np.linalg.solve(J, ev.command.torque - skew(w) @ J @ w)  # eq. (4d)
        v_dot = -R[:, 2] * ev.command.thrust / P.mass + P.grav * E3 + self.b  # eq. (4b)
        return np.concatenate([X[3:6], v_dot, 0.5 * pi_matrix(q) @ w_body, w_dot, ev.z_dot,
                               ev.b1_dot, ev.b2_dot]), ev

    def lyapunov(self, t: float, X: np.ndarray, ev: Evaluation) -> float:
        """V1 (eq. 31) or V2 (eq. 46) with the true b."""
        P, r, st = self.P, self.ref(t), ev.state
        b1t, b2t = X[16:19] - self.b, X[19:22] - self.b
        value = (P.kV0 * v0_lyapunov(P.pos, X[0:3] - r.p, X[3:6] - r.v, X[13:16], self.b)
                 + 2.0 * P.k * (1.0 - st.h * st.eta1) + b1t @ b1t / (2.0 * P.kb1))
        if P.level == "full":
            wt = X[10:13] - ev.w1
            value += 0.5 * wt @ wt + b2t @ b2t / (2.0 * P.kb2)
        return float(value)

    def settle(self) -> tuple[Evaluation, float | None]:
        """Apply any jump due at the current state; return the evaluation after it and the change
        of V across the jump (None when there was none)."""
        ev = self._eval(self.t, self.X)
        if ev.jumped:
            before = self.lyapunov(self.t, self.X, self._eval(self.t, self.X, allow_jump=False))
            self.st = ev.state
            self._settled = (self.t, self.X, self.st, ev)
            return ev, self.lyapunov(self.t, self.X, ev) - before
        self.st = ev.state
        self._settled = (self.t, self.X, self.st, ev)
        return ev, None

    def anchor(self) -> Evaluation:
        """The flow map at the current state with the current h (no jump), keeping the path
        lifting's memory from it so that evaluations nearby lift q1 with the same sign."""
        ev = self._eval(self.t, self.X, allow_jump=False)
        self.st = ev.state
        return ev

    def _settled_here(self) -> Evaluation | None:
        """settle()'s evaluation if t, X and st are still the ones it was made at. It is the flow
        map there: after a jump the law does not jump back (the jump rules have hysteresis), and
        a re-anchored lift memory lifts the same q1."""
        if self._settled is None:
            return None
        t, X, st, ev = self._settled
        return ev if (t == self.t and X is self.X and st is self.st) else None

    def step(self, dt: float, allow_jump: bool = True) -> None:
        """One RK4 step of ``dt`` seconds (negative: backwards). With ``allow_jump=False`` every
        stage keeps the current h; otherwise a stage in the jump set uses the law's flipped h."""
        t, X, j = self.t, self.X, allow_jump
        k1, _ = self.rate(t, X, j, self._settled_here() if j else None)
        k2, _ = self.rate(t + dt / 2, X + dt / 2 * k1, j)
        k3, _ = self.rate(t + dt / 2, X + dt / 2 * k2, j)
        k4, _ = self.rate(t + dt, X + dt * k3, j)
        X = X + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        X[6:10] /= np.linalg.norm(X[6:10])
        self.t, self.X = t + dt, X


def start(P: ControlParams, ref: object, b: np.ndarray, p: np.ndarray, v: np.ndarray,
          q: np.ndarray, w: np.ndarray, h0: int, z: np.ndarray | None = None,
          b1: np.ndarray | None = None, b2: np.ndarray | None = None) -> Loop:
    """The loop at t = 0 from the vehicle's state, h0 and the controller's z, b1, b2 (default 0)."""
    zero = np.zeros(3)
    X = np.concatenate([p, v, q, w] + [zero if x is None else x for x in (z, b1, b2)])
    return Loop(P, ref, b, X, ControllerState(h=h0))
