"""What differs between autopilots: flight modes and how they are encoded (pure).

PX4 packs its mode into HEARTBEAT.custom_mode: main mode in bits 16-23, sub mode in bits 24-31;
MAV_CMD_DO_SET_MODE takes (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub). ArduPilot Copter uses
the mode number itself (GUIDED_NOGPS = 20, LAND = 9) in both places.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from types import ModuleType

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink


def pymavlink_enum(name: str, module: ModuleType, prefix: str, members: str,
                   doc: str) -> type[enum.IntEnum]:
    """An IntEnum ``name`` whose members (names separated by spaces) have the values of
    ``module``'s constants ``prefix + member``: pymavlink's numbers, not copies of them."""
    kind = enum.IntEnum(name, {m: getattr(module, prefix + m) for m in members.split()},
                        module=__name__)
    kind.__doc__ = doc
    return kind


Px4MainMode = pymavlink_enum("Px4MainMode", mavutil, "PX4_CUSTOM_MAIN_MODE_",
                             "MANUAL ALTCTL POSCTL AUTO ACRO OFFBOARD STABILIZED",
                             "PX4's main modes (pymavlink's ``PX4_CUSTOM_MAIN_MODE_*``).")
Px4AutoSubMode = pymavlink_enum("Px4AutoSubMode", mavutil, "PX4_CUSTOM_SUB_MODE_AUTO_",
                                "READY TAKEOFF LOITER MISSION RTL LAND",
                                "PX4's sub modes of AUTO (pymavlink's "
                                "``PX4_CUSTOM_SUB_MODE_AUTO_*``).")


#: ArduCopter's mode numbers by name (pymavlink's ``mode_mapping_acm``).
ARDUCOPTER = {name: number for number, name in mavutil.mode_mapping_acm.items()}


@dataclass(frozen=True)
class Mode:
    """A flight mode: its name and DO_SET_MODE parameters 2 and 3."""

    name: str
    param2: int
    param3: int = 0


def offboard_mode(autopilot: str) -> Mode:
    """The mode that takes SET_ATTITUDE_TARGET: PX4 OFFBOARD or ArduPilot GUIDED_NOGPS."""
    if autopilot == "px4":
        return Mode("OFFBOARD", Px4MainMode.OFFBOARD)
    return Mode("GUIDED_NOGPS", ARDUCOPTER["GUIDED_NOGPS"])


def land_mode(autopilot: str) -> Mode:
    """The vehicle's own landing mode: PX4 AUTO.LAND or ArduPilot LAND."""
    if autopilot == "px4":
        return Mode("AUTO.LAND", Px4MainMode.AUTO, Px4AutoSubMode.LAND)
    return Mode("LAND", ARDUCOPTER["LAND"])


def offboard_loss_param(autopilot: str) -> str:
    """The parameter that sets how long the vehicle flies its last offboard setpoint after the
    stream stops, before its own failsafe: PX4's COM_OF_LOSS_T (then COM_OBL_RC_ACT, a landing
    by default), ArduPilot's GUID_TIMEOUT (then level, holding its height)."""
    return "COM_OF_LOSS_T" if autopilot == "px4" else "GUID_TIMEOUT"


def enum_name(kind: type[enum.IntEnum], value: int) -> str | None:
    """The name of ``kind``'s member ``value``, None if it has none."""
    try:
        return kind(value).name
    except ValueError:
        return None


def heartbeat_mode(autopilot: str, custom_mode: int) -> Mode:
    """The mode a HEARTBEAT's custom_mode reports (name 'UNKNOWN(...)' if not known)."""
    if autopilot == "px4":
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        if main == Px4MainMode.AUTO:
            return Mode(f"AUTO.{enum_name(Px4AutoSubMode, sub) or sub}", main, sub)
        return Mode(enum_name(Px4MainMode, main) or f"UNKNOWN({main})", main)
    return Mode(mavutil.mode_mapping_acm.get(custom_mode, f"UNKNOWN({custom_mode})"), custom_mode)


def is_armed(base_mode: int) -> bool:
    return bool(base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


#: ArduPilot's GUID_OPTIONS bit that makes SET_ATTITUDE_TARGET's thrust field a thrust (not a
#: climb rate) in GUIDED / GUIDED_NOGPS.
GUID_OPTIONS_THRUST_BIT = 3


def guid_options_take_thrust(value: float) -> bool:
    return bool(int(value) & (1 << GUID_OPTIONS_THRUST_BIT))
