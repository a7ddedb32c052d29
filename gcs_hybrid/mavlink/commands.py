"""Command plugin: COMMAND_LONG with COMMAND_ACK, confirmed by the vehicle's HEARTBEAT, with
bounded retries (arm, disarm, set mode); parameters read and set (PARAM_VALUE answers)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.errors import CommandError, LinkError
from gcs_hybrid.mavlink.autopilot import Mode
from gcs_hybrid.mavlink.vehicle_state import VehicleTelemetry

if TYPE_CHECKING:  # annotations only: the SITL vehicle imports this without the asyncio link
    from gcs_hybrid.mavlink.link import MavlinkLink

#: MAV_CMD_COMPONENT_ARM_DISARM param2 that forces a disarm in flight (PX4 and ArduPilot).
#: pymavlink has no constant for it: the number is only in that parameter's description.
FORCE_DISARM = 21196


def _result_name(result: int) -> str:
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else str(result)


#: Longest wait [s] for the HEARTBEAT that shows an accepted command's effect. Vehicles send it
#: at 1 Hz, so the next one can come a full second after the ACK, plus the link's latency; a
#: wait of one period raced it (and every retry did again). 2.5 s also covers one lost HEARTBEAT.
_CONFIRM_S = 2.5


class Commander:
    """Sends commands to the target vehicle and waits until they have taken effect."""

    def __init__(self, link: MavlinkLink, telemetry: VehicleTelemetry) -> None:
        self.link, self.telemetry = link, telemetry

    async def command(self, command: int, params: tuple[float, ...], what: str,
                      confirmed: Callable[[], bool]) -> None:
        """Send ``command`` until ACCEPTED and ``confirmed()`` (by HEARTBEAT) holds. A command
        whose ACK does not come is sent again only if its effect does not show yet: a lost ACK
        of a command that took effect is not a failure.

        Raises CommandError naming ``what`` on DENIED / FAILED / UNSUPPORTED (with the vehicle's
        last STATUSTEXT) or when every retry timed out."""
        cfg = self.link.cfg
        p = tuple(params) + (0.0,) * (7 - len(params))
        confirm_s = max(cfg.command_timeout_s, _CONFIRM_S)
        ack = None
        for attempt in range(cfg.command_retries):
            self.link.send(self.link.mav.command_long_encode(
                cfg.target_system, cfg.target_component, command, attempt, *p))
            ack = await self.link.wait_for("COMMAND_ACK", lambda m: m.command == command,
                                           cfg.command_timeout_s)
            if ack is None:
                if confirmed():  # it took effect (HEARTBEAT), only its ACK was lost: no retry
                    return
                continue
            if ack.result not in (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_IN_PROGRESS):
                texts = list(self.telemetry.state.statustext)
                why = f" ({texts[-1]})" if texts else ""
                raise CommandError(f"{what}: {_result_name(ack.result)}{why}", command, ack.result)
            if await self._confirm(confirmed, confirm_s):
                return
        if await self._confirm(confirmed, confirm_s):
            return  # a try took effect; its ACK or the HEARTBEATs that showed it came late or lost
        raise CommandError(f"{what}: no confirmation after {cfg.command_retries} tries "
                           f"({cfg.command_timeout_s:g} s for the ACK, {confirm_s:g} s for the "
                           f"HEARTBEAT, each)", command, None if ack is None else ack.result)

    async def _confirm(self, confirmed: Callable[[], bool], timeout: float) -> bool:
        if confirmed():
            return True
        hb = await self.link.wait_for("HEARTBEAT", lambda m: confirmed(), timeout)
        return hb is not None or confirmed()

    async def arm(self) -> None:
        await self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), "arm",
                           lambda: self.telemetry.state.armed)

    async def disarm(self, force: bool = False) -> None:
        await self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
                           (0.0, float(FORCE_DISARM) if force else 0.0), "disarm",
                           lambda: not self.telemetry.state.armed)

    async def set_mode(self, mode: Mode) -> None:
        await self.command(mavlink.MAV_CMD_DO_SET_MODE,
                           (float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(mode.param2),
                            float(mode.param3)), f"set mode {mode.name}",
                           lambda: self.telemetry.state.mode == mode.name)

    async def read_param(self, name: str) -> float:
        """A parameter's value (PARAM_REQUEST_READ -> PARAM_VALUE), or LinkError."""
        cfg = self.link.cfg
        for _ in range(cfg.command_retries):
            self.link.send(self.link.mav.param_request_read_encode(
                cfg.target_system, cfg.target_component, name.encode(), -1))
            msg: Any = await self.link.wait_for(
                "PARAM_VALUE", lambda m: _param_id(m) == name, cfg.command_timeout_s)
            if msg is not None:
                return float(msg.param_value)
        raise LinkError(f"parameter {name}: no PARAM_VALUE after {cfg.command_retries} tries")

    async def set_param(self, name: str, value: float) -> None:
        """Set a REAL32 parameter (PARAM_SET), confirmed by the PARAM_VALUE that carries the new
        value (as float32); LinkError if none does after ``link.command_retries`` tries."""
        cfg = self.link.cfg
        wanted = float(np.float32(value))
        for _ in range(cfg.command_retries):
            self.link.send(self.link.mav.param_set_encode(
                cfg.target_system, cfg.target_component, name.encode(), value,
                mavlink.MAV_PARAM_TYPE_REAL32))
            msg = await self.link.wait_for(
                "PARAM_VALUE", lambda m: _param_id(m) == name and m.param_value == wanted,
                cfg.command_timeout_s)
            if msg is not None:
                return
        raise LinkError(f"parameter {name}: not set to {value:g} after {cfg.command_retries} "
                        f"tries (no PARAM_VALUE carrying it)")


def _param_id(msg: Any) -> str:
    pid = msg.param_id
    return (pid if isinstance(pid, str) else pid.decode(errors="replace")).rstrip("\x00")
