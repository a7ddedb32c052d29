"""The vehicle's checks: battery voltage (SYS_STATUS) at rest against ``flight.min_battery_v`` plus
the drop under the hover load ``flight.battery_sag_v``, disarmed,
and the offboard mode available: its autopilot the configured one, and on ArduPilot
GUID_OPTIONS taking the thrust as a thrust (pure)."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import Config
from gcs_hybrid.mavlink.autopilot import (
    GUID_OPTIONS_THRUST_BIT,
    guid_options_take_thrust,
    offboard_mode,
)
from gcs_hybrid.preflight.link_checks import enum_label
from gcs_hybrid.preflight.observations import Observations
from gcs_hybrid.preflight.verdict import CheckResult, judge

#: The MAV_AUTOPILOT of each ``link.autopilot``.
AUTOPILOTS = {"px4": mavlink.MAV_AUTOPILOT_PX4, "ardupilot": mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA}


def battery_check(battery_v: float | None, min_battery_v: float, sag_v: float) -> CheckResult:
    """The battery's voltage at rest [V] at least ``min_battery_v + sag_v`` [V], so that under the
    hover load it stays above ``min_battery_v`` (unknown: NO-GO)."""
    need = min_battery_v + sag_v
    limit = (f">= {need:.2f} V at rest (flight.min_battery_v {min_battery_v:.2f} "
             f"+ flight.battery_sag_v {sag_v:.2f})")
    if battery_v is None:
        return CheckResult("battery", judge(False), "not reported", limit,
                           "the vehicle sends no battery voltage in SYS_STATUS")
    return CheckResult("battery", judge(battery_v >= need), f"{battery_v:.2f} V", limit,
                       "charge or change the battery: under the hover load it would fall "
                       "below flight.min_battery_v")


def disarmed_check(obs: Observations, cfg: Config) -> CheckResult:
    hb = obs.link.heartbeat
    if hb is None:
        return CheckResult("disarmed", judge(False), "unknown (no HEARTBEAT)", "disarmed",
                           "the vehicle is not heard")
    return CheckResult("disarmed", judge(not hb.armed), "armed" if hb.armed else "disarmed",
                       "disarmed", "the vehicle is armed already: disarm it first")


def mode_check(obs: Observations, cfg: Config) -> CheckResult:
    """The configured autopilot's offboard mode is there to take: the HEARTBEAT's autopilot is
    ``link.autopilot``'s, and ArduPilot's GUID_OPTIONS has bit 3 (thrust as thrust)."""
    mode = offboard_mode(cfg.link.autopilot).name
    limit = f"{mode} of {cfg.link.autopilot} (link.autopilot)"
    hb = obs.link.heartbeat
    if hb is None:
        return CheckResult("offboard_mode", judge(False), "unknown (no HEARTBEAT)", limit,
                           "the vehicle is not heard")
    autopilot = enum_label("MAV_AUTOPILOT", hb.autopilot)
    if hb.autopilot != AUTOPILOTS[cfg.link.autopilot]:
        return CheckResult("offboard_mode", judge(False), f"autopilot {autopilot}", limit,
                           "link.autopilot names another autopilot than the vehicle's")
    if cfg.link.autopilot == "ardupilot":
        value = obs.guid_options
        ok = value is not None and guid_options_take_thrust(value)
        shown = "unread" if value is None else f"{int(value)}"
        return CheckResult("offboard_mode", judge(ok), f"{mode}, GUID_OPTIONS {shown}", limit,
                           f"GUID_OPTIONS bit {GUID_OPTIONS_THRUST_BIT} (thrust as thrust) is "
                           "not set: ArduPilot would read the thrust field as a climb rate")
    return CheckResult("offboard_mode", judge(True), f"{mode} ({autopilot})", limit)


def vehicle_checks(obs: Observations, cfg: Config) -> list[CheckResult]:
    fl = cfg.flight
    return [battery_check(obs.battery_v, fl.min_battery_v, fl.battery_sag_v),
            disarmed_check(obs, cfg),
            mode_check(obs, cfg)]
