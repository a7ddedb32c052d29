"""The failsafe monitor (pure): from the time and what the flight knows (phase, link silence,
the mocap stream, position) and the configured limits, the failsafe to act on, or None. The
flight carries the action out (:mod:`gcs_hybrid.flight.response`).

- the vehicle silent for ``link.link_timeout_s`` (``link_lost``): the vehicle's own failsafe;
- no valid frame for ``flight.mocap_timeout_s``: the vehicle's LAND mode (``mocap_timeout``, or
  ``mocap_disagreement`` if frames kept arriving in time but were rejected as disagreeing;
  named by what was measured: :mod:`gcs_hybrid.flight.mocap_health`);
- a frozen tracker (``mocap_frozen``, :mod:`gcs_hybrid.mocap.frozen`): the vehicle's LAND mode,
  as without a pose;
- outside the ``flight.geofence_*`` box in takeoff or track, measured or predicted (the
  estimator's prediction to now: a vehicle flown on prediction, or whose frames lag it, is
  outside before its last frame says so): a controlled landing;
- the battery reported below ``flight.min_battery_v`` for :data:`LOW_BATTERY_S` in takeoff or
  track (``low_battery``, :class:`BatteryWatch`): a controlled landing.
The vehicle taken out of the ground station's hands is :mod:`gcs_hybrid.flight.taken`'s. While
the vehicle lands itself, or flies in a mode another put it in (:func:`vehicle_land_check`): its
disarm, its silence, a bounded wait, the link's loss and return, and (handed over) the vehicle
on the ground.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum, StrEnum

import numpy as np

from gcs_hybrid.config import Config
from gcs_hybrid.flight.mocap_health import MocapHealth
from gcs_hybrid.flight.phases import FLYING, Phase

VEHICLE_LAND_WAIT_S = 60.0  #: how long to wait for the vehicle's own LAND to disarm it
VEHICLE_GONE_S = 5.0  #: silent this long during its LAND: the link is lost, stop waiting
#: The battery below flight.min_battery_v this long [s] (every SYS_STATUS since the first low
#: one): land. Longer than a thrust transient's sag (the takeoff's, a correction's: a few tenths
#: of a second), and two of PX4's 1 Hz SYS_STATUS reports.
LOW_BATTERY_S = 2.0


class Action(StrEnum):
    """What a failsafe does (as logged): the ground station's own landing (it has pose and link),
    the vehicle's LAND mode (no pose), the vehicle's own offboard-loss failsafe (no link:
    setpoints stop), the vehicle handed over to the mode another put it in (setpoints stop, no
    mode asked back), the flight's end (a vehicle disarmed: nothing left to fly); the
    operator's abort before takeoff and disarm at once."""

    CONTROLLED_LANDING = "controlled landing"
    VEHICLE_LAND_MODE = "vehicle LAND mode"
    VEHICLE_FAILSAFE = "the vehicle's own failsafe"
    HAND_OVER = "setpoints stopped, the vehicle left in its mode"
    END = "setpoints stopped, the flight ends"
    ABORT = "abort before takeoff"
    DISARM_NOW = "disarm now"


@dataclass(frozen=True)
class Trigger:
    """A failsafe that fires: its kind (as logged), the one-line reason, and the action."""

    kind: str
    reason: str
    action: Action


def link_lost(silent_s: float) -> Trigger:
    return Trigger("link_lost", f"no message from the vehicle for {silent_s:.2f} s",
                   Action.VEHICLE_FAILSAFE)


class BatteryWatch:
    """How long the vehicle's battery has been reported below ``limit_v`` [V]: since the first of
    the reports below it that followed the last report at or above it (or without a voltage)."""

    def __init__(self, limit_v: float) -> None:
        self.limit_v = limit_v
        self._since: float | None = None

    def low_for(self, now: float, voltage_v: float | None, report_t: float | None) -> float:
        """At clock time ``now`` [s], the latest report ``voltage_v`` [V] (None: none or no
        voltage) received at ``report_t`` [s]: how long [s] the battery has been low (0: not)."""
        if voltage_v is None or report_t is None or voltage_v >= self.limit_v:
            self._since = None
            return 0.0
        if self._since is None:
            self._since = report_t
        return now - self._since


