"""A flight over MAVLink: pre-flight checks, arm, offboard, takeoff along the reference's C4 blend
to the trajectory, the trajectory, landing, disarm; with the failsafes of a lab flight.

The loop is driven by mocap frames: each is Kalman-filtered; at the control rate the newest one is
predicted to the send time (the mocap latency measured with TIMESYNC and the commands already
sent), the hybrid controller runs, and SET_ATTITUDE_TARGET goes out. Failsafes, each logged:
- no valid frame for longer than a control period: fly on prediction, for at most
  ``flight.mocap_timeout_s``; then the vehicle's own LAND mode (the ground station has no pose:
  ``mocap_timeout``, or ``mocap_disagreement`` if frames kept arriving but were rejected: by the
  source's pose gate, or too far from the filter's prediction: ``estimator.gate_m``);
- outside the ``flight.geofence_*`` box: a controlled landing where it is;
- the vehicle silent for ``link.link_timeout_s`` (``link_lost``): setpoints stop and the vehicle's
  own offboard-loss failsafe lands it; the ground station waits for its disarm (it sees it if the
  link comes back) and stops after ``_VEHICLE_GONE_S`` of silence;
- first SIGINT / SIGTERM: a controlled landing, then disarm; second: disarm now.
While the link is up, the landings of the ground station's failsafes are its own controlled
landing; the vehicle's LAND is used only without a pose (mocap timeout) or without a link.
How the flight ended (exit status, one line) is in the summary's ``ending`` (:mod:`.ending`).
Real vehicle and SITL share this code; only the endpoints differ.
"""

from __future__ import annotations

import asyncio
import math
import signal
import statistics
import sys
import time
from collections import Counter, deque
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import Config
from gcs_hybrid.control.controller import HybridController
from gcs_hybrid.errors import FlightError
from gcs_hybrid.estimation.actuator_model import ActuatorState, actuator_at, actuator_command
from gcs_hybrid.estimation.kalman import KalmanState, kf_init, kf_update, prediction_gate
from gcs_hybrid.estimation.prediction import predict
from gcs_hybrid.flight.console import Status, status_line
from gcs_hybrid.flight.delay_stats import DelayStats
from gcs_hybrid.flight.ending import OPERATOR, Failsafe, flight_ending
from gcs_hybrid.flight.priority import raised_priority
from gcs_hybrid.mavlink.autopilot import guid_options_take_thrust, land_mode, offboard_mode
from gcs_hybrid.mavlink.budget import downlink_Bps, link_budget
from gcs_hybrid.mavlink.commands import Commander
from gcs_hybrid.mavlink.link import LinkError, MavlinkLink
from gcs_hybrid.mavlink.setpoints import TYPE_MASK_RATES_THRUST, RateSetpoint, rate_setpoint
from gcs_hybrid.mavlink.timesync import TimeSync
from gcs_hybrid.mavlink.vehicle_state import VehicleTelemetry
from gcs_hybrid.mocap.forward import odometry, vision_position_estimate
from gcs_hybrid.mocap.gate import HISTORY_REASONS
from gcs_hybrid.mocap.mavlink_source import MavlinkMocapSource, MocapSourceError, PoseFrame
from gcs_hybrid.mocap.motioncapture_source import MotionCaptureSource
from gcs_hybrid.reference.feasibility import require_feasible
from gcs_hybrid.reference.trajectory import Hover, Landing, Reference, reference_from_config
from gcs_hybrid.rotations import quat_from_rotation
from gcs_hybrid.runlog.flight_log import FlightLog
from gcs_hybrid.runlog.schema import CONTROL
from gcs_hybrid.runlog.summary import table_summary, unwrapped_yaw

