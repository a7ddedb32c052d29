"""The hybrid controller: :func:`control_law` (pure) and :class:`HybridController` (its
sampled-data shell, ``update(t, p, v, R, w, ref) -> Command``).

Inputs are NED / FRD and SI: position p [m], velocity v [m/s], attitude R (body -> NED), body
rate w [rad/s], and a reference sample (p_d and four derivatives, R_d, w_d, wdot_d).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gcs_hybrid.config import Config
from gcs_hybrid.control.compiled_update import UO, CompiledUpdate
from gcs_hybrid.control.hybrid_logic import full_level_jump, kinematic_jump, sign_jump
from gcs_hybrid.control.kernel import NR1, NX, NY, X, Y, load_kernel
from gcs_hybrid.control.params import ControlParams, gain_vector
from gcs_hybrid.control.path_lifting import lift
from gcs_hybrid.rotations import check_rotation

_new = object.__new__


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

    @property
    def zb(self) -> np.ndarray:
        """(z, b1, b2) at which the law was evaluated, stacked (9,)."""
        return np.concatenate((self.state.z, self.state.b1, self.state.b2))

    @property
    def zb_dot(self) -> np.ndarray:
        """(z', b1', b2') stacked (9,)."""
        return np.concatenate((self.z_dot, self.b1_dot, self.b2_dot))


class LawEvaluator:
    """The law for one set of parameters, on the compiled kernel with its buffers allocated once.

    The smooth part (eqs. 11-46) is one kernel call (:mod:`gcs_hybrid.control.kernel`); around
    it, in Python, the path lifting with memory (eq. 55) and the jump logic of h (eq. 26 at the
    kinematic level, the V2 rule at the full level, or h = sign(eta1) for the discontinuous
    baseline: :mod:`gcs_hybrid.control.hybrid_logic`)."""

    def __init__(self, P: ControlParams) -> None:
        self.P = P
        kernel = load_kernel(P.level, P.pos.sat.name)
        self._x = np.zeros(NX)
        self._head = self._x[:X["q1"].start]
        self._q1 = self._x[X["q1"]]
        self._r1 = np.zeros(NR1)
        self._y = np.zeros(NY)
        self._g = gain_vector(P)
        self._attitude = kernel.bind_attitude(self._x, self._g, self._r1)
        self._flow = kernel.bind_flow(self._x, self._g, self._y)
        self._full = P.level == "full"

    def _flow_at(self, h: int) -> np.ndarray:
        self._x[-1] = h
        self._flow()
        return self._y

    def evaluate(self, t: float, p: np.ndarray, v: np.ndarray, R: np.ndarray, w: np.ndarray,
                 ref: Any, st: ControllerState, allow_jump: bool = True) -> Evaluation:
        """As :func:`control_law`."""
        return self.evaluate_states(t, p, v, R, w, ref, st.h, np.concatenate((st.z, st.b1, st.b2)),
                                    st.q_hat, st.jumps, allow_jump)

    def evaluate_states(self, t: float, p: np.ndarray, v: np.ndarray, R: np.ndarray,
                        w: np.ndarray, ref: Any, h: int, zb: np.ndarray, q_hat: np.ndarray | None,
                        jumps: int, allow_jump: bool = True) -> Evaluation:
        """:meth:`evaluate` with the controller's states given apart: h, (z, b1, b2) stacked in
        one 9-vector ``zb``, the lifting memory and the count of jumps so far."""
        P = self.P
        np.concatenate((p - ref.p, v - ref.v, zb, R.ravel(), w, ref.a, ref.j, ref.s,
                        ref.R.ravel(), ref.w, ref.wdot), out=self._head)  # eq. (11)
        self._attitude()
        q1, q_hat = lift(q_hat, self._r1.reshape(3, 3), P.alpha)  # eq. (21), (55)
        self._q1[:] = q1
        eta1 = float(q1[0])
        y = None
        if P.sign_switch:
            jump = allow_jump and bool(sign_jump(h, eta1))
        elif self._full:
            y = self._flow_at(h)
            jump = allow_jump and bool(full_level_jump(h, eta1, P.k, P.delta, y[Y["w_tilde"]],
                                                       y[Y["dw1"]], P.use_v2, P.rise_bound))
        else:
            jump = allow_jump and kinematic_jump(h, eta1, P.delta)
        if jump or y is None:
            h = -h if jump else h
            y = self._flow_at(h)
        y = y.copy()
        state = ControllerState(h, zb[0:3], zb[3:6], zb[6:9], q_hat, q1, eta1, float(y[-1]),
                                jumps + int(jump))
        torque = y[Y["torque"]] if self._full else None
        return Evaluation(Command(t, float(y[0]), y[Y["rates"]], torque), state, y[Y["z_dot"]],
                          y[Y["b1_dot"]], y[Y["b2_dot"]], jump, y[Y["mu"]],
                          y[Y["R0"]].reshape(3, 3), y[Y["w1"]])


def control_law(P: ControlParams, t: float, p: np.ndarray, v: np.ndarray, R: np.ndarray,
                w: np.ndarray, ref: Any, st: ControllerState,
                allow_jump: bool = True) -> Evaluation:
    """The hybrid feedback at one instant (pure: no clock, no integration of z, b1, b2).

    With ``allow_jump=False`` it evaluates the flow map with the current h even in the jump set
    (for analysis: the value of V just before a jump)."""
    return LawEvaluator(P).evaluate(t, p, v, R, w, ref, st, allow_jump)


def _vector(name: str, x: Any) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != (3,) or not all(map(math.isfinite, a.tolist())):
        raise ValueError(f"{name}: expected 3 finite numbers, got {x!r}")
    return a


def checked_inputs(t: float, p: Any, v: Any, R: Any,
                   w: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(p, v, R, w) as arrays, or a one-line ValueError naming the first bad input (a time that
    is not finite, a vector that is not 3 finite numbers, R not a rotation)."""
    if not math.isfinite(t):
        raise ValueError(f"t: expected a finite time, got {t!r}")
    R = np.asarray(R, dtype=float)
    p, v, w = _vector("p", p), _vector("v", v), _vector("w", w)
    check_rotation(R, "R")
    return p, v, R, w


class HybridController:
    """Sampled-data hybrid controller. ``update`` integrates z, b1, b2 from the previous call's
    flow (zero-order hold over the timestamps it is given) and evaluates the control law.

    Each update is one compiled call (:mod:`gcs_hybrid.control.compiled_update`) on buffers of
    its own; ``compiled=False``, or where nothing compiles, the Python shell around the kernel
    (:class:`LawEvaluator`) runs it instead: the reference the compiled update is tested
    against."""

    def __init__(self, cfg: Config, h0: int | None = None, compiled: bool = True) -> None:
        self.params = ControlParams.from_config(cfg)
        h = cfg.controller.h0 if h0 is None else h0
        if h not in (-1, 1):
            raise ValueError(f"h0: expected +1 or -1, got {h!r}")
        self._state = ControllerState(h=h)
        self._law = LawEvaluator(self.params)
        self._last: Evaluation | None = None
        self._fast = CompiledUpdate.create(self.params, h) if compiled else None
        self._fresh = False  # the compiled update ran since state / last were built
        self._jumps = 0
        self._full = self.params.level == "full"
        self._command: Command | None = None

    @property
    def compiled(self) -> bool:
        """Whether updates run as one compiled call."""
        return self._fast is not None

    @property
    def state(self) -> ControllerState:
        if self._fresh:
            self._catch_up()
        return self._state

    @property
    def last(self) -> Evaluation | None:
        """The last evaluation (command, flow of the states, mu, R0, w1), or None."""
        if self._fresh:
            self._catch_up()
        return self._last

    def update(self, t: float, p: Any, v: Any, R: Any, w: Any, ref: Any) -> Command:
        """The command for time ``t`` [s] from the state (p, v, R, w) and the reference sample.
        The command owns its arrays: a caller may keep it (a command history, the plant's held
        command) while the controller updates again."""
        fast = self._fast
        if fast is None:
            return self._update_shell(t, p, v, R, w, ref)
        if not _plain(p, v, w, R):
            p, v, R, w = checked_inputs(t, p, v, R, w)
        jumped = fast.step(t, p, v, R, w, ref)  # -1 for a t not finite too
        if jumped < 0:
            checked_inputs(t, p, v, R, w)  # raises, naming the input and what is wrong
            jumped = fast.commit(t)
        self._jumps += jumped
        y = fast.out
        # Command(t, thrust, rates, torque) without the frozen dataclass's __init__ (its four
        # object.__setattr__ cost 0.2-0.5 us); the arrays indexed by index arrays: copies.
        command = _new(Command)
        command.__dict__.update(t=t, thrust=y.item(0), body_rates=y[_RATES],
                                torque=y[_TORQUE] if self._full else None)
        self._command = command
        self._fresh = True
        return command

    def logged(self) -> tuple[float, float, np.ndarray, float, bool]:
        """What a control.csv row logs of the last update, read without building :attr:`state`
        and :attr:`last`: (h, eta1, (z, b1, b2) stacked (9,), the Lyapunov value (NaN before
        the first update), whether h jumped). The array is the controller's own: read it before
        the next update."""
        fast = self._fast
        if fast is None or fast.t is None:
            st, last = self._state, self._last
            lyapunov = math.nan if st.lyapunov is None else st.lyapunov
            return (st.h, st.eta1, np.concatenate((st.z, st.b1, st.b2)), lyapunov,
                    last is not None and last.jumped)
        y = fast.out
        return (y.item(_H), y.item(_ETA1), y[_ZB], y.item(_LYAPUNOV), y.item(_JUMPED) != 0.0)

    def _catch_up(self) -> None:
        """state and last from the compiled update's outputs."""
        y = self._fast.out
        q1 = y[UO["q1"]].copy()
        zb = y[UO["zb"]].copy()
        jumped = bool(y[UO["jumped"].start])
        self._state = ControllerState(
            int(y[UO["h"].start]), zb[0:3], zb[3:6], zb[6:9], y[UO["q_hat"]].copy(), q1,
            float(q1[0]), float(y[Y["lyapunov"].start]), self._jumps)
        self._last = Evaluation(self._command, self._state, y[Y["z_dot"]].copy(),
                                y[Y["b1_dot"]].copy(), y[Y["b2_dot"]].copy(), jumped,
                                y[Y["mu"]].copy(), y[Y["R0"]].reshape(3, 3).copy(),
                                y[Y["w1"]].copy())
        self._fresh = False

    def _update_shell(self, t: float, p: Any, v: Any, R: Any, w: Any, ref: Any) -> Command:
        """:meth:`update` on the Python shell (:class:`LawEvaluator`)."""
        p, v, R, w = checked_inputs(t, p, v, R, w)
        st, last = self._state, self._last
        if last is None:
            zb = np.concatenate((st.z, st.b1, st.b2))
        else:
            dt = t - last.command.t
            if dt <= 0:
                raise ValueError(f"t: expected a time after the previous update "
                                 f"({last.command.t!r} s), got {t!r}")
            zb = last.zb + dt * last.zb_dot  # zero-order hold of the flow of z, b1, b2
        ev = self._law.evaluate_states(t, p, v, R, w, ref, st.h, zb, st.q_hat, st.jumps)
        self._state, self._last = ev.state, ev
        return ev.command


_RATES, _TORQUE = (np.arange(Y[name].start, Y[name].stop) for name in ("rates", "torque"))
_ZB = UO["zb"]
_H, _ETA1, _LYAPUNOV = UO["h"].start, UO["q1"].start, Y["lyapunov"].start
_JUMPED = UO["jumped"].start
_VECTOR, _MATRIX, _FLOAT = (3,), (3, 3), np.dtype(np.float64)


def _plain(p: Any, v: Any, w: Any, R: Any) -> bool:
    """p, v, w are float64 arrays of shape (3,) and R one of (3, 3) (what the compiled update
    takes as they are)."""
    return (type(p) is type(v) is type(w) is type(R) is np.ndarray
            and p.shape == v.shape == w.shape == _VECTOR and R.shape == _MATRIX
            and p.dtype is v.dtype is w.dtype is R.dtype is _FLOAT)
