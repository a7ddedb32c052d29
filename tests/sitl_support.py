"""Support for the SITL tests: a ``sitl-plant`` process on free loopback ports, and a small
pymavlink ground station (MAVLink 2 over a UDP socket) that can fly it.

Every process started here is stopped (SIGINT, then kill after a bounded wait) by the context
managers; every wait is bounded.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import VehicleConfig

LOOPBACK = "127.0.0.1"
VEHICLE = VehicleConfig()
#: Normalised thrust that holds the default vehicle in the air (linear thrust map).
HOVER_THRUST = VEHICLE.mass_kg * VEHICLE.gravity_m_s2 / VEHICLE.max_thrust_N
STOP_TIMEOUT_S = 5.0
#: PX4 custom modes (main, sub): PX4_CUSTOM_MAIN_MODE_OFFBOARD; AUTO, PX4_CUSTOM_SUB_MODE_AUTO_LAND.
PX4_OFFBOARD = 6
PX4_AUTO_LAND = (4, 6)


def free_udp_port() -> int:
    """A UDP port on the loopback that was free a moment ago (bound, read, released)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((LOOPBACK, 0))
        return s.getsockname()[1]


@dataclass
class PlantProcess:
    """A running ``python -m sitl_plant``; ``output`` and ``counts`` are filled on stop."""

    proc: subprocess.Popen
    log_dir: Path
    output: str = ""
    counts: dict = field(default_factory=dict)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            out, _ = self.proc.communicate(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, _ = self.proc.communicate(timeout=STOP_TIMEOUT_S)
        self.output = out
        for line in out.splitlines():
            if line.startswith("sitl-plant: counts "):
                self.counts = json.loads(line.removeprefix("sitl-plant: counts "))


@contextlib.contextmanager
def plant_process(log_dir: Path, mavlink_url: str, *settings: str,
                  extra_args: tuple[str, ...] = ()) -> Iterator[PlantProcess]:
    """Start the plant talking on ``mavlink_url``, mocap to a free port unless set."""
    args = [sys.executable, "-m", "sitl_plant", "--log-dir", str(log_dir),
            "--set", f"plant.mavlink_url={mavlink_url}"]
    if not any(s.startswith("plant.mocap_url=") for s in settings):
        args += ["--set", f"plant.mocap_url=udpout:{LOOPBACK}:{free_udp_port()}"]
    for s in settings:
        args += ["--set", s]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([*args, *extra_args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env)
    plant = PlantProcess(proc, log_dir)
    try:
        yield plant
    finally:
        plant.stop()


class GroundStation:
    """A pymavlink ground station on a loopback UDP socket (system 255, component 190).

    It binds ``port`` (0: a free one) and sends to whoever sent to it last, as ``udpin`` does.
    ``latest[name]`` is the newest message of each type, ``log`` all of them with receive times.
    """

    def __init__(self, port: int = 0, target_system: int = 1) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((LOOPBACK, port))
        self.port = self.sock.getsockname()[1]
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.peer: tuple[str, int] | None = None
        self.target = target_system
        self.latest: dict[str, mavlink.MAVLink_message] = {}
        self.log: list[tuple[float, mavlink.MAVLink_message]] = []
        self.offset_s = 0.0

    def close(self) -> None:
        self.sock.close()

    def send(self, msg: mavlink.MAVLink_message) -> None:
        assert self.peer is not None, "no vehicle heard yet"
        self.sock.sendto(bytes(msg.pack(self.mav)), self.peer)
        self.mav.seq = (self.mav.seq + 1) % 256

    def send_raw(self, data: bytes) -> None:
        assert self.peer is not None, "no vehicle heard yet"
        self.sock.sendto(data, self.peer)

    def pump(self, timeout_s: float) -> list[mavlink.MAVLink_message]:
        """Receive for up to ``timeout_s`` (returns early once something came)."""
        self.sock.settimeout(max(timeout_s, 1e-4))
        out = []
        try:
            data, addr = self.sock.recvfrom(65535)
        except TimeoutError:
            return out
        self.sock.setblocking(False)
        while True:
            self.peer = addr
            now = time.monotonic()
            for msg in self.mav.parse_buffer(data) or []:
                self.latest[msg.get_type()] = msg
                self.log.append((now, msg))
                out.append(msg)
            try:
                data, addr = self.sock.recvfrom(65535)
            except BlockingIOError:
                return out

    def wait_for(self, predicate: Callable[[mavlink.MAVLink_message], bool],
                 timeout_s: float, tick: Callable[[], None] | None = None
                 ) -> mavlink.MAVLink_message | None:
        """The first message matching ``predicate`` within ``timeout_s``; ``tick`` runs between
        receptions (e.g. to keep a setpoint stream going)."""
        end = time.monotonic() + timeout_s
        while (left := end - time.monotonic()) > 0:
            for msg in self.pump(min(left, 0.01)):
                if predicate(msg):
                    return msg
            if tick is not None:
                tick()
        return None

    def wait_heartbeat(self, timeout_s: float = 10.0) -> mavlink.MAVLink_message:
        msg = self.wait_for(lambda m: m.get_type() == "HEARTBEAT", timeout_s)
        assert msg is not None, f"no HEARTBEAT from the vehicle within {timeout_s} s"
        return msg

    def command(self, command: int, *params: float, timeout_s: float = 3.0,
                tick: Callable[[], None] | None = None) -> tuple[int, list[str]]:
        """COMMAND_LONG; returns (COMMAND_ACK.result, STATUSTEXTs seen meanwhile)."""
        p = [*params, *([0.0] * (7 - len(params)))]
        start = len(self.log)
        self.send(mavlink.MAVLink_command_long_message(self.target, 1, command, 0, *p))
        ack = self.wait_for(lambda m: m.get_type() == "COMMAND_ACK" and m.command == command,
                            timeout_s, tick)
        assert ack is not None, f"no COMMAND_ACK for command {command} within {timeout_s} s"
        self.pump(0.05)
        texts = [m.text for _, m in self.log[start:] if m.get_type() == "STATUSTEXT"]
        return ack.result, texts

    def arm(self, tick: Callable[[], None] | None = None) -> int:
        return self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, tick=tick)[0]

    def set_mode(self, main: int, sub: int = 0,
                 tick: Callable[[], None] | None = None) -> tuple[int, list[str]]:
        return self.command(mavlink.MAV_CMD_DO_SET_MODE,
                            float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main),
                            float(sub), tick=tick)

    def set_rate(self, msg_id: int, rate_hz: float) -> int:
        return self.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, float(msg_id), 1e6 / rate_hz)[0]

    def setpoint(self, rates: tuple[float, float, float], thrust: float,
                 type_mask: int = 128, target_system: int | None = None) -> None:
        """SET_ATTITUDE_TARGET: body rates [rad/s FRD], normalised thrust."""
        self.send(mavlink.MAVLink_set_attitude_target_message(
            0, self.target if target_system is None else target_system, 1, type_mask,
            [1.0, 0.0, 0.0, 0.0], *rates, thrust))

    def sync_clock(self, rounds: int = 5) -> float:
        """TIMESYNC: vehicle time minus this process's monotonic time [s], from the round trip
        with the least delay."""
        best = (math.inf, 0.0)
        for _ in range(rounds):
            ts1 = time.monotonic_ns()
            self.send(mavlink.MAVLink_timesync_message(0, ts1))
            reply = self.wait_for(lambda m, ts1=ts1: m.get_type() == "TIMESYNC" and m.ts1 == ts1,
                                  1.0)
            assert reply is not None, "no TIMESYNC reply within 1 s"
            now = time.monotonic_ns()
            rtt = now - ts1
            best = min(best, (rtt, (reply.tc1 - (ts1 + now) / 2) * 1e-9))
        self.offset_s = best[1]
        return self.offset_s

    def vehicle_time(self, monotonic_s: float) -> float:
        return monotonic_s + self.offset_s

    def messages(self, name: str) -> list[tuple[float, mavlink.MAVLink_message]]:
        return [(t, m) for t, m in self.log if m.get_type() == name]