_HISTORY = 64  #: commands kept for prediction (>= (latency + timeout) x control rate)
_STEP_DELAY_WINDOW = 50  #: control steps over which the step's own delay is estimated (median)
#: Longest look-ahead to when a command acts, in control periods (control steps are at least
#: half a period apart: see _fly).
_MAX_HORIZON_PERIODS = 0.4
#: The control loop's nice decrement where permitted (see gcs_hybrid.flight.priority).
_LOOP_NICE = 5
_LANDED_Z_M = -0.05  #: within 5 cm of the floor (NED z = 0) counts as landed
_LANDED_WAIT_S = 2.0  #: on the floor this long without the vehicle's ON_GROUND: disarm anyway
_VEHICLE_LAND_WAIT_S = 60.0  #: how long to wait for the vehicle's own LAND to disarm it
_VEHICLE_GONE_S = 5.0  #: silent this long during its LAND: the link is lost, stop waiting
#: Rejections of frames that arrived but disagreed (with their receive time, the source's
#: history, or the prediction); all frames rejected so for mocap_timeout_s: mocap_disagreement.
_DISAGREEMENT = frozenset((*HISTORY_REASONS, "capture_time_backwards", "prediction_mismatch"))
_FLYING = ("takeoff", "track", "land")  #: the phases in which setpoints fly the vehicle
#: Failsafe actions: the ground station's own landing (it has pose and link), the vehicle's LAND
#: mode (no pose: mocap lost), the vehicle's own offboard-loss failsafe (no link: setpoints stop).
CONTROLLED_LANDING = "controlled landing"
VEHICLE_LAND_MODE = "vehicle LAND mode"
VEHICLE_FAILSAFE = "the vehicle's own failsafe"


def make_mocap_source(cfg: Config, vehicle_to_local: Callable[[float], float | None]
                      ) -> MavlinkMocapSource | MotionCaptureSource:
    """The configured mocap source (``mocap_input.source``)."""
    if cfg.mocap_input.source == "mavlink":
        return MavlinkMocapSource(cfg.mocap_input, vehicle_to_local,
                                  link_target=cfg.link.target_system)
    return MotionCaptureSource(cfg.mocap_input)


def flight_config(cfg: Config) -> Config:
    """The config as flown: the trajectory's clock starts when the takeoff blend ends, and the
    landing starts after ``flight.duration_s`` of trajectory."""
    if cfg.trajectory.takeoff_s <= 0:
        raise FlightError("trajectory.takeoff_s: expected a takeoff blend > 0 s for a flight")
    return cfg.replace({"trajectory.start_s": cfg.trajectory.takeoff_s,
                        "trajectory.land_at_s": cfg.trajectory.takeoff_s + cfg.flight.duration_s})


