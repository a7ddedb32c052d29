"""One control step of a flight: the filtered pose predicted to when the command acts, the
controller's update there (the one ``controller.kind`` names), the setpoint sent, and the
step's control.csv row (by name).

A step allocates no NumPy arrays of its own beyond those the controller's command and the
setpoint hold: the command history is a preallocated ring
(:class:`~gcs_hybrid.estimation.command_history.CommandHistory`), the prediction is one compiled
call into its buffer, the step's delay is a running median, and the row is filled in place."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gcs_hybrid.config import Config
from gcs_hybrid.control.factory import make_controller
from gcs_hybrid.estimation.actuator_model import ActuatorState
from gcs_hybrid.estimation.command_history import CommandHistory
from gcs_hybrid.estimation.kalman import KalmanState
from gcs_hybrid.estimation.view import controller_view
from gcs_hybrid.flight.delay_stats import DelayStats, WindowMedian
from gcs_hybrid.mavlink.setpoints import RateSetpoint
from gcs_hybrid.mocap.pipeline import PoseFrame
from gcs_hybrid.reference.trajectory import ReferenceSample
from gcs_hybrid.rotations import quat_from_rotation
from gcs_hybrid.runlog.schema import CONTROL

HISTORY = 64  #: commands kept for prediction (>= (latency + timeout) x control rate)
_STEP_DELAY_WINDOW = 50  #: control steps over which the step's own delay is estimated (median)
#: Longest look-ahead to when a command acts, in control periods (control steps are at least
#: half a period apart: see the flight loop).
_MAX_HORIZON_PERIODS = 0.4

_T, _P, _V, _Q, _PD, _H, _ETA1, _THRUST_CMD, _W_CMD, _EST_P, _EST_V, _W, _THRUST = (
    CONTROL.slot(name) for name in ("t", "p", "v", "q", "pd", "h", "eta1", "thrust_cmd_N",
                                    "w_cmd", "est_p", "est_v", "w", "thrust_N"))
_ZB = slice(CONTROL.span("z").start, CONTROL.span("b2").stop)  # z, b1, b2 side by side
assert _ZB.stop - _ZB.start == 9
_LYAPUNOV, _T_CAPTURE, _T_RECEIVE, _T_SEND = (
    CONTROL.slot(name) for name in ("lyapunov", "t_capture_s", "t_receive_s", "t_send_s"))


@dataclass(frozen=True)
class StepResult:
    """What a step gives its flight; ``row`` and ``w`` are the step's own buffers, valid until
    the next step."""

    row: np.ndarray  #: the control.csv row (:data:`gcs_hybrid.runlog.schema.CONTROL`)
    w: np.ndarray  #: the body rate [rad/s, FRD] the controller saw
    jumped: bool  #: h jumped in this step


class ControlStep:
    """The controller and what its steps keep: the command history (for prediction), the step's
    own delay, and the latency from a frame's receipt to its setpoint (``latency``).
    ``send(thrust [N], body rates [rad/s])`` sends a setpoint; ``clock()`` [s]."""

    def __init__(self, cfg: Config, send: Callable[[float, np.ndarray], RateSetpoint],
                 clock: Callable[[], float]) -> None:
        self.cfg, self._send, self._clock = cfg, send, clock
        self.ctrl = make_controller(cfg)
        self.history = CommandHistory(HISTORY, cfg.vehicle)
        self.latency = DelayStats()  #: mocap frame received -> its setpoint sent [s]
        #: Recent delays [s] from the start of a control step to its setpoint being sent.
        self._step_delay = WindowMedian(_STEP_DELAY_WINDOW)
        self._cap = _MAX_HORIZON_PERIODS / cfg.controller.rate_hz
        self._row, self._w = np.empty(CONTROL.width), np.empty(3)

    def hold(self, now: float) -> None:
        """Start the history with the motors idle at clock time ``now`` [s]."""
        self.history.append(ActuatorState(now, 0.0, np.zeros(3), 0.0, np.zeros(3)))

    def act_time(self, now: float, one_way_s: float | None) -> tuple[float, float]:
        """(When the command computed at ``now`` reaches the vehicle, the uplink latency) [s]:
        after this step's own delay (the median of the recent ones) and the link's one-way
        latency (TIMESYNC, ``one_way_s``). Both are capped below the spacing of control steps, so
        the controller's clock only advances."""
        cap = self._cap
        uplink = min(one_way_s or 0.0, cap)
        return now + min(self._step_delay.median() + uplink, cap), uplink

    def step(self, t0: float, now: float, frame: PoseFrame, kf: KalmanState,
             fresh: PoseFrame | None, one_way_s: float | None, w_measured: np.ndarray | None,
             reference: Callable[[float], ReferenceSample]) -> StepResult:
        """The step at clock time ``now`` [s] (run time 0 at ``t0``) from the newest fused
        ``frame`` (``fresh`` if it came in this step) and the filter ``kf``; ``reference(t)``
        is the reference at run time ``t`` [s]."""
        t_act, uplink = self.act_time(now, one_way_s)
        p, v, R, w = controller_view(self.cfg, kf, frame.rotation, frame.t_capture, t_act,
                                     self.history, w_measured)
        cmd = self.ctrl.update(t_act - t0, p, v, R, w, reference(t_act - t0))
        sp = self._send(cmd.thrust, cmd.body_rates)
        sent = self._clock()
        self._step_delay.add(sent - now)
        self.history.command(sent + uplink, cmd.thrust, cmd.body_rates)
        if fresh is not None:
            self.latency.add(sent - fresh.t_receive)
        h, eta1, zb, lyapunov, jumped = self.ctrl.logged()
        # The measured pose is compared with the reference at its capture time (the tracking
        # error; the controller's own view, predicted to when the command acts, is in est_*).
        row = self._row
        row[_T], row[_P], row[_V] = now - t0, frame.position, kf.velocity
        row[_Q], row[_PD] = quat_from_rotation(frame.rotation), reference(frame.t_capture - t0).p
        row[_H], row[_ETA1], row[_THRUST_CMD], row[_W_CMD] = h, eta1, cmd.thrust, sp.body_rates
        row[_EST_P], row[_EST_V], row[_W] = p, v, w
        row[_THRUST], row[_ZB], row[_LYAPUNOV] = self.history.thrust, zb, lyapunov
        row[_T_CAPTURE], row[_T_RECEIVE] = frame.t_capture - t0, frame.t_receive - t0
        row[_T_SEND] = sent - t0
        w_seen = self._w
        w_seen[:] = w
        return StepResult(row, w_seen, jumped)
