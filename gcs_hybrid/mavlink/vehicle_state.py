"""Telemetry plugin: what the vehicle says about itself (HEARTBEAT mode and armed flag, body
rates from ATTITUDE, landed state, battery from SYS_STATUS, STATUSTEXT), kept current from the
link; and its restarts (:class:`BootClock`: ATTITUDE.time_boot_ms going back, for good)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.mavlink.autopilot import heartbeat_mode, is_armed

#: SYS_STATUS.voltage_battery when the vehicle reports no voltage.
UNKNOWN_VOLTAGE = 0xFFFF
#: How far [s] the vehicle's boot time may stray from the ground station's clock, run on from the
#: last ATTITUDE, before it is another timeline (link latency, reordering and jitter are less).
BOOT_SLACK_S = 1.0
#: ATTITUDEs in a row on another timeline that make it the vehicle's (one forged or garbled
#: time stamp is not a restart).
BOOT_CONFIRM = 3

if TYPE_CHECKING:  # annotations only: the SITL vehicle imports this without the asyncio link
    from gcs_hybrid.mavlink.link import MavlinkLink


@dataclass
class VehicleState:
    """The vehicle's last reported state. Times are the ground station's clock [s]."""

    heartbeat_t: float | None = None
    armed: bool = False
    mode: str = "UNKNOWN"
    autopilot_type: int | None = None
    rates: np.ndarray | None = None  #: body rates [rad/s FRD] from ATTITUDE
    rates_t: float | None = None
    attitude_time_s: float | None = None  #: ATTITUDE.time_boot_ms [s], the vehicle clock
    #: When the vehicle's boot time was last seen going back (it restarted) [s]; None: never.
    rebooted_t: float | None = None
    landed_state: int = mavlink.MAV_LANDED_STATE_UNDEFINED
    #: Battery voltage [V] from SYS_STATUS.voltage_battery (None: not reported, UINT16_MAX, or
    #: 0, which autopilots without a battery monitor send: no pack in use reads 0 V).
    battery_v: float | None = None
    #: Battery charge left (0..1) from SYS_STATUS.battery_remaining (None: not reported, -1).
    battery_remaining: float | None = None
    #: When the last SYS_STATUS came [s, the ground station's clock] (None: none yet).
    battery_t: float | None = None
    statustext: deque = field(default_factory=lambda: deque(maxlen=20))


class BootClock:
    """The vehicle's boot timeline against the ground station's clock: the offset
    (time_boot - clock) [s] of its ATTITUDEs. One more than :data:`BOOT_SLACK_S` off is a
    candidate timeline; :data:`BOOT_CONFIRM` in a row on it make it the vehicle's, and one that
    went back is a restart. A link outage keeps the offset (both clocks run on meanwhile)."""

    def __init__(self) -> None:
        self.offset: float | None = None
        self._candidate: float | None = None
        self._count = 0

    def see(self, boot_s: float, now: float) -> bool:
        """An ATTITUDE of ``boot_s`` [s since the vehicle's boot] received at clock time ``now``
        [s]: whether it confirms a restart."""
        off = boot_s - now
        if self.offset is None or abs(off - self.offset) <= BOOT_SLACK_S:
            self.offset, self._candidate = off, None
            return False
        if self._candidate is None or abs(off - self._candidate) > BOOT_SLACK_S:
            self._candidate, self._count = off, 0
        self._candidate, self._count = off, self._count + 1
        if self._count < BOOT_CONFIRM:
            return False
        restarted = off < self.offset
        self.offset, self._candidate = off, None
        return restarted


class VehicleTelemetry:
    """Subscribes to the link and keeps a :class:`VehicleState`; calls ``on_change(kind, data)``
    when the mode or the armed flag changes, when it restarts, and for each STATUSTEXT."""

    def __init__(self, link: MavlinkLink, autopilot: str, on_change=None) -> None:
        self.link, self.autopilot = link, autopilot
        self.state = VehicleState()
        self._boot = BootClock()
        self._on_change = on_change or (lambda kind, data: None)
        link.subscribe("HEARTBEAT", self._heartbeat)
        link.subscribe("ATTITUDE", self._attitude)
        link.subscribe("EXTENDED_SYS_STATE", self._ext)
        link.subscribe("SYS_STATUS", self._sys_status)
        link.subscribe("STATUSTEXT", self._text)

    def _heartbeat(self, msg: Any) -> str | None:
        if msg.type == mavlink.MAV_TYPE_GCS:
            return None
        if msg.get_srcComponent() != self.link.cfg.target_component:
            return "other_component"  # a camera or gimbal of the vehicle: not its autopilot
        st = self.state
        armed = is_armed(msg.base_mode)
        mode = heartbeat_mode(self.autopilot, msg.custom_mode).name
        if armed != st.armed:
            self._on_change("armed", {"armed": armed})
        if mode != st.mode:
            self._on_change("mode", {"mode": mode, "previous": st.mode})
        st.heartbeat_t, st.armed, st.mode = self.link.clock(), armed, mode
        st.autopilot_type = msg.autopilot
        return None

    def _attitude(self, msg: Any) -> str | None:
        values = [msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed, msg.yawspeed]
        if not np.all(np.isfinite(values)):
            return "non_finite"
        st = self.state
        boot_s = msg.time_boot_ms * 1e-3
        if self._boot.see(boot_s, self.link.clock()):
            st.rebooted_t = self.link.clock()
            self._on_change("reboot", {"boot_s": boot_s, "previous_s": st.attitude_time_s})
        st.rates = np.array(values[3:])
        st.rates_t = self.link.clock()
        st.attitude_time_s = boot_s
        return None

    def _ext(self, msg: Any) -> str | None:
        if msg.landed_state not in mavlink.enums["MAV_LANDED_STATE"]:
            return "out_of_range"
        self.state.landed_state = msg.landed_state
        return None

    def _sys_status(self, msg: Any) -> str | None:
        if msg.get_srcComponent() != self.link.cfg.target_component:
            return "other_component"
        if not -1 <= msg.battery_remaining <= 100:
            return "out_of_range"
        st = self.state
        mv = msg.voltage_battery
        st.battery_v = None if mv in (0, UNKNOWN_VOLTAGE) else mv * 1e-3
        st.battery_remaining = (None if msg.battery_remaining == -1
                                else msg.battery_remaining / 100.0)
        st.battery_t = self.link.clock()
        return None

    def _text(self, msg: Any) -> None:
        text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
        text = text.rstrip("\x00")
        self.state.statustext.append(text)
        self._on_change("statustext", {"text": text, "severity": msg.severity})