class Flight:
    """One flight of one vehicle. ``run()`` returns the summary (also written to summary.json)."""

    def __init__(self, cfg: Config, run_dir: Path, out: TextIO = sys.stdout,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.cfg = flight_config(cfg)
        self.run_dir, self.out, self.clock = run_dir, out, clock
        self.log = FlightLog(run_dir, self.cfg, CONTROL.columns, clock)
        #: Run time [s] of the takeoff start: the reference's time 0 (None before it).
        self.t_takeoff: float | None = None
        self.phase = "preflight"
        self.ref: Reference | None = None
        self.ctrl = HybridController(self.cfg)
        self.kf: KalmanState | None = None
        self.frame: PoseFrame | None = None
        self.history: deque[ActuatorState] = deque(maxlen=_HISTORY)
        self.latency = DelayStats()  #: mocap frame received -> its setpoint sent [s]
        #: Recent delays [s] from the start of a control step to its setpoint being sent.
        self._step_delay: deque[float] = deque(maxlen=_STEP_DELAY_WINDOW)
        self.late = 0  #: frames that arrived while the loop was busy with an earlier one
        self.signals = 0
        self.failsafes: list[Failsafe] = []
        self._operator_signal: str | None = None
        self._error: str | None = None  #: what ended the flight when the vehicle did not answer
        #: Clock time [s] at which the vehicle was found silent for link.link_timeout_s; None
        #: while it is heard (again: a HEARTBEAT since then).
        self._link_lost_t: float | None = None
        self._land_task: asyncio.Task | None = None
        self._rejected_logged: dict[str, int] = {}
        self._mismatches = 0  #: frames rejected by the prediction gate (prediction_mismatch)
        self._arrived_at = -math.inf  #: capture time [s] of the last frame taken, fused or not
        self._disagreed_at = -math.inf  #: clock time [s] a disagreeing frame was last seen
        self._frames: asyncio.Queue[PoseFrame] = asyncio.Queue()
        self._landing_end = math.inf
        self._done = asyncio.Event()
        self._idle_task: asyncio.Task | None = None
        self._t_start = clock()
        self._first_frame_t = self._t_start
        self._vehicle_land_t = math.inf
        self._link_prev = (self._t_start, 0)  #: (clock time, messages) at the last status line

    # -- helpers ----------------------------------------------------------------------------
    def t(self, now: float | None = None) -> float:
        """Run time [s]: since the flight started (the time of every log line and event)."""
        now = self.clock() if now is None else now
        return now - self._t_start

    def t_ref(self, t: float) -> float:
        """The reference's time [s] at run time ``t``: 0 at the takeoff start."""
        return t - self.t_takeoff

    def event(self, event: str, **fields: Any) -> None:
        self.log.event(self.t(), event, **fields)

    def say(self, text: str) -> None:
        print(text, file=self.out, flush=True)

    def set_phase(self, phase: str) -> None:
        self.phase = phase
        self.event("phase", phase=phase)

    # -- the flight -------------------------------------------------------------------------
    async def run(self) -> dict[str, Any]:
        with raised_priority(_LOOP_NICE) as priority:
            self._priority = priority
            return await self._run()

    async def _run(self) -> dict[str, Any]:
        self._t_start = self.clock()
        summary: dict[str, Any] | None = None
        try:
            self.link = MavlinkLink(self.cfg.link, self.log.tlog, self.clock)
        except LinkError:
            self.log.close(None)
            raise
        self.telemetry = VehicleTelemetry(self.link, self.cfg.link.autopilot, self._on_vehicle)
        self.commander = Commander(self.link, self.telemetry)
        self.timesync = TimeSync(self.link)
        self.mocap = make_mocap_source(self.cfg, self.timesync.vehicle_to_local)
        pump = None
        self._main_task = asyncio.current_task()
        self._install_signals()
        try:
            self.link.start()
            self.timesync.start()
            try:
                await self.mocap.start()
            except MocapSourceError as exc:
                raise FlightError(str(exc)) from None
            # Frames are taken from the source from the start, so that none is dropped unread
            # while the pre-flight checks run; those that wait are fused before the flight.
            pump = asyncio.get_running_loop().create_task(self._pump())
            self.set_phase("preflight")
            self.event("preflight", check="priority", text=self._priority)
            await self._preflight()
            await self._wait_mocap()
            await self._arm()
            await self._fly()
            summary = self._summary()
            return summary
        except asyncio.CancelledError:
            if self.signals == 0:
                raise
            await self._disarm_if_armed()
            raise FlightError(f"interrupted by the operator in the {self.phase} phase, "
                              f"before takeoff: nothing flown") from None
        finally:
            self._remove_signals()
            for task in (self._idle_task, self._land_task):
                if task is not None:
                    task.cancel()
            if pump is not None:
                pump.cancel()
                await asyncio.gather(pump, return_exceptions=True)
            self.mocap.close()
            await self.timesync.close()
            await self.link.close()
            self.log.close(summary)

    async def _preflight(self) -> None:
        cfg = self.cfg
        require_feasible(cfg)
        hb = await self.link.wait_vehicle()
        self.say(f"vehicle: system {cfg.link.target_system} on {cfg.link.url} "
                 f"(autopilot {hb.autopilot}, type {hb.type})")
        if cfg.link.autopilot == "ardupilot":
            value = await self.commander.read_param("GUID_OPTIONS")
            if not guid_options_take_thrust(value):
                raise FlightError(f"GUID_OPTIONS = {int(value)}: bit 3 (thrust as thrust) is not "
                                  f"set; ArduPilot would read the thrust field as a climb rate")
        received0, t0 = Counter(self.link.stats.received), self.clock()
        await asyncio.sleep(1.0)  # the TIMESYNC exchange settles; downlink measured meanwhile
        down = downlink_Bps(self.link.stats.received - received0, self.clock() - t0,
                            cfg.link.signing_key_file is not None)
        budget = link_budget(cfg, down)
        self.say(budget.text())
        self.event("preflight", check="link_budget", verdict=budget.verdict, text=budget.text())
        if budget.verdict == "refuse":
            raise FlightError(budget.text())
        if budget.verdict == "warn":
            self.event("warning", text=budget.text())

    async def _pump(self) -> None:
        async for frame in self.mocap:
            self._frames.put_nowait(frame)

    async def _wait_mocap(self) -> None:
        wait = self.cfg.flight.wait_mocap_s
        try:
            frame = await asyncio.wait_for(self._frames.get(), wait)
        except TimeoutError:
            raise FlightError(f"no mocap frames on {self.cfg.mocap_input.url} within "
                              f"{wait:g} s") from None
        self._take_frame(frame)
        self._first_frame_t = frame.t_receive
        self._take_waiting()
        self.say(f"mocap: first frame at {np.round(self.frame.position, 3)} m (NED)")

    def _take_waiting(self) -> None:
        """Fuse every frame waiting in the queue, oldest first (before the flight loop runs)."""
        while not self._frames.empty():
            self._take_frame(self._frames.get_nowait())

    async def _arm(self) -> None:
        cfg = self.cfg
        hover = ActuatorState(self.clock(), 0.0, np.zeros(3), 0.0, np.zeros(3))
        self.history.append(hover)
        self._idle_task = asyncio.get_running_loop().create_task(self._stream_idle())
        self.set_phase("arming")
        await asyncio.sleep(cfg.link.setpoint_stream_s)
        mode = offboard_mode(cfg.link.autopilot)
        await self.commander.set_mode(mode)  # PX4 takes OFFBOARD only with setpoints streaming
        await self.commander.arm()
        self.say(f"armed, {mode.name}")
        self._take_waiting()
        start = self.frame.position if self.frame is not None else None
        self.ref = reference_from_config(cfg, start_position=start)
        self._landing_end = cfg.trajectory.land_at_s + cfg.trajectory.landing_s
        self.t_takeoff = self.t()
        self._idle_task.cancel()
        self._idle_task = None
        self.set_phase("takeoff")

    async def _stream_idle(self) -> None:
        period = 1.0 / self.cfg.controller.rate_hz
        while True:
            self._send_setpoint(0.0, np.zeros(3))
            await asyncio.sleep(period)

    # -- the loop ---------------------------------------------------------------------------
    async def _fly(self) -> None:
        period = 1.0 / self.cfg.controller.rate_hz
        next_tick = 0.0
        last_status = -math.inf
        while not self._done.is_set():
            try:
                async with asyncio.timeout(period):  # no task per wait, unlike wait_for
                    frame = await self._frames.get()
            except TimeoutError:
                frame = None
            if frame is not None:
                if not self._frames.empty():
                    self.late += self._frames.qsize()
                    while not self._frames.empty():
                        self._take_frame(frame)
                        frame = self._frames.get_nowait()
                if not self._take_frame(frame):
                    frame = None
            now = self.clock()
            self.log.poll()
            t = self.t(now)
            await self._checks(now)
            if self._done.is_set() or self.phase == "vehicle-land":
                continue
            if t >= next_tick and self.frame is not None:
                self._control(t, now, frame)
                next_tick = max(next_tick + period, t + 0.5 * period)
            if now - last_status >= 1.0 / self.cfg.flight.status_hz:
                last_status = now
                self._status(t)
            await self._advance_phase(self.t_ref(t))

    def _take_frame(self, frame: PoseFrame) -> bool:
        """Fuse ``frame`` (True), or reject it as ``prediction_mismatch`` (False) if it lies
        outside the filter's prediction gate at its capture time
        (:func:`..estimation.kalman.prediction_gate`). The first frame, and the first of a new
        anchoring of the source's gate, have no prediction to meet: they start the filter
        afresh."""
        est = self.cfg.estimator
        unseen, self._arrived_at = frame.t_capture - self._arrived_at, frame.t_capture
        if self.kf is None or self.frame is None or frame.anchor != self.frame.anchor:
            self.kf = kf_init(frame.t_capture, frame.position, est)
        else:
            error, bound = prediction_gate(self.kf, frame.t_capture, frame.position, unseen, est)
            if error > bound:
                self._mismatches += 1
                return False
            self.kf = kf_update(self.kf, frame.t_capture, frame.position, est)
        self.frame = frame
        return True

    def _control(self, t: float, now: float, fresh: PoseFrame | None) -> None:
        cfg, frame, kf = self.cfg, self.frame, self.kf
        lam, veh = cfg.vehicle.lag_rad_s, cfg.vehicle
        # The command is computed for when it reaches the vehicle: after this step's own delay
        # (the median of the recent ones) and the link's one-way latency (TIMESYNC). The state is
        # predicted to that time and the reference taken there, so the two agree. Both are
        # capped below the spacing of control steps, so the controller's clock only advances.
        cap = _MAX_HORIZON_PERIODS / cfg.controller.rate_hz
        uplink = min(self.timesync.one_way_s or 0.0, cap)
        step = statistics.median(self._step_delay) if self._step_delay else 0.0
        t_act = now + min(step + uplink, cap)
        pred = predict(kf.position, kf.velocity, frame.rotation, frame.t_capture, t_act,
                       self.history, lam, veh.mass_kg, veh.gravity_m_s2)
        w = pred.w
        if cfg.controller.rate_source == "telemetry" and self.telemetry.state.rates is not None:
            w = self.telemetry.state.rates
        p, v, R = ((pred.p, pred.v, pred.R) if cfg.controller.compensate_latency
                   else (kf.position, kf.velocity, frame.rotation))
        t_cmd = self.t(t_act)
        cmd = self.ctrl.update(t_cmd, p, v, R, w, self.ref(self.t_ref(t_cmd)))
        sp = self._send_setpoint(cmd.thrust, cmd.body_rates)
        sent = self.clock()
        self._step_delay.append(sent - now)
        self.history.append(actuator_command(self.history[-1], sent + uplink, lam, veh,
                                             cmd.thrust, cmd.body_rates))
        if cfg.link.forward_mocap != "none":
            self._forward(frame, kf, w)
        if fresh is not None:
            self.latency.add(sent - fresh.t_receive)
        if self.ctrl.last.jumped:
            self.event("jump", h=self.ctrl.state.h, eta1=self.ctrl.state.eta1)
        st = self.ctrl.state
        q = quat_from_rotation(frame.rotation)
        actual = actuator_at(self.history[-1], self.history[-1].t, lam)
        t0 = self._t_start
        # The measured pose is compared with the reference at its capture time (the tracking
        # error; the controller's own view, predicted to when the command acts, is in est_*).
        pd_measured = self.ref(self.t_ref(frame.t_capture - t0)).p
        self.log.row(CONTROL.row(
            t=t, p=frame.position, v=kf.velocity, q=q, pd=pd_measured, h=st.h, eta1=st.eta1,
            thrust_cmd_N=cmd.thrust, w_cmd=sp.body_rates, est_p=p, est_v=v, w=w,
            thrust_N=actual.thrust, z=st.z, b1=st.b1, b2=st.b2,
            lyapunov=math.nan if st.lyapunov is None else st.lyapunov,
            t_capture_s=frame.t_capture - t0, t_receive_s=frame.t_receive - t0,
            t_send_s=sent - t0))

    def _send_setpoint(self, thrust_N: float, rates: np.ndarray) -> RateSetpoint:
        cfg = self.cfg
        sp = rate_setpoint(cfg.vehicle, thrust_N, rates)
        boot_ms = int((self.clock() - self._t_start) * 1000) & 0xFFFFFFFF
        self.link.send(self.link.mav.set_attitude_target_encode(
            boot_ms, cfg.link.target_system, cfg.link.target_component, TYPE_MASK_RATES_THRUST,
            [1.0, 0.0, 0.0, 0.0], *(float(x) for x in sp.body_rates), sp.thrust))
        return sp

    def _forward(self, frame: PoseFrame, kf: KalmanState, w: np.ndarray) -> None:
        usec = int((frame.t_capture - self._t_start) * 1e6)
        if self.cfg.link.forward_mocap == "odometry":
            msg = odometry(self.link.mav, usec, frame.position, frame.rotation, kf.velocity, w)
        else:
            msg = vision_position_estimate(self.link.mav, usec, frame.position, frame.rotation)
        self.link.send(msg)

    # -- phases and failsafes -----------------------------------------------------------------
    async def _advance_phase(self, t: float) -> None:
        tr = self.cfg.trajectory
        if self.phase == "takeoff" and t >= tr.takeoff_s:
            self.set_phase("track")
        elif self.phase == "track" and t >= tr.land_at_s:
            self.set_phase("land")
        elif self.phase == "land" and t >= self._landing_end:
            on_ground = self.telemetry.state.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
            near_floor = self.frame is not None and self.frame.position[2] > _LANDED_Z_M
            if on_ground or (near_floor and t >= self._landing_end + _LANDED_WAIT_S):
                await self._disarm(force=False)

    async def _checks(self, now: float) -> None:
        cfg = self.cfg
        self._log_rejections(now)
        heard = self.link.last_heard
        silent_s = math.inf if heard is None else now - heard
        if self.phase == "vehicle-land":
            self._vehicle_land_checks(now, silent_s)
            return
        if silent_s > cfg.link.link_timeout_s and self.phase in _FLYING:
            self._link_lost_t = now
            self._failsafe("link_lost", f"no message from the vehicle for {silent_s:.2f} s",
                           VEHICLE_FAILSAFE)
            return
        age = now - self.frame.t_receive if self.frame is not None else math.inf
        if age > cfg.flight.mocap_timeout_s and self.phase in _FLYING:
            if now - self._disagreed_at <= cfg.flight.mocap_timeout_s:
                self._failsafe("mocap_disagreement", f"every mocap frame for {age:.2f} s "
                               f"rejected as disagreeing", VEHICLE_LAND_MODE)
            else:
                self._failsafe("mocap_timeout", f"no valid mocap frame for {age:.2f} s",
                               VEHICLE_LAND_MODE)
            return
        if self.frame is not None and self.phase in ("takeoff", "track"):
            p = self.frame.position
            lo, hi = np.array(cfg.flight.geofence_min_m), np.array(cfg.flight.geofence_max_m)
            if np.any(p < lo) or np.any(p > hi):
                self._failsafe("geofence", f"position {np.round(p, 2)} m outside the box",
                               CONTROLLED_LANDING)

    def _vehicle_land_checks(self, now: float, silent_s: float) -> None:
        """While the vehicle lands itself: its disarm ends the flight; the link's loss is a
        failsafe (once), its return is logged; a bounded wait."""
        st = self.telemetry.state
        if not st.armed:
            self.say("disarmed by the vehicle after its landing")
            self._done.set()
        elif silent_s > _VEHICLE_GONE_S:
            self.event("warning", kind="vehicle_silent",
                       text=f"no message from the vehicle for {silent_s:.1f} s during its "
                            f"landing: the flight ends")
            self.say("warning: the vehicle is silent during its landing; the flight ends")
            self._done.set()
        elif now - self._vehicle_land_t > _VEHICLE_LAND_WAIT_S:
            self.event("warning", text=f"still armed {_VEHICLE_LAND_WAIT_S:g} s after LAND")
            self._done.set()
        elif silent_s > self.cfg.link.link_timeout_s and self._link_lost_t is None:
            self._link_lost_t = now
            if all(f.kind != "link_lost" for f in self.failsafes):
                self._failsafe("link_lost", f"no message from the vehicle for {silent_s:.2f} s",
                               VEHICLE_FAILSAFE)
        elif self._link_lost_t is not None and (st.heartbeat_t or -math.inf) > self._link_lost_t:
            self.event("link", state="back", mode=st.mode, armed=st.armed,
                       since_noticed_s=round(now - self._link_lost_t, 3))
            self._link_lost_t = None
            self.say(f"the vehicle is heard again: {st.mode}, "
                     f"{'armed' if st.armed else 'disarmed'}; waiting for its disarm")

    def _failsafe(self, kind: str, why: str, action: str) -> None:
        self.failsafes.append(Failsafe(kind, action, self.t()))
        self.event("failsafe", kind=kind, action=action, text=why)
        self.say(f"FAILSAFE {kind}: {why} -> {action}")
        if action == CONTROLLED_LANDING:
            self._land_here()
            return
        if self.phase != "vehicle-land":  # setpoints stop; the vehicle lands itself
            self.set_phase("vehicle-land")
            self._vehicle_land_t = self.clock()
        if action == VEHICLE_LAND_MODE:
            # Not awaited: the loop goes on watching the link while the vehicle is asked.
            self._land_task = asyncio.get_running_loop().create_task(self._ask_land_mode())

    async def _ask_land_mode(self) -> None:
        try:
            await self.commander.set_mode(land_mode(self.cfg.link.autopilot))
        except LinkError as exc:
            self.event("warning", text=f"LAND mode not confirmed ({exc}); setpoints stop, "
                                       f"the vehicle's offboard-loss failsafe lands it")

    def _land_here(self) -> None:
        """Switch the reference to a C4 descent from where the vehicle is now."""
        t = self.t_ref(self.t())
        p = self.frame.position if self.frame is not None else self.ref(t).p
        R = self.ref(t).R
        hold = Hover((float(p[0]), float(p[1]), float(p[2])), yaw=math.atan2(R[1, 0], R[0, 0]))
        self.ref = Landing(hold, start_s=t, duration=self.cfg.trajectory.landing_s)
        self._landing_end = t + self.cfg.trajectory.landing_s
        self.set_phase("land")

    async def _disarm(self, force: bool) -> None:
        """Motors to idle, disarm (forced if the vehicle refuses); idle setpoints stream meanwhile
        so that the vehicle's offboard-loss failsafe does not act while the ACK is awaited. If it
        never confirms, the flight ends with that error (and its summary)."""
        for _ in range(3):  # motors to idle before the disarm
            self._send_setpoint(0.0, np.zeros(3))
        idle = asyncio.get_running_loop().create_task(self._stream_idle())
        try:
            try:
                await self.commander.disarm(force=force)
            except LinkError as exc:
                self.event("warning", text=f"disarm: {exc}; forcing")
                await self.commander.disarm(force=True)
        except LinkError as exc:
            self._error = str(exc)
            self.event("error", text=f"{exc}: the vehicle may still be armed")
            self.say(f"ERROR: {exc}")
            self._done.set()
            return
        finally:
            idle.cancel()
        self.set_phase("disarmed")
        self.say("disarmed")
        self._done.set()

    def _mocap_rejected(self) -> dict[str, int]:
        """Mocap frames rejected, by reason: the source's and the prediction gate's."""
        rejected = dict(self.mocap.stats.rejected)
        if self._mismatches:
            rejected["prediction_mismatch"] = self._mismatches
        return rejected

    def _log_rejections(self, now: float) -> None:
        for reason, count in self._mocap_rejected().items():
            seen = self._rejected_logged.get(reason, 0)
            if count > seen:
                self.event("rejected", source="mocap", reason=reason, count=count - seen)
                self._rejected_logged[reason] = count
                if reason in _DISAGREEMENT:
                    self._disagreed_at = now

    def _on_vehicle(self, kind: str, data: dict) -> None:
        if kind == "statustext":
            self.event("statustext", **data)
        else:
            self.event(kind, **data)

    # -- signals ----------------------------------------------------------------------------
    def _install_signals(self) -> None:
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, self._on_signal, sig)

    def _remove_signals(self) -> None:
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(sig)

    async def _disarm_if_armed(self) -> None:
        if self.telemetry.state.armed:
            try:
                await self.commander.disarm(force=True)
            except LinkError as exc:
                self.say(f"disarm after the interruption: {exc}")

    def _on_signal(self, sig: int) -> None:
        self.signals += 1
        name = signal.Signals(sig).name
        if self.t_takeoff is None:  # not flying yet: stop the pre-flight / arming, disarm if armed
            self.event("failsafe", kind="operator", action="abort before takeoff", text=name)
            self._main_task.cancel()
            return
        if self.signals == 1:
            self.event("failsafe", kind=OPERATOR, action=CONTROLLED_LANDING, text=name)
            self.say(f"{name}: landing (again to disarm now)")
            self.failsafes.append(Failsafe(OPERATOR, CONTROLLED_LANDING, self.t()))
            self._operator_signal = name
            if self.phase in ("takeoff", "track"):
                self._land_here()
        else:
            self.event("failsafe", kind=OPERATOR, action="disarm now", text=name)
            self.failsafes.append(Failsafe(OPERATOR, "disarm now", self.t()))
            self.say(f"{name}: disarming now")
            asyncio.get_running_loop().create_task(self._disarm(force=True))

    # -- reporting --------------------------------------------------------------------------
    def _status(self, t: float) -> None:
        st = self.ctrl.state
        err = math.nan
        if self.ref is not None and self.frame is not None:
            t_meas = self.t_ref(self.frame.t_capture - self._t_start)
            err = float(np.linalg.norm(self.frame.position - self.ref(t_meas).p))
        recent = self.latency.recent
        self.say(status_line(Status(
            phase=self.phase, t=t, error_m=err, h=st.h, mocap_hz=self.mocap.stats.rate_hz,
            link_hz=self._link_rate(), loop_ms=1e3 * float(np.median(recent)) if recent else 0.0,
            mode=self.telemetry.state.mode)))

    def _link_rate(self) -> float:
        """Messages per second from the vehicle since the previous status line."""
        total = sum(self.link.stats.received.values())
        now = self.clock()
        then, before = self._link_prev
        self._link_prev = (now, total)
        return (total - before) / max(now - then, 1e-9)

    def _vehicle_at_end(self) -> str:
        """The vehicle's last known state, for the ending's line."""
        heard = self.link.last_heard
        silent_s = math.inf if heard is None else self.clock() - heard
        if silent_s > self.cfg.link.link_timeout_s:
            return f"the vehicle not heard for {silent_s:.1f} s (its own failsafe acts)"
        return "still armed" if self.telemetry.state.armed else "disarmed"

    def _summary(self) -> dict[str, Any]:
        # Those counted since the loop's last check (during the disarm's wait) too.
        self._log_rejections(self.clock())
        tr = self.cfg.trajectory
        table = _read_table(self.run_dir / "control.csv", self.log)
        t_to = self.t_takeoff or 0.0
        summary = (table_summary(CONTROL, table, self.ctrl.state.jumps, t_to + tr.takeoff_s,
                                 t_to + tr.land_at_s) if len(table) else {})
        if len(table):
            # The yaw correction starts with the takeoff: count it from there.
            early = CONTROL.column(table, "t") <= t_to + tr.takeoff_s + 10.0
            q = CONTROL.quantity(table[early], "q")
            yaw = unwrapped_yaw(q)
            summary["yaw_travel_deg"] = float(np.degrees(yaw[-1] - yaw[0]))
        lat = self.latency
        flown = max(self.clock() - self._first_frame_t, 1e-9)
        summary.update({
            "latency_p50_ms": 1e3 * lat.percentile(50),
            "latency_p99_ms": 1e3 * lat.percentile(99),
            "latency_max_ms": 1e3 * lat.max_s if lat.count else math.nan,
            "mocap_rate_hz": self.mocap.stats.accepted / flown,
            "missed_frames": self.mocap.stats.dropped,
            "late_frames": self.late,
            "mocap_rejected": self._mocap_rejected(),
            "failsafes": [f.kind for f in self.failsafes],
            "link_messages": sum(self.link.stats.received.values()),
            "link_rejected": dict(sorted(self.link.stats.rejected.items())),
            "link_bad_frames": self.link.stats.bad,
            "link_foreign_messages": self.link.stats.foreign,
            "timesync_rtt_ms": (1e3 * self.timesync.rtt_s if self.timesync.rtt_s is not None
                                else math.nan),
            "level": self.cfg.controller.level, "h0": self.cfg.controller.h0,
            "wall_s": self.clock() - self._t_start,
        })
        ending = flight_ending(self.failsafes, self._vehicle_at_end(), self._operator_signal,
                               self._error)
        summary["ending"] = {"exit_status": ending.exit_status, "text": ending.text}
        return summary


def _read_table(path: Path, log: FlightLog) -> np.ndarray:
    log.flush()
    rows = path.read_text().splitlines()[1:]
    if not rows:  # no control step was flown
        return np.zeros((0, CONTROL.width))
    return np.genfromtxt(rows, delimiter=",").reshape(-1, CONTROL.width)
