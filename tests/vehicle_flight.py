"""An in-process SITL vehicle flown by a scripted ground station, without sockets or clocks: what
it sends, logs and does, recorded per physics step, to compare two ways of stepping it.

The script (vehicle time): GCS HEARTBEATs at 1 Hz, 50 Hz SET_ATTITUDE_TARGET from 20 ms, ARM at
0.3 s, OFFBOARD at 1.3 s, a climb and a hover with changing body rates, forwarded ODOMETRY at
50 Hz (AUTO.LAND holds position), a stream rate change and a HOME_POSITION request; the setpoints
stop at ``setpoints_until_s``, so the offboard-loss failsafe lands the vehicle, its land
detector sees the touchdown and it disarms on the floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import load_config
from sitl_plant.vehicle import SitlVehicle

CONFIG = Path(__file__).resolve().parents[1] / "config" / "scenarios" / "sitl_paper.yaml"
#: Loopback ports nothing listens on (the fake transport replaces the link's socket).
_URLS = {"plant.mavlink_url": "udpout:127.0.0.1:45997", "plant.mocap_url": "udpout:127.0.0.1:45996"}


class ScriptedSocket:
    """Stands in for the link's UDP socket: hands the vehicle the datagrams scheduled for each
    poll (unstamped: offered at the poll's vehicle time) and records what it sends."""

    datagram = True
    arrival_stamps = False

    def __init__(self) -> None:
        self.inbox: list[bytes] = []
        self.sent: list[tuple[int, bytes]] = []
        self.step = 0
        self.send_errors = 0

    def receive(self, max_datagrams: int) -> list[tuple[bytes, float | None]]:
        out, self.inbox = self.inbox[:max_datagrams], self.inbox[max_datagrams:]
        return [(data, None) for data in out]

    def send(self, data: bytes) -> None:
        self.sent.append((self.step, data))

    def describe(self) -> str:
        return "scripted"

    def close(self) -> None:
        pass


@dataclass
class FlightRecord:
    """What a scripted flight produced: link and mocap datagrams by step, state.csv, events."""

    link: list[tuple[int, bytes]] = field(default_factory=list)
    mocap: list[tuple[int, bytes]] = field(default_factory=list)
    state_csv: str = ""
    offboard_losses: list[float] = field(default_factory=list)
    disarmed_at: int | None = None
    landed_changes: list[tuple[int, bool]] = field(default_factory=list)
    final_p: np.ndarray | None = None


def _setpoint_thrust(t: float) -> float:
    """Normalised thrust of the script's setpoints: climb, slow down, hover."""
    if t < 2.3:
        return 0.65
    if t < 3.3:
        return 0.5
    return 0.575 if t < 6.0 else 0.58


def _rates(t: float) -> tuple[float, float, float]:
    if t < 4.0:
        return (0.0, 0.0, 0.0)
    return (0.1 * math.sin(2.0 * t), -0.1 * math.sin(3.0 * t), 0.3 if t < 6.0 else -0.1)


def _gcs_input(gcs: mavlink.MAVLink, k: int, setpoints_until_s: float) -> list[bytes]:
    """The ground station's datagrams delivered at physics step k (1 kHz)."""
    t = k / 1000.0
    out: list[mavlink.MAVLink_message] = []
    if k % 1000 == 1:
        out.append(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS,
                                                     mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
    if k % 20 == 0 and t <= setpoints_until_s:
        out.append(mavlink.MAVLink_set_attitude_target_message(
            k, 1, 1, 128, [1.0, 0.0, 0.0, 0.0], *_rates(t), _setpoint_thrust(t)))
    if k % 20 == 10 and t > 1.0:
        out.append(mavlink.MAVLink_odometry_message(
            k * 1000, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD, 0.0, 0.0, -1.0,
            [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, [math.nan] * 21, [math.nan] * 21,
            0, 0, 0))
    commands = {300: (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0, 0.0),
                1300: (mavlink.MAV_CMD_DO_SET_MODE, 1.0, 6.0, 0.0),
                4000: (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 31.0, 10000.0, 0.0),
                4500: (mavlink.MAV_CMD_REQUEST_MESSAGE, 242.0, 0.0, 0.0)}
    if k in commands:
        cmd, p1, p2, p3 = commands[k]
        out.append(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, p1, p2, p3, 0, 0, 0, 0))
    return [bytes(m.pack(gcs)) for m in out]


def scripted_vehicle(log_dir: Path, settings: dict[str, object] | None = None
                     ) -> tuple[SitlVehicle, ScriptedSocket, ScriptedSocket]:
    """A vehicle of the paper's SITL scenario (with ``settings``, dotted keys) on scripted link
    and mocap sockets."""
    vehicle = SitlVehicle(load_config(CONFIG).replace({**_URLS, **(settings or {})}), log_dir)
    link, mocap = ScriptedSocket(), ScriptedSocket()
    vehicle.link.sock.close()
    vehicle.ports.mocap_sock.close()
    vehicle.link.sock = link
    vehicle.ports.mocap_sock = mocap
    return vehicle, link, mocap


def fly(vehicle: SitlVehicle, link: ScriptedSocket, mocap: ScriptedSocket, seconds: float = 20.0,
        setpoints_until_s: float = 9.0, per_step=None) -> FlightRecord:
    """Step the vehicle through the script for ``seconds`` of vehicle time; ``per_step(k)``
    (if given) is called after each step."""
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    record = FlightRecord()
    was_armed = False
    landed = vehicle.px4.landed
    for k in range(1, round(seconds * 1000) + 1):
        link.inbox += _gcs_input(gcs, k, setpoints_until_s)
        link.step = mocap.step = k
        vehicle.step(k)
        if vehicle.px4.armed:
            was_armed = True
        elif was_armed and record.disarmed_at is None:
            record.disarmed_at = k
        if vehicle.px4.landed != landed:
            landed = vehicle.px4.landed
            record.landed_changes.append((k, landed))
        if per_step is not None:
            per_step(k)
    vehicle.logs.state_log.flush()
    record.link, record.mocap = link.sent, mocap.sent
    record.state_csv = (vehicle.log_dir / "state.csv").read_text()
    record.offboard_losses = list(vehicle.px4.offboard_losses)
    record.final_p = vehicle.physics.state.p.copy()
    return record
