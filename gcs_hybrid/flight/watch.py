"""What the failsafes judge, gathered for a check, and the failsafe that holds: the vehicle's
reports against what the station asked (:mod:`gcs_hybrid.flight.taken`), then
:func:`gcs_hybrid.flight.failsafes.check` on the link's silence, the frames' age, the frozen
tracker's sign (:mod:`gcs_hybrid.mocap.frozen`, fed each newly fused frame), the position
measured and predicted to now (the geofence's two points), the battery."""

from __future__ import annotations

import numpy as np

from gcs_hybrid.flight.context import Connections, Context
from gcs_hybrid.flight.control_step import ControlStep
from gcs_hybrid.flight.failsafes import Trigger, check
from gcs_hybrid.flight.mocap_health import MocapHealth
from gcs_hybrid.flight.mocap_intake import MocapIntake
from gcs_hybrid.flight.phases import FLYING, Phase
from gcs_hybrid.flight.taken import Reported, restarted, taken
from gcs_hybrid.mavlink.autopilot import offboard_mode
from gcs_hybrid.mocap.frozen import FrozenWatch, Sample, frozen_params
from gcs_hybrid.mocap.mavlink_source import PoseFrame

#: The phases whose failsafes the geofence judges (and so the predicted position is needed).
_FENCED = (Phase.TAKEOFF, Phase.TRACK)


class VehicleWatch:
    """The flight's watch on its mocap frames (``intake``) and its vehicle (``conn``), with the
    command history of ``control`` for the predictions."""

    def __init__(self, ctx: Context, conn: Connections, intake: MocapIntake,
                 control: ControlStep) -> None:
        self.ctx, self.conn, self.intake, self.control = ctx, conn, intake, control
        cfg = ctx.cfg
        self._frozen = FrozenWatch(frozen_params(cfg.estimator.position_noise_m,
                                                 cfg.flight.floor_z_m))
        self._offboard = offboard_mode(cfg.link.autopilot).name
        self._seen: PoseFrame | None = None
        self.frozen: str | None = None  #: the frozen sign of the newest fused frame (None: none)
        self._period_s = 1.0 / cfg.controller.rate_hz
        self._predicted: tuple[float, np.ndarray] | None = None  # (clock time, position)

    def _predict(self, p: np.ndarray, v: np.ndarray, R: np.ndarray, t_from: float,
                 t_to: float) -> np.ndarray:
        """The position [m, NED] at ``t_to`` [s] from ``p``, ``v``, ``R`` at ``t_from`` under the
        commands sent (eqs. (4a)-(4c), the control step's history's compiled
        :meth:`~gcs_hybrid.estimation.command_history.CommandHistory.predict`, copied out of its
        buffer)."""
        return self.control.history.predict(p, v, R, t_from, t_to).p.copy()

    def observe(self, phase: Phase) -> None:
        """Feed the newest fused frame to the frozen watch (once each), and tell the echo
        whether the setpoints fly the vehicle in ``phase``."""
        if self.conn.echo is not None:
            self.conn.echo.watching = phase in FLYING
        frame, kf = self.intake.frame, self.intake.kf
        if frame is None or kf is None or frame is self._seen or not self.control.history:
            return
        self._seen = frame
        sample = Sample(frame.t_capture, frame.position, frame.quaternion, frame.rotation,
                        kf.velocity)
        self.frozen = self._frozen.see(sample, lambda s, t: self._predict(
            s.position, s.velocity, s.rotation, s.t, t))

    def predicted(self, now: float) -> np.ndarray | None:
        """The position [m, NED] predicted from the filter at the newest frame to clock time
        ``now`` [s], not below the floor (``flight.floor_z_m``: the model does not know it
        stops a vehicle below hover thrust); None: no frame or no command yet. Predicted afresh
        at most once a control period (the loop checks at every frame and timer: a prediction
        each cost the simulated flight 40% of its speed); between, the last one (at most a
        control period old: 2 cm at 1 m/s)."""
        frame, kf = self.intake.frame, self.intake.kf
        if frame is None or kf is None or not self.control.history or now <= kf.t:
            return None
        last = self._predicted
        if last is not None and 0.0 <= now - last[0] < self._period_s:
            return last[1]
        p = self._predict(kf.position, kf.velocity, frame.rotation, kf.t, now)
        p[2] = min(float(p[2]), self.ctx.cfg.flight.floor_z_m)
        self._predicted = (now, p)
        return p

    def trigger(self, phase: Phase, now: float, silent_s: float, mocap: MocapHealth,
                since: float | None, disarming: bool, battery_low_s: float) -> Trigger | None:
        """The failsafe to act on at clock time ``now`` [s] in ``phase`` (not vehicle-land), the
        vehicle silent for ``silent_s`` [s], the mocap stream as ``mocap`` says, taken off at
        clock time ``since`` [s] (None: not yet), the station's disarm under way
        (``disarming``), the battery low for ``battery_low_s`` [s]: the vehicle taken from the
        station (while it is heard), else :func:`gcs_hybrid.flight.failsafes.check`'s."""
        cfg, frame, st = self.ctx.cfg, self.intake.frame, self.conn.telemetry.state
        if silent_s <= cfg.link.link_timeout_s and since is not None:
            taken_from = self.taken(phase, since, disarming)
            if taken_from is not None:
                return taken_from
        return check(cfg, phase, now, silent_s, mocap, None if frame is None else frame.position,
                     st.battery_v, battery_low_s, frozen=self.frozen,
                     predicted=self.predicted(now) if phase in _FENCED else None)

    def _reported(self) -> Reported:
        st, echo = self.conn.telemetry.state, self.conn.echo
        if echo is None:
            return Reported(st.armed, st.mode, st.rebooted_t)
        return Reported(st.armed, st.mode, st.rebooted_t, echo.foreign_t, echo.foreign,
                        echo.answered)

    def taken(self, phase: Phase, since: float, disarming: bool) -> Trigger | None:
        """The failsafe of the vehicle taken from the station (:func:`taken`) in ``phase``,
        judged on what it reported from clock time ``since`` [s] on."""
        return taken(phase, since, self._offboard, self._reported(), disarming)

    def restarted(self, since: float) -> Trigger | None:
        """``vehicle_rebooted`` if the vehicle restarted from clock time ``since`` [s] on."""
        return restarted(self._reported(), since)
