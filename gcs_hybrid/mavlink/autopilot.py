"""What differs between autopilots: flight modes and how they are encoded (pure).

PX4 packs its mode into HEARTBEAT.custom_mode: main mode in bits 16-23, sub mode in bits 24-31;
MAV_CMD_DO_SET_MODE takes (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub). ArduPilot Copter uses
the mode number itself (GUIDED_NOGPS = 20, LAND = 9) in both places.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

PX4_MAIN = {"MANUAL": 1, "ALTCTL": 2, "POSCTL": 3, "AUTO": 4, "ACRO": 5, "OFFBOARD": 6,
            "STABILIZED": 7}
PX4_AUTO_SUB = {"READY": 1, "TAKEOFF": 2, "LOITER": 3, "MISSION": 4, "RTL": 5, "LAND": 6}
ARDUCOPTER = {"STABILIZE": 0, "GUIDED": 4, "LAND": 9, "GUIDED_NOGPS": 20}


@dataclass(frozen=True)
class Mode:
    """A flight mode: its name and DO_SET_MODE parameters 2 and 3."""

    name: str
    param2: int
    param3: int = 0


def offboard_mode(autopilot: str) -> Mode:
    """The mode that takes SET_ATTITUDE_TARGET: PX4 OFFBOARD or ArduPilot GUIDED_NOGPS."""
    if autopilot == "px4":
        return Mode("OFFBOARD", PX4_MAIN["OFFBOARD"])
    return Mode("GUIDED_NOGPS", ARDUCOPTER["GUIDED_NOGPS"])


def land_mode(autopilot: str) -> Mode:
    """The vehicle's own landing mode: PX4 AUTO.LAND or ArduPilot LAND."""
    if autopilot == "px4":
        return Mode("AUTO.LAND", PX4_MAIN["AUTO"], PX4_AUTO_SUB["LAND"])
    return Mode("LAND", ARDUCOPTER["LAND"])


def heartbeat_mode(autopilot: str, custom_mode: int) -> Mode:
    """The mode a HEARTBEAT's custom_mode reports (name 'UNKNOWN(...)' if not known)."""
    if autopilot == "px4":
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        name = next((k for k, v in PX4_MAIN.items() if v == main), f"UNKNOWN({main})")
        if main == PX4_MAIN["AUTO"]:
            sub_name = next((k for k, v in PX4_AUTO_SUB.items() if v == sub), str(sub))
            return Mode(f"AUTO.{sub_name}", main, sub)
        return Mode(name, main)
    name = next((k for k, v in ARDUCOPTER.items() if v == custom_mode), f"UNKNOWN({custom_mode})")
    return Mode(name, custom_mode)


def is_armed(base_mode: int) -> bool:
    return bool(base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


#: ArduPilot's GUID_OPTIONS bit that makes SET_ATTITUDE_TARGET's thrust field a thrust (not a
#: climb rate) in GUIDED / GUIDED_NOGPS.
GUID_OPTIONS_THRUST_BIT = 3


def guid_options_take_thrust(value: float) -> bool:
    return bool(int(value) & (1 << GUID_OPTIONS_THRUST_BIT))