def custom_mode(heartbeat: mavlink.MAVLink_message) -> tuple[int, int]:
    """(main mode, sub mode) of a PX4 HEARTBEAT."""
    return (heartbeat.custom_mode >> 16) & 0xFF, (heartbeat.custom_mode >> 24) & 0xFF


def is_armed(heartbeat: mavlink.MAVLink_message) -> bool:
    return bool(heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


class AltitudeHold:
    """A PD altitude loop on LOCAL_POSITION_NED for the ground station to hover with: level
    (zero body rates), thrust from the vertical acceleration -kp (z - z_ref) - kd v_z."""

    def __init__(self, gcs: GroundStation, kp: float = 4.0, kd: float = 3.0) -> None:
        self.gcs = gcs
        self.kp, self.kd = kp, kd
        self.z_ref = 0.0
        self.rates = (0.0, 0.0, 0.0)

    def thrust(self) -> float:
        pos = self.gcs.latest.get("LOCAL_POSITION_NED")
        if pos is None:
            return 0.0
        accel_down = -self.kp * (pos.z - self.z_ref) - self.kd * pos.vz
        return (VEHICLE.mass_kg * (VEHICLE.gravity_m_s2 - accel_down)) / VEHICLE.max_thrust_N


class Streamer:
    """Sends ``source()``'s setpoint every ``period_s`` on monotonic deadlines when ticked."""

    def __init__(self, gcs: GroundStation, source: Callable[[], tuple[tuple, float]],
                 period_s: float = 0.02) -> None:
        self.gcs, self.source, self.period_s = gcs, source, period_s
        self.next = time.monotonic()
        self.sent: list[tuple[float, tuple, float]] = []

    def tick(self) -> None:
        now = time.monotonic()
        if now < self.next:
            return
        rates, thrust = self.source()
        self.gcs.setpoint(rates, thrust)
        self.sent.append((now, rates, thrust))
        self.next += self.period_s
        if self.next < now:
            self.next = now + self.period_s

    def run_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            self.gcs.pump(min(left, max(self.next - time.monotonic(), 0.0)))
            self.tick()
