"""The vehicle's parameters a flight sets before arming: the offboard-loss timeout.

In a link outage the ground station cannot send, so what the vehicle flies then is the last
setpoint it received: a body-rate command, held open loop until its offboard-loss timeout runs
out and its own failsafe takes over (PX4: COM_OF_LOSS_T, 1 s by default, then a landing;
ArduPilot: GUID_TIMEOUT, then level at its height). A rate held for 1 s tilts the vehicle by
that rate times a second: 56.6 deg in the SITL takeoff's turn, 7.8 m away before it landed
(issue 19). Setpoints that level the vehicle once the station notices the silence never
reach a vehicle that hears nothing either, and a rate setpoint cannot be made safe to hold
without taking its authority from the law. So the one thing the station can do for that hold
is keep it short: ``link.offboard_loss_timeout_s`` (0.6 s: longer than the station's stalls
and the short outages it is to fly through, 0.45 s and 0.5 s; 31 deg in that turn) is set on
the vehicle while the setpoints stream before OFFBOARD is asked for, and confirmed (no time
added to the flight). The vehicle keeps the value (a PX4 parameter is saved): the run's events
log it (``param``).
"""

from __future__ import annotations

from gcs_hybrid.errors import FlightError, LinkError
from gcs_hybrid.flight.context import Context
from gcs_hybrid.mavlink.autopilot import offboard_loss_param
from gcs_hybrid.mavlink.commands import Commander


async def set_offboard_loss_timeout(ctx: Context, commander: Commander) -> None:
    """Set the vehicle's offboard-loss timeout to ``link.offboard_loss_timeout_s`` [s] (None:
    left as it is); FlightError (nothing armed) if the vehicle does not confirm it."""
    value = ctx.cfg.link.offboard_loss_timeout_s
    if value is None:
        return
    name = offboard_loss_param(ctx.cfg.link.autopilot)
    try:
        await commander.set_param(name, value)
    except LinkError as exc:
        raise FlightError(f"link.offboard_loss_timeout_s: {exc}; not armed") from None
    ctx.event("param", name=name, value=value)
    ctx.say(f"{name} = {value:g} s (link.offboard_loss_timeout_s)")
