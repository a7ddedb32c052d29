"""What the vehicle tells, as PX4 does: its telemetry streams and the messages a ground station
may request (AUTOPILOT_VERSION, HOME_POSITION); :mod:`sitl_plant.input_handler` answers what a
ground station sends.

Pure: every method takes the vehicle time ``t`` [s] (since boot: ``time_boot_ms`` is t in ms)
and returns the messages to send; nothing here reads a clock or a socket.

Streams: HEARTBEAT 1 Hz (MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, MAV_MODE_FLAG_SAFETY_ARMED when
armed, PX4 custom mode), SYS_STATUS (with the emulated battery's voltage under load, current and
charge), EXTENDED_SYS_STATE, ATTITUDE, ATTITUDE_QUATERNION,
LOCAL_POSITION_NED, ATTITUDE_TARGET at ``plant.telemetry`` rates, changeable with
MAV_CMD_SET_MESSAGE_INTERVAL.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import Config
from gcs_hybrid.estimation.actuator_model import clip_command
from gcs_hybrid.mavlink.vehicle_state import UNKNOWN_VOLTAGE
from gcs_hybrid.rotations import quat_to_euler_zyx
from gcs_hybrid.sim.battery import BatteryState
from gcs_hybrid.sim.dynamics import PlantState, RateCommand
from sitl_plant.px4_state import Px4State

#: PX4 v1.15.0 release: major << 24 | minor << 16 | patch << 8 | FIRMWARE_VERSION_TYPE_OFFICIAL.
FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 255
#: What AUTOPILOT_VERSION.capabilities claims.
CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT)
#: HOME_POSITION's geodetic origin: PX4 SITL's default home (deg, deg, m AMSL).
HOME_LAT_DEG, HOME_LON_DEG, HOME_ALT_M = 47.397742, 8.545594, 488.0
#: SYS_STATUS sensors claimed present, enabled and healthy.
SENSORS = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
           | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
           | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)

_STREAMS = {
    "SYS_STATUS": ("sys_status_hz", mavlink.MAVLINK_MSG_ID_SYS_STATUS),
    "EXTENDED_SYS_STATE": ("extended_sys_state_hz", mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE),
    "ATTITUDE": ("attitude_hz", mavlink.MAVLINK_MSG_ID_ATTITUDE),
    "ATTITUDE_QUATERNION": ("attitude_quaternion_hz", mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION),
    "LOCAL_POSITION_NED": ("local_position_ned_hz", mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED),
    "ATTITUDE_TARGET": ("attitude_target_hz", mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET),
}
_STREAM_BY_ID = {msg_id: name for name, (_, msg_id) in _STREAMS.items()}
#: What MAV_CMD_REQUEST_MESSAGE may ask for, by message id: the streams and a few more.
_REQUESTABLE = {mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: "AUTOPILOT_VERSION",
                mavlink.MAVLINK_MSG_ID_HOME_POSITION: "HOME_POSITION",
                mavlink.MAVLINK_MSG_ID_HEARTBEAT: "HEARTBEAT",
                **_STREAM_BY_ID}


@dataclass(frozen=True)
class Snapshot:
    """What the telemetry reports at one instant: the true state, the command the plant is
    executing (clipped as it executes it), and for SYS_STATUS link figures and the battery
    (None: none reported)."""

    state: PlantState
    command: RateCommand
    load: float = 0.0
    uplink_drop_rate: float = 0.0
    errors_comm: int = 0
    battery: BatteryState | None = None


class StreamSchedule:
    """Per stream: its rate [Hz] and next due time; a stream due is sent and rescheduled one
    period later (on its grid ``start + n / rate``, so rates do not drift), or from now if it
    fell behind.

    The grid's times are computed, not summed: ``n / rate`` is the correctly rounded time of the
    n-th period, so a stream whose period divides the physics step's (50 Hz on 1 kHz) is due at
    exactly the step ``k / physics_rate`` of the same instant. Summed periods (0.02 + 0.02 ...)
    drift a few ulps past it, and such a stream went out one physics step late every few
    periods.
    """

    def __init__(self, rates_hz: dict[str, float], t0: float) -> None:
        self.rates_hz = dict(rates_hz)
        #: Per stream: the start of its grid [s] and the periods since it.
        self._grid = {name: (t0, 0) for name in rates_hz}
        self._next = {name: t0 for name in rates_hz}
        #: The earliest time [s] a stream is due (infinite: none on).
        self.next_due = self._earliest()

    def _earliest(self) -> float:
        return min((self._next[name] for name, rate in self.rates_hz.items() if rate > 0),
                   default=math.inf)

    def set_rate(self, name: str, rate_hz: float, t: float) -> None:
        self.rates_hz[name] = rate_hz
        self._grid[name] = (t, 0)
        self._next[name] = t
        self.next_due = self._earliest()

    def due(self, t: float) -> list[str]:
        if t < self.next_due:
            return []
        out = []
        for name, rate in self.rates_hz.items():
            if rate <= 0 or t < self._next[name]:
                continue
            out.append(name)
            start, n = self._grid[name]
            nxt = start + (n + 1) / rate
            if nxt <= t:  # fell behind: a new grid from now
                start, n, nxt = t, 0, t + 1.0 / rate
            self._grid[name] = (start, n + 1)
            self._next[name] = nxt
        self.next_due = self._earliest()
        return out


def battery_fields(battery: BatteryState | None) -> tuple[int, int, int]:
    """SYS_STATUS's voltage_battery [mV], current_battery [cA] and battery_remaining [%] of
    ``battery`` (None: unknown, UINT16_MAX, -1, -1)."""
    if battery is None:
        return UNKNOWN_VOLTAGE, -1, -1
    return (min(max(round(battery.voltage_v * 1000), 0), UNKNOWN_VOLTAGE - 1),
            min(round(battery.current_a * 100), 32767), round(battery.charge * 100))


def statustext(text: str, severity: int = mavlink.MAV_SEVERITY_INFO
               ) -> mavlink.MAVLink_statustext_message:
    """STATUSTEXT carrying ``text`` (cut to the message's 50 bytes)."""
    return mavlink.MAVLink_statustext_message(severity, text.encode()[:50])


class StreamEncoder:
    """PX4's telemetry over :class:`Px4State` for the vehicle ``cfg.vehicle``: the messages and
    when each stream is due."""

    def __init__(self, cfg: Config, px4: Px4State, t0: float, home: np.ndarray) -> None:
        self.cfg = cfg
        self.px4 = px4
        self.system_id = cfg.plant.system_id
        rates = {name: getattr(cfg.plant.telemetry, key) for name, (key, _) in _STREAMS.items()}
        rates["HEARTBEAT"] = 1.0
        self.schedule = StreamSchedule(rates, t0)
        self.home = np.asarray(home, dtype=float)
        self._map_x = np.asarray(cfg.vehicle.thrust_map_normalized)
        self._map_y = np.asarray(cfg.vehicle.thrust_map_fraction)

    def any_due(self, t: float) -> bool:
        """Whether a stream is due at ``t`` (:meth:`streams` would send something)."""
        return t >= self.schedule.next_due

    def streams(self, t: float, snap: Snapshot) -> list[mavlink.MAVLink_message]:
        """The stream messages due at ``t``."""
        return [self.message(name, t, snap) for name in self.schedule.due(t)]

    def message(self, name: str, t: float, snap: Snapshot) -> mavlink.MAVLink_message:
        """One stream message (by MAVLink name) describing ``snap`` at ``t``."""
        ms = int(t * 1000) & 0xFFFFFFFF
        st = snap.state
        if name == "HEARTBEAT":
            base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            if self.px4.armed:
                base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            status = mavlink.MAV_STATE_ACTIVE if self.px4.armed else mavlink.MAV_STATE_STANDBY
            return mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, base,
                self.px4.mode.custom_mode, status, 3)
        if name == "SYS_STATUS":
            return mavlink.MAVLink_sys_status_message(
                SENSORS, SENSORS, SENSORS, min(int(snap.load * 1000), 1000),
                *battery_fields(snap.battery),
                min(int(snap.uplink_drop_rate * 10000), 10000), min(snap.errors_comm, 65535),
                0, 0, 0, 0)
        if name == "EXTENDED_SYS_STATE":
            return mavlink.MAVLink_extended_sys_state_message(
                mavlink.MAV_VTOL_STATE_UNDEFINED, int(self.px4.landed_state))
        w = [float(x) for x in st.w]
        if name == "ATTITUDE":
            yaw, pitch, roll = quat_to_euler_zyx(st.q)
            return mavlink.MAVLink_attitude_message(ms, roll, pitch, yaw, *w)
        if name == "ATTITUDE_QUATERNION":
            return mavlink.MAVLink_attitude_quaternion_message(
                ms, *(float(x) for x in st.q), *w, [0.0, 0.0, 0.0, 0.0])
        if name == "LOCAL_POSITION_NED":
            return mavlink.MAVLink_local_position_ned_message(
                ms, *(float(x) for x in st.p), *(float(x) for x in st.v))
        if name == "ATTITUDE_TARGET":
            thrust, rates = clip_command(self.cfg.vehicle, snap.command.thrust_N,
                                         np.asarray(snap.command.body_rates))
            fraction = thrust / self.cfg.vehicle.max_thrust_N
            normalized = float(np.interp(fraction, self._map_y, self._map_x))
            return mavlink.MAVLink_attitude_target_message(
                ms, mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE, [1.0, 0.0, 0.0, 0.0],
                *(float(x) for x in rates), normalized)
        if name == "AUTOPILOT_VERSION":
            return mavlink.MAVLink_autopilot_version_message(
                CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0,
                self.system_id)
        if name == "HOME_POSITION":
            h = [float(x) for x in self.home]
            return mavlink.MAVLink_home_position_message(
                round(HOME_LAT_DEG * 1e7), round(HOME_LON_DEG * 1e7),
                round((HOME_ALT_M - h[2]) * 1000), *h, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
                round(t * 1e6))
        raise ValueError(f"message: no telemetry message {name!r}")

    @staticmethod
    def requestable(msg_id: int) -> str | None:
        """The name of the message MAV_CMD_REQUEST_MESSAGE may ask for by ``msg_id`` (or None)."""
        return _REQUESTABLE.get(msg_id)

    def set_interval(self, msg_id: int, interval_us: float, t: float) -> bool:
        """MAV_CMD_SET_MESSAGE_INTERVAL from ``t``: ``interval_us`` > 0 the period [us] (at most
        500 Hz), 0 the configured rate, < 0 off. False if ``msg_id`` is not a stream."""
        name = _STREAM_BY_ID.get(msg_id)
        if name is None:
            return False
        if interval_us == 0:
            key = _STREAMS[name][0]
            rate = getattr(self.cfg.plant.telemetry, key)
        else:
            rate = 0.0 if interval_us < 0 else min(1e6 / interval_us, 500.0)
        self.schedule.set_rate(name, rate, t)
        return True
