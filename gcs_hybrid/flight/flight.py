"""A flight over MAVLink: pre-flight checks, arm, offboard, takeoff along the reference's C4 blend
to the trajectory, the trajectory, landing, disarm; with the failsafes of a lab flight.

The pre-flight checks are the GO / NO-GO table (:mod:`gcs_hybrid.preflight`, :mod:`.preflight`):
a NO-GO refuses to arm (exit status 1) unless ``force``; a ``dry_run`` ends after the table.

The loop is driven by mocap frames: each is Kalman-filtered; at the control rate the newest one is
predicted to the send time (the mocap latency measured with TIMESYNC and the commands already
sent), the hybrid controller runs, and SET_ATTITUDE_TARGET goes out. The takeoff's first step is
at its start, on the newest frame fused at arming (the reference's time 0), and the control steps
keep the grid of control periods from it while frames keep coming (as ``gcs-hybrid sim`` steps
from its t = 0 after ``sim.rest_s``). Failsafes, each logged:
- no valid frame for longer than a control period: fly on prediction, for at most
  ``flight.mocap_timeout_s``; then the vehicle's own LAND mode (the ground station has no pose:
  ``mocap_timeout``, or ``mocap_disagreement`` if frames kept arriving but were rejected: by the
  source's pose gate, or too far from the filter's prediction: ``estimator.gate_m``);
- a frozen tracker (``mocap_frozen``): the vehicle's own LAND mode, as without a pose;
- outside the ``flight.geofence_*`` box (the measured position, or the one predicted to now): a
  controlled landing where it is;
- the vehicle silent for ``link.link_timeout_s`` (``link_lost``): setpoints stop and the vehicle's
  own offboard-loss failsafe lands it; the ground station waits for its disarm (it sees it if the
  link comes back) and stops after ``failsafes.VEHICLE_GONE_S`` of silence;
- the vehicle taken out of the station's hands (:mod:`.taken`: disarmed, put in another mode,
  restarted, flying another sender's setpoints): named, setpoints stopped or the vehicle's LAND;
- first SIGINT / SIGTERM: a controlled landing, then disarm; second: disarm now.
Before arming, the vehicle's offboard-loss timeout is set (:mod:`.vehicle_params`): what it holds
in a link outage is the last rate setpoint, for that long.
A controlled landing ends in a touchdown (:mod:`.touchdown`): on the floor the thrust ramps to
idle, so that the vehicle's land detector says ON_GROUND, and the flight disarms.
While the link is up, the landings of the ground station's failsafes are its own controlled
landing; the vehicle's LAND is used only without a pose (mocap timeout, a frozen tracker), without
a link, or against another sender of setpoints.
How the flight ended (exit status, one line) is in the summary's ``ending`` (:mod:`.ending`).
Real vehicle and SITL share this code; only the endpoints and the clock differ: a real flight
runs on the host's monotonic clock, a SITL flight by default in the vehicle's simulated time
(:mod:`gcs_hybrid.clock`): every time read, timeout and wait here is the ``clock``'s.

The parts: :mod:`.phases` (which phase follows which), :mod:`.mocap_intake` (frames to the
filter), :mod:`.control_step` (a step of the controller), :mod:`.failsafes` (the monitor, pure)
and :mod:`.response` (its actions, the disarm), :mod:`.operator` (signals), :mod:`.report`
(status line, summary), :mod:`.touchdown`; :class:`Flight` runs them.
"""

from __future__ import annotations

import asyncio
import math
import sys
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from gcs_hybrid.clock import Clock, wall_clock
from gcs_hybrid.config import Config
from gcs_hybrid.errors import FlightError, MocapSourceError
from gcs_hybrid.flight.context import Connections, Context
from gcs_hybrid.flight.control_step import ControlStep
from gcs_hybrid.flight.course import Course
from gcs_hybrid.flight.heap import frozen_heap
from gcs_hybrid.flight.mocap_intake import MocapIntake
from gcs_hybrid.flight.operator import OperatorSignals
from gcs_hybrid.flight.phases import Phase, Phases, advance
from gcs_hybrid.flight.preflight import dry_run_summary, go_or_refuse, preflight_checks
from gcs_hybrid.flight.priority import raised_priority
from gcs_hybrid.flight.report import Report, with_lost_logs
from gcs_hybrid.flight.response import FailsafeResponse
from gcs_hybrid.flight.touchdown import Touchdown
from gcs_hybrid.flight.uplink import Uplink
from gcs_hybrid.flight.vehicle_params import set_offboard_loss_timeout
from gcs_hybrid.mavlink.autopilot import offboard_mode
from gcs_hybrid.mavlink.link import LinkError, MavlinkLink
from gcs_hybrid.mocap.pipeline import PoseFrame
from gcs_hybrid.runlog.flight_log import FlightLog
from gcs_hybrid.runlog.schema import CONTROL

