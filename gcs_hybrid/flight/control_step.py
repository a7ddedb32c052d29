"""One control step of a flight: the filtered pose predicted to when the command acts, the
controller's update there (the one ``controller.kind`` names), the setpoint sent, and the
step's control.csv row (by name)."""

from __future__ import annotations

import math
import statistics
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gcs_hybrid.config import Config
from gcs_hybrid.control.factory import make_controller
from gcs_hybrid.estimation.actuator_model import ActuatorState, actuator_at, actuator_command
from gcs_hybrid.estimation.kalman import KalmanState
from gcs_hybrid.estimation.view import controller_view
from gcs_hybrid.flight.delay_stats import DelayStats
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


@dataclass(frozen=True)
class StepResult:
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
        self.history: deque[ActuatorState] = deque(maxlen=HISTORY)
        self.latency = DelayStats()  #: mocap frame received -> its setpoint sent [s]
        #: Recent delays [s] from the start of a control step to its setpoint being sent.
        self._step_delay: deque[float] = deque(maxlen=_STEP_DELAY_WINDOW)

    def hold(self, now: float) -> None:
        """Start the history with the motors idle at clock time ``now`` [s]."""
        self.history.append(ActuatorState(now, 0.0, np.zeros(3), 0.0, np.zeros(3)))

    def act_time(self, now: float, one_way_s: float | None) -> tuple[float, float]:
        """(When the command computed at ``now`` reaches the vehicle, the uplink latency) [s]:
        after this step's own delay (the median of the recent ones) and the link's one-way
        latency (TIMESYNC, ``one_way_s``). Both are capped below the spacing of control steps, so
        the controller's clock only advances."""
        cap = _MAX_HORIZON_PERIODS / self.cfg.controller.rate_hz
        uplink = min(one_way_s or 0.0, cap)
        step = statistics.median(self._step_delay) if self._step_delay else 0.0
        return now + min(step + uplink, cap), uplink

    def step(self, t0: float, now: float, frame: PoseFrame, kf: KalmanState,
             fresh: PoseFrame | None, one_way_s: float | None, w_measured: np.ndarray | None,
             reference: Callable[[float], ReferenceSample]) -> StepResult:
        """The step at clock time ``now`` [s] (run time 0 at ``t0``) from the newest fused
        ``frame`` (``fresh`` if it came in this step) and the filter ``kf``; ``reference(t)``
        is the reference at run time ``t`` [s]."""
        cfg, veh = self.cfg, self.cfg.vehicle
        t_act, uplink = self.act_time(now, one_way_s)
        p, v, R, w = controller_view(cfg, kf, frame.rotation, frame.t_capture, t_act,
                                     self.history, w_measured)
        cmd = self.ctrl.update(t_act - t0, p, v, R, w, reference(t_act - t0))
        sp = self._send(cmd.thrust, cmd.body_rates)
        sent = self._clock()
        self._step_delay.append(sent - now)
        self.history.append(actuator_command(self.history[-1], sent + uplink, veh.lag_rad_s,
                                             veh, cmd.thrust, cmd.body_rates))
        if fresh is not None:
            self.latency.add(sent - fresh.t_receive)
        st = self.ctrl.state
        actual = actuator_at(self.history[-1], self.history[-1].t, veh.lag_rad_s)
        # The measured pose is compared with the reference at its capture time (the tracking
        # error; the controller's own view, predicted to when the command acts, is in est_*).
        row = CONTROL.row(
            t=now - t0, p=frame.position, v=kf.velocity, q=quat_from_rotation(frame.rotation),
            pd=reference(frame.t_capture - t0).p, h=st.h, eta1=st.eta1, thrust_cmd_N=cmd.thrust,
            w_cmd=sp.body_rates, est_p=p, est_v=v, w=w, thrust_N=actual.thrust, z=st.z,
            b1=st.b1, b2=st.b2, lyapunov=math.nan if st.lyapunov is None else st.lyapunov,
            t_capture_s=frame.t_capture - t0, t_receive_s=frame.t_receive - t0,
            t_send_s=sent - t0)
        return StepResult(row, w, self.ctrl.last.jumped)
