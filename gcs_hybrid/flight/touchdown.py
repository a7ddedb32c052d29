"""The touchdown that ends the ground station's controlled landing.

The landing's reference reaches the floor and holds it there, so the controller holds the vehicle
on the floor at about hover thrust. An autopilot's land detector does not call that landed: PX4's
asks for a throttle near its minimum for LNDMC_TRIG_TIME (1 s), ArduPilot's for the motors at
their lower limit. So once the reference and the vehicle are on the floor the thrust is ramped
from its last command to idle, body rates zero, and the flight disarms on the vehicle's ON_GROUND
(or, without one, :data:`LANDED_WAIT_S` after the ramp: disarmed, forced if refused). A
landing whose vehicle is not near the floor :data:`LANDING_OVERTIME_S` after its reference got
there (held up, or ``flight.floor_z_m`` wrong) is handed to the vehicle's own LAND mode: its
descent and its land detector (failsafe ``landing_unfinished``).

The rules are pure functions of time; :class:`Touchdown` applies them to a flight.
"""

from __future__ import annotations

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.flight.context import Connections
from gcs_hybrid.flight.course import Course
from gcs_hybrid.flight.failsafes import Action, Trigger
from gcs_hybrid.flight.mocap_intake import MocapIntake
from gcs_hybrid.flight.phases import Phase, Phases
from gcs_hybrid.flight.response import FailsafeResponse
from gcs_hybrid.flight.uplink import Uplink

#: Within 5 cm above the floor (``flight.floor_z_m``) at the landing's end, the touchdown starts
#: [m, NED: up is negative].
LANDED_Z_M = -0.05
#: The thrust falls linearly from its last command to idle over this time [s].
TOUCHDOWN_RAMP_S = 0.3
#: After the ramp, this long without the vehicle's ON_GROUND: disarm anyway [s] (PX4's detector
#: needs 1 s at low throttle, and EXTENDED_SYS_STATE comes at 2 Hz).
LANDED_WAIT_S = 2.0
#: A landing not near the floor this long after its reference reached it goes to the vehicle's
#: own LAND [s].
LANDING_OVERTIME_S = 5.0


def touchdown_due(t_ref: float, landing_end: float, z_m: float | None, floor_z_m: float) -> bool:
    """Whether the touchdown starts at reference time ``t_ref`` [s]: the landing that ends at
    ``landing_end`` [s] is on the floor at NED ``floor_z_m`` [m], and the mocap sees the vehicle
    there too (its NED ``z_m`` [m] less than -:data:`LANDED_Z_M` above the floor; None: no
    pose, never). The vehicle's ON_GROUND alone does not start it: a stale one would cut the
    thrust in the air."""
    return t_ref >= landing_end and z_m is not None and z_m > floor_z_m + LANDED_Z_M


def landing_overtime(t_ref: float, landing_end: float, z_m: float | None,
                     floor_z_m: float) -> Trigger | None:
    """The failsafe of a landing that ends at ``landing_end`` [s] whose touchdown has not begun
    by reference time ``t_ref`` [s], :data:`LANDING_OVERTIME_S` after it (the vehicle at NED
    ``z_m`` [m], None: no pose; the floor at ``floor_z_m`` [m]); None before then."""
    if t_ref < landing_end + LANDING_OVERTIME_S:
        return None
    where = "no pose" if z_m is None else f"the vehicle at z {z_m:+.3f} m"
    return Trigger("landing_unfinished", f"{LANDING_OVERTIME_S:g} s after the landing's end, "
                   f"{where}, not within {-LANDED_Z_M:g} m above flight.floor_z_m "
                   f"{floor_z_m:+.3f} m", Action.VEHICLE_LAND_MODE)


def touchdown_thrust(elapsed_s: float, thrust0_N: float) -> float:
    """The thrust [N] ``elapsed_s`` [s] into the touchdown, from ``thrust0_N`` [N] to idle (0)."""
    return thrust0_N * min(max(1.0 - elapsed_s / TOUCHDOWN_RAMP_S, 0.0), 1.0)


def touchdown_over(elapsed_s: float, on_ground: bool) -> bool:
    """Whether to disarm ``elapsed_s`` [s] into the touchdown: the vehicle reports ON_GROUND, or
    it has not within :data:`LANDED_WAIT_S` of the ramp's end."""
    return on_ground or elapsed_s >= TOUCHDOWN_RAMP_S + LANDED_WAIT_S


class Touchdown:
    """A flight's touchdown: :meth:`check` starts it (phase TOUCHDOWN), or hands an unfinished
    landing to the vehicle, and ends it with ``response``'s disarm; :meth:`send` is its
    setpoint at a control step."""

    def __init__(self, conn: Connections, phases: Phases, course: Course, intake: MocapIntake,
                 uplink: Uplink, response: FailsafeResponse) -> None:
        self.conn, self.phases, self.course, self.intake = conn, phases, course, intake
        self.uplink, self.response = uplink, response
        self._t0 = 0.0
        self._thrust0_N = 0.0

    def _on_ground(self) -> bool:
        return self.conn.telemetry.state.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND

    async def check(self, now: float, t_ref: float, last_thrust_N: float) -> None:
        """At clock time ``now`` [s], reference time ``t_ref`` [s], with ``last_thrust_N`` [N]
        the last thrust commanded: in LAND, start the touchdown when due (or fire the overtime
        failsafe); in TOUCHDOWN, disarm when it is over."""
        if self.phases.phase is Phase.LAND:
            frame, floor = self.intake.frame, self.course.cfg.flight.floor_z_m
            z = None if frame is None else float(frame.position[2])
            if touchdown_due(t_ref, self.course.landing_end, z, floor):
                self._t0, self._thrust0_N = now, last_thrust_N
                self.phases.enter(Phase.TOUCHDOWN)
            elif (overtime := landing_overtime(t_ref, self.course.landing_end, z, floor)):
                self.response.fire(overtime)
        elif self.phases.phase is Phase.TOUCHDOWN and touchdown_over(now - self._t0,
                                                                       self._on_ground()):
            await self.response.disarm(False)

    def send(self, now: float) -> None:
        """The touchdown's setpoint at clock time ``now`` [s]: the ramped thrust, no rotation."""
        self.uplink.setpoint(touchdown_thrust(now - self._t0, self._thrust0_N), np.zeros(3))