def check(cfg: Config, phase: Phase, now: float, silent_s: float, mocap: MocapHealth,
          position: np.ndarray | None, battery_v: float | None, battery_low_s: float, *,
          frozen: str | None = None, predicted: np.ndarray | None = None) -> Trigger | None:
    """The failsafe to act on at clock time ``now`` [s] in ``phase`` (not vehicle-land), the
    vehicle silent for ``silent_s`` [s], the mocap stream as ``mocap`` says, at ``position``
    [m, NED] (None: no frame), its battery reported at ``battery_v`` [V] and below the limit for
    ``battery_low_s`` [s], the frozen tracker's sign (``frozen``: why, None: none) and the
    position predicted to now (``predicted`` [m, NED], None: none); the first that holds, in the
    order above."""
    if phase not in FLYING:
        return None
    if silent_s > cfg.link.link_timeout_s:
        return link_lost(silent_s)
    if (lost := mocap.lost(cfg.flight.mocap_timeout_s)) is not None:
        return Trigger(*lost, Action.VEHICLE_LAND_MODE)
    if frozen is not None:
        return Trigger("mocap_frozen", f"frozen mocap: {frozen}", Action.VEHICLE_LAND_MODE)
    if phase in (Phase.TAKEOFF, Phase.TRACK):
        for what, where in (("position", position), ("predicted position", predicted)):
            if where is not None and not inside_geofence(cfg, where):
                return Trigger("geofence", f"{what} {np.round(where, 2)} m outside the box",
                               Action.CONTROLLED_LANDING)
    if battery_low_s >= LOW_BATTERY_S and phase in (Phase.TAKEOFF, Phase.TRACK):
        return Trigger("low_battery", f"battery {battery_v:.2f} V, below flight.min_battery_v "
                       f"{cfg.flight.min_battery_v:.2f} V for {battery_low_s:.1f} s",
                       Action.CONTROLLED_LANDING)
    return None


def inside_geofence(cfg: Config, position: np.ndarray) -> bool:
    """Whether ``position`` [m, NED] lies in the ``flight.geofence_*`` box (its faces in)."""
    lo, hi = np.array(cfg.flight.geofence_min_m), np.array(cfg.flight.geofence_max_m)
    return bool(np.all(position >= lo) and np.all(position <= hi))


class VehicleLand(Enum):
    """What happens while the vehicle lands itself."""

    DISARMED = "disarmed by the vehicle: the flight ends"
    SILENT = "silent for VEHICLE_GONE_S: the flight ends"
    TIMED_OUT = "still armed VEHICLE_LAND_WAIT_S after LAND: the flight ends"
    ON_GROUND = "handed over and on the ground (its land detector): the flight ends"
    LINK_LOST = "silent for link.link_timeout_s"
    LINK_BACK = "heard again after its loss"


def vehicle_land_check(cfg: Config, now: float, armed: bool, silent_s: float,
                       heartbeat_t: float | None, land_t: float,
                       link_lost_t: float | None, handed_over: bool = False,
                       on_ground: bool = False) -> VehicleLand | None:
    """At clock time ``now`` [s], the vehicle landing itself (or ``handed_over`` to another's
    mode) since ``land_t`` [s], silent for ``silent_s`` [s], its last HEARTBEAT at
    ``heartbeat_t``, found silent at ``link_lost_t`` (None: heard since), reported
    ``on_ground``: the first of :class:`VehicleLand` that holds, or None. A vehicle handed over
    need not disarm itself where it lands (PX4's SITL disarms only in AUTO.LAND): on the ground
    it is no longer the flight's."""
    if not armed:
        return VehicleLand.DISARMED
    if silent_s > VEHICLE_GONE_S:
        return VehicleLand.SILENT
    if now - land_t > VEHICLE_LAND_WAIT_S:
        return VehicleLand.TIMED_OUT
    if handed_over and on_ground:
        return VehicleLand.ON_GROUND
    if silent_s > cfg.link.link_timeout_s and link_lost_t is None:
        return VehicleLand.LINK_LOST
    if link_lost_t is not None and (heartbeat_t or -math.inf) > link_lost_t:
        return VehicleLand.LINK_BACK
    return None