#: The control loop's nice decrement where permitted, on the wall clock its session group's too,
#: as the SITL vehicle's (see gcs_hybrid.flight.priority).
_LOOP_NICE = 5


def flight_config(cfg: Config) -> Config:
    """The config as flown: the trajectory's clock starts when the takeoff blend ends, and the
    landing starts after ``flight.duration_s`` of trajectory."""
    if cfg.trajectory.takeoff_s <= 0:
        raise FlightError("trajectory.takeoff_s: expected a takeoff blend > 0 s for a flight")
    return cfg.replace({"trajectory.start_s": cfg.trajectory.takeoff_s,
                        "trajectory.land_at_s": cfg.trajectory.takeoff_s + cfg.flight.duration_s})


class Flight:
    """One flight of one vehicle on ``clock`` (default: the host's). ``run()`` returns the
    summary (also written to summary.json)."""

    def __init__(self, cfg: Config, run_dir: Path, out: TextIO = sys.stdout,
                 clock: Clock | None = None, *, dry_run: bool = False, force: bool = False) -> None:
        self.cfg = flight_config(cfg)
        self.clock, self.dry_run, self.force = (clock := clock or wall_clock()), dry_run, force
        self.log = FlightLog(run_dir, self.cfg, CONTROL.columns, clock)
        self.ctx = Context(self.cfg, clock, run_dir, self.log, out)
        self.phases = Phases(lambda phase: self.ctx.event("phase", phase=phase))
        self.course = Course(self.cfg)
        self.intake = MocapIntake(self.cfg.estimator, self.ctx.event, clock)
        self._idle_task: asyncio.Task | None = None
        #: The mocap frames of the preflight phase (the GO / NO-GO checks' window).
        self._watch: list[PoseFrame] = []

    def attach(self, conn: Connections, task: asyncio.Task | None) -> None:
        """Build the parts that act through ``conn``; ``task`` is the one an operator's signal
        before the takeoff cancels."""
        self.conn = conn
        self.uplink = Uplink(self.ctx, conn.link, conn.echo)
        self.control = ControlStep(self.cfg, self.uplink.setpoint, self.clock)
        self.response = FailsafeResponse(self.ctx, conn, self.phases, self.course, self.intake,
                                         self.uplink, self.control)
        self.operator = OperatorSignals(self.ctx, self.phases, self.course, self.response, task)
        self.touchdown = Touchdown(conn, self.phases, self.course, self.intake, self.uplink,
                                   self.response)
        self.report = Report(self.ctx, conn, self.course, self.intake, self.control,
                             self.response, self.operator)

    async def run(self) -> dict[str, Any]:
        with raised_priority(_LOOP_NICE, not self.clock.simulated) as priority, frozen_heap():
            return await self._run(priority)

    async def _run(self, priority: str) -> dict[str, Any]:
        self.ctx.start()
        try:
            link = MavlinkLink(self.cfg.link, self.log.tlog, self.clock, self.ctx.event)
        except LinkError:
            self.log.close(None)
            raise
        self.attach(Connections.over(self.cfg, link, self.ctx.event), asyncio.current_task())
        summary: dict[str, Any] | None = None
        pump = None
        self.operator.install()
        try:
            link.start()
            self.conn.timesync.start()
            try:
                await self.conn.mocap.start()
            except MocapSourceError as exc:
                raise FlightError(str(exc)) from None
            # Frames are taken from the source from the start, so that none is dropped unread
            # while the pre-flight checks run; those that wait are fused before the flight.
            pump = asyncio.get_running_loop().create_task(self._pump())
            self.phases.start()
            self.ctx.event("preflight", check="priority", text=priority)
            checks = await preflight_checks(self.ctx, self.conn, self._watch, self.dry_run)
            if self.dry_run:
                return (summary := dry_run_summary(checks))
            overridden = go_or_refuse(self.ctx, checks, self.force)
            await self._wait_mocap()
            await self._arm()
            await self._fly()
            summary = self.report.summary()
            summary.update({"checks": [c.to_dict() for c in checks], "overridden": overridden})
            return summary
        except asyncio.CancelledError:
            if self.operator.count == 0:
                raise
            await self.response.disarm_if_armed()
            raise FlightError(f"interrupted by the operator in the {self.phases.phase} phase, "
                              f"before takeoff: nothing flown") from None
        finally:
            await self._close(pump, summary)

    async def _close(self, pump: asyncio.Task | None, summary: dict[str, Any] | None) -> None:
        self.operator.remove()
        for task in (self._idle_task, self.response.land_task, pump):
            if task is not None:
                task.cancel()
        if pump is not None:
            await asyncio.gather(pump, return_exceptions=True)
        await self.conn.close()
        self.log.close(summary, with_lost_logs)

    async def _pump(self) -> None:
        async for frame in self.conn.mocap:
            self.intake.put(frame)
            if self.phases.phase is Phase.PREFLIGHT:
                self._watch.append(frame)

    async def _wait_mocap(self) -> None:
        frame = await self.intake.first(self.cfg.flight.wait_mocap_s, self.cfg.mocap_input.url)
        self.ctx.say(f"mocap: first frame at {np.round(frame.position, 3)} m (NED)")

    async def _arm(self) -> None:
        self.control.hold(self.clock())
        self._idle_task = asyncio.get_running_loop().create_task(self.uplink.stream_idle())
        self.phases.enter(Phase.ARMING)
        await asyncio.gather(self.clock.sleep(self.cfg.link.setpoint_stream_s),  # meanwhile:
                             set_offboard_loss_timeout(self.ctx, self.conn.commander))
        mode = offboard_mode(self.cfg.link.autopilot)
        await self.conn.commander.set_mode(mode)  # PX4 takes OFFBOARD only with setpoints
        await self.conn.commander.arm()
        self.ctx.say(f"armed, {mode.name}")
        self.intake.watch()
        frame = self.intake.frame
        self.course.start(self.ctx.t(), None if frame is None else frame.position)
        self._idle_task.cancel()
        self._idle_task = None
        self.phases.enter(Phase.TAKEOFF)

    async def _fly(self) -> None:
        period = 1.0 / self.cfg.controller.rate_hz
        next_tick, last_status = self.course.t_takeoff, -math.inf
        done, wait = self.response.done, 0.0  # no wait first: a step at the takeoff's start
        while not done.is_set():
            fresh, wait = await self.intake.receive(wait), period
            now = self.clock()
            self.log.poll()
            t = self.ctx.t(now)
            await self.response.check(now)
            if done.is_set() or self.phases.phase is Phase.VEHICLE_LAND:
                continue
            if t >= next_tick and self.intake.frame is not None:
                if self.phases.phase is Phase.TOUCHDOWN:
                    self.touchdown.send(now)
                else:
                    self._control(now, fresh)
                next_tick = max(next_tick + period, t + 0.5 * period)
            if now - last_status >= 1.0 / self.cfg.flight.status_hz:
                last_status = now
                self.report.status(t, self.phases.phase)
            t_ref = self.course.t_ref(t)
            if (phase := advance(self.phases.phase, t_ref, self.cfg.trajectory)) is not None:
                self.phases.enter(phase)
            else:
                await self.touchdown.check(now, t_ref, self.control.history.thrust_cmd)

    def _control(self, now: float, fresh: PoseFrame | None) -> None:
        frame, kf, state = self.intake.frame, self.intake.kf, self.conn.telemetry.state
        step = self.control.step(self.ctx.t_start, now, frame, kf, fresh,
                                 self.conn.timesync.one_way_s, state.rates, self.course.at)
        self.uplink.forward(frame, kf, step.w)
        if step.jumped:
            st = self.control.ctrl.state
            self.ctx.event("jump", h=st.h, eta1=st.eta1)
        self.log.row(step.row)
