"""The flight's response to its failsafes (decided by :mod:`gcs_hybrid.flight.failsafes` and
:mod:`gcs_hybrid.flight.taken`, on what :mod:`gcs_hybrid.flight.watch` gathers): a controlled
landing from where the vehicle is, or setpoints stopped and the vehicle's own landing watched
(its LAND mode asked for without a pose), or the vehicle left to whoever took it (watched until
it is disarmed, or on the ground), or the flight's end (the vehicle disarmed, not by it); and
the disarm that ends a flight."""

from __future__ import annotations

import asyncio
import math

from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.flight import failsafes
from gcs_hybrid.flight.context import Connections, Context
from gcs_hybrid.flight.control_step import ControlStep
from gcs_hybrid.flight.course import Course
from gcs_hybrid.flight.ending import Failsafe
from gcs_hybrid.flight.failsafes import Action, Trigger, VehicleLand
from gcs_hybrid.flight.mocap_intake import MocapIntake
from gcs_hybrid.flight.phases import Phase, Phases
from gcs_hybrid.flight.uplink import Uplink
from gcs_hybrid.flight.watch import VehicleWatch
from gcs_hybrid.mavlink.autopilot import land_mode
from gcs_hybrid.mavlink.link import LinkError


class FailsafeResponse:
    """The failsafes taken (``failsafes``), the error that ended the flight if the vehicle did
    not answer (``error``), and ``done``: set when the flight is over. ``watch`` gathers what
    the failsafes judge (with ``control``'s commands); ``disarming``: the station's own disarm
    is under way."""

    def __init__(self, ctx: Context, conn: Connections, phases: Phases, course: Course,
                 intake: MocapIntake, uplink: Uplink, control: ControlStep) -> None:
        self.ctx, self.conn, self.phases, self.course = ctx, conn, phases, course
        self.intake, self.uplink = intake, uplink
        self.watch = VehicleWatch(ctx, conn, intake, control)
        self.failsafes: list[Failsafe] = []
        self.error: str | None = None
        self.done = asyncio.Event()
        self.disarming = False
        self._handed_over = False
        self._link_lost_t: float | None = None  #: when found silent [s]; None: heard (again)
        self._vehicle_land_t = math.inf
        self._battery = failsafes.BatteryWatch(ctx.cfg.flight.min_battery_v)
        self.land_task: asyncio.Task | None = None
        self._checked_at: float | None = None  #: clock time [s] of the last check

    async def check(self, now: float) -> None:
        """Log the mocap rejections, and act on the failsafe that holds at clock time ``now``."""
        mocap = self.conn.mocap.stats
        self.intake.log_rejections(mocap.rejected)
        silent_s = self.conn.silent_s(now)
        gap, self._checked_at = 0.0 if self._checked_at is None else now - self._checked_at, now
        phase = self.phases.phase
        self.watch.observe(phase)
        if phase is Phase.VEHICLE_LAND:
            self._watch_vehicle_land(now, silent_s)
            return
        st = self.conn.telemetry.state
        t_takeoff = self.course.t_takeoff
        trigger = self.watch.trigger(
            phase, now, silent_s, self.intake.health(now, mocap.since_accepted, gap),
            None if t_takeoff is None else self.ctx.t_start + t_takeoff, self.disarming,
            self._battery.low_for(now, st.battery_v, st.battery_t))
        if trigger is not None:
            if trigger.kind == "link_lost":
                self._link_lost_t = now
            self.fire(trigger)

    def _watch_vehicle_land(self, now: float, silent_s: float) -> None:
        """While the vehicle lands itself: its restart or its disarm ends the flight; the link's
        loss is a failsafe (once), its return is logged; a bounded wait."""
        if (restart := self.watch.restarted(self.ctx.t_start + self.course.t_takeoff)):
            self.fire(restart)
            return
        st = self.conn.telemetry.state
        seen = failsafes.vehicle_land_check(
            self.ctx.cfg, now, st.armed, silent_s, st.heartbeat_t, self._vehicle_land_t,
            self._link_lost_t, self._handed_over,
            st.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND)
        if seen is VehicleLand.DISARMED:
            self.ctx.say("disarmed by the vehicle after its landing")
        elif seen is VehicleLand.ON_GROUND:
            self.ctx.say(f"the vehicle is on the ground in {st.mode}, still armed: it is no "
                         f"longer this flight's")
        elif seen is VehicleLand.SILENT:
            self.ctx.event("warning", kind="vehicle_silent",
                           text=f"no message from the vehicle for {silent_s:.1f} s during its "
                                f"landing: the flight ends")
            self.ctx.say("warning: the vehicle is silent during its landing; the flight ends")
        elif seen is VehicleLand.TIMED_OUT:
            self.ctx.event("warning", text=f"still armed {failsafes.VEHICLE_LAND_WAIT_S:g} s "
                                           f"after LAND")
        elif seen is VehicleLand.LINK_LOST:
            self._link_lost_t = now
            if all(f.kind != "link_lost" for f in self.failsafes):
                self.fire(failsafes.link_lost(silent_s))
        elif seen is VehicleLand.LINK_BACK:
            self.ctx.event("link", state="back", mode=st.mode, armed=st.armed,
                           since_noticed_s=round(now - self._link_lost_t, 3))
            self._link_lost_t = None
            self.ctx.say(f"the vehicle is heard again: {st.mode}, "
                         f"{'armed' if st.armed else 'disarmed'}; waiting for its disarm")
        if seen in (VehicleLand.DISARMED, VehicleLand.SILENT, VehicleLand.TIMED_OUT,
                    VehicleLand.ON_GROUND):
            self.done.set()

    def fire(self, trigger: Trigger) -> None:
        """Log the failsafe and take its action."""
        self.failsafes.append(Failsafe(trigger.kind, trigger.action, self.ctx.t()))
        self.ctx.event("failsafe", kind=trigger.kind, action=trigger.action, text=trigger.reason)
        self.ctx.say(f"FAILSAFE {trigger.kind}: {trigger.reason} -> {trigger.action}")
        if trigger.action is Action.CONTROLLED_LANDING:
            self.land_here()
            return
        if trigger.action is Action.END:  # disarmed, not by the station: nothing left to fly
            self.phases.enter(Phase.DISARMED)
            self.done.set()
            return
        self._handed_over = trigger.action is Action.HAND_OVER
        if self.phases.phase is not Phase.VEHICLE_LAND:  # setpoints stop; the vehicle lands
            self.phases.enter(Phase.VEHICLE_LAND)
            self._vehicle_land_t = self.ctx.clock()
        if trigger.action is Action.VEHICLE_LAND_MODE:
            # Not awaited: the loop goes on watching the link while the vehicle is asked.
            self.land_task = asyncio.get_running_loop().create_task(self._ask_land_mode())

    async def _ask_land_mode(self) -> None:
        try:
            await self.conn.commander.set_mode(land_mode(self.ctx.cfg.link.autopilot))
        except LinkError as exc:
            self.ctx.event("warning", text=f"LAND mode not confirmed ({exc}); setpoints stop, "
                                           f"the vehicle's offboard-loss failsafe lands it")

    def land_here(self) -> None:
        """Switch the reference to a C4 descent from where the vehicle is now."""
        frame = self.intake.frame
        self.course.land_here(self.ctx.t(), None if frame is None else frame.position)
        self.phases.enter(Phase.LAND)

    async def disarm(self, force: bool) -> None:
        """Motors to idle, disarm (forced if the vehicle refuses); idle setpoints stream meanwhile
        so that the vehicle's offboard-loss failsafe does not act while the ACK is awaited. If it
        never confirms, the flight ends with that error (and its summary)."""
        self.disarming = True
        for _ in range(3):  # motors to idle before the disarm
            self.uplink.idle()
        idle = asyncio.get_running_loop().create_task(self.uplink.stream_idle())
        try:
            try:
                await self.conn.commander.disarm(force=force)
            except LinkError as exc:
                self.ctx.event("warning", text=f"disarm: {exc}; forcing")
                await self.conn.commander.disarm(force=True)
        except LinkError as exc:
            self.error = str(exc)
            self.ctx.event("error", text=f"{exc}: the vehicle may still be armed")
            self.ctx.say(f"ERROR: {exc}")
            self.done.set()
            return
        finally:
            idle.cancel()
        if self.phases.phase is not Phase.DISARMED:  # a second disarm that raced the first
            self.phases.enter(Phase.DISARMED)
        self.ctx.say("disarmed")
        self.done.set()

    async def disarm_if_armed(self) -> None:
        """After the operator's abort before takeoff: a forced disarm, if armed."""
        if self.conn.telemetry.state.armed:
            try:
                await self.conn.commander.disarm(force=True)
            except LinkError as exc:
                self.ctx.say(f"disarm after the interruption: {exc}")
