"""The vehicle taken out of the ground station's hands (pure): what the vehicle reports of itself
against what the station asked of it, in the phases its setpoints fly it.

From the takeoff the station expects the vehicle armed, in its offboard mode (PX4 OFFBOARD,
ArduPilot GUIDED_NOGPS), running since before the takeoff and flying the setpoints it sends.
Whatever else the vehicle reports is a failsafe that names it:

- ``vehicle_rebooted``: its boot time went back (ATTITUDE.time_boot_ms) since the takeoff: it
  restarted, and is disarmed (:attr:`Action.END`); judged while it lands itself too
  (:func:`restarted`): a restart is silence first, the link's loss, then a disarmed vehicle;
- ``vehicle_disarmed``: its HEARTBEAT says disarmed while the station did not disarm it
  (:attr:`Action.END`: there is nothing left to fly; a disarm in the touchdown is its end, by
  whomever: PX4 disarms a landed vehicle by itself);
- ``mode_change``: its HEARTBEAT names another mode (another system's command, a safety pilot's
  switch, the vehicle's own failsafe): :attr:`Action.HAND_OVER`, setpoints stop and no mode is
  asked back: whoever took the vehicle flies it;
- ``second_sender``: the vehicle's ATTITUDE_TARGET (the setpoint it flies) matched none the
  station sent (:mod:`gcs_hybrid.mavlink.echo`), and a HEARTBEAT received after it still says
  armed and offboard: another ground station's setpoints are flown. The vehicle's LAND
  (:attr:`Action.VEHICLE_LAND_MODE`) takes the setpoints from everyone. A HEARTBEAT is asked
  for at the mismatch, so that a disarm or a mode change (which also make the echo differ) is
  named for what it is within a round trip.
"""

from __future__ import annotations

from dataclasses import dataclass

from gcs_hybrid.flight.failsafes import Action, Trigger
from gcs_hybrid.flight.phases import FLYING, Phase

#: The failsafes of a vehicle taken from the station (their flight's exit status is
#: gcs_hybrid.flight.ending.EXIT_VEHICLE_TAKEN).
TAKEN = frozenset(("vehicle_rebooted", "vehicle_disarmed", "mode_change", "second_sender"))


@dataclass(frozen=True)
class Reported:
    """What the vehicle reported, on the ground station's clock [s]: ``armed`` and ``mode`` (its
    last HEARTBEAT's), when its boot time was last seen going back (``rebooted_t``) and when its
    echo last matched no setpoint sent (``foreign_t``, with what it showed: ``foreign``; None:
    never), and whether a HEARTBEAT came after that echo (``answered``)."""

    armed: bool
    mode: str
    rebooted_t: float | None = None
    foreign_t: float | None = None
    foreign: str = ""
    answered: bool = False


def restarted(reported: Reported, since: float) -> Trigger | None:
    """``vehicle_rebooted`` if the vehicle's boot time was seen going back from clock time
    ``since`` [s] (the takeoff) on; else None."""
    if reported.rebooted_t is None or reported.rebooted_t < since:
        return None
    return Trigger("vehicle_rebooted", "the vehicle's boot time went back: it restarted in "
                   "flight", Action.END)


def taken(phase: Phase, since: float, offboard: str, reported: Reported,
          disarming: bool) -> Trigger | None:
    """The failsafe of a vehicle taken from the station in ``phase``, judged on what was
    reported from clock time ``since`` [s] (the takeoff) on, the offboard mode's name
    ``offboard``; ``disarming``: the station's own disarm is under way. None: the vehicle is
    the station's."""
    if phase not in FLYING:
        return None
    r = reported
    if (restart := restarted(r, since)) is not None:
        return restart
    if not r.armed and not disarming and phase is not Phase.TOUCHDOWN:
        return Trigger("vehicle_disarmed", "the vehicle reports itself disarmed, not by the "
                       "ground station", Action.END)
    if r.mode != offboard:
        return Trigger("mode_change", f"the vehicle left {offboard} for {r.mode}, not asked "
                       f"for by the ground station", Action.HAND_OVER)
    if r.foreign_t is not None and r.foreign_t >= since and r.answered:
        return Trigger("second_sender", f"the vehicle flies a setpoint the ground station did "
                       f"not send ({r.foreign}), armed in {offboard}: another sender",
                       Action.VEHICLE_LAND_MODE)
    return None
