"""Support for the SITL tests: a ``sitl-plant`` process on free loopback ports, and a small
pymavlink ground station (MAVLink 2 over a UDP socket) that can fly it.

In simulated time with ``plant_process(..., lockstep=gcs)``: the plant connects to a lockstep
listener of the test's and owns the clock (:mod:`gcs_hybrid.clock.wire`); the ground station's
``now()`` is the vehicle time of the plant's last TICK and its waits advance that time
(:class:`Lockstep`), so every wait, setpoint deadline and time stamp here is in vehicle time:
exact, the same every run, whatever the host's load. Without it the ground station runs on the
host's monotonic clock (for peers that run on the wall clock: MAVProxy).

Every process started here is stopped (SIGINT, then kill after a bounded wait) by the context
managers; every wait is bounded (in the ground station's time, and on the wall clock by the
lockstep's watchdog).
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

from gcs_hybrid.clock import wall
from gcs_hybrid.clock.clock import SIM_EPOCH_UNIX_S
from gcs_hybrid.clock.station_loop import WATCHDOG_S
from gcs_hybrid.clock.wire import DONE, TICK, LockstepError, PeerGoneError, Step, Wire
from gcs_hybrid.config import VehicleConfig
from gcs_hybrid.flight.sitl import accept_plant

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
    """A running ``python -m sitl_plant``; ``output`` (also kept in ``log_dir/stdout.log``) and
    ``counts`` are filled on stop."""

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
        self.log_dir.mkdir(parents=True, exist_ok=True)
        (self.log_dir / "stdout.log").write_text(out)
        for line in out.splitlines():
            if line.startswith("sitl-plant: counts "):
                self.counts = json.loads(line.removeprefix("sitl-plant: counts "))


@contextlib.contextmanager
def plant_process(log_dir: Path, mavlink_url: str, *settings: str,
                  extra_args: tuple[str, ...] = (), lockstep: UdpStation | None = None
                  ) -> Iterator[PlantProcess]:
    """Start the plant talking on ``mavlink_url``, mocap to a free port unless set; in real
    time, or in simulated time in lockstep with the ground station ``lockstep`` (attached to
    the plant before this yields)."""
    args = [sys.executable, "-m", "sitl_plant", "--log-dir", str(log_dir),
            "--set", f"plant.mavlink_url={mavlink_url}"]
    if not any(s.startswith("plant.mocap_url=") for s in settings):
        args += ["--set", f"plant.mocap_url=udpout:{LOOPBACK}:{free_udp_port()}"]
    for s in settings:
        args += ["--set", s]
    listener = None if lockstep is None else socket.create_server((LOOPBACK, 0))
    if listener is not None:
        args += ["--lockstep", f"{LOOPBACK}:{listener.getsockname()[1]}"]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([*args, *extra_args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env)
    plant = PlantProcess(proc, log_dir)
    try:
        if lockstep is not None and listener is not None:
            lockstep.attach(listener, proc, log_dir)
        yield plant
    finally:
        if listener is not None:
            listener.close()
        plant.stop()


class Lockstep:
    """The ground station's end of the lockstep channel: the vehicle time of the last TICK,
    the bytes the vehicle had written on its link by then (its mocap is not read here), and
    the DONE owed for it. A vehicle that closes the channel (its process ended) leaves the time
    jumping from wait to wait; ``ended`` is the vehicle time it left at."""

    def __init__(self, wire: Wire) -> None:
        self.wire = wire
        self.t = 0.0
        self._await("HELLO")
        hello = wire.read_hello()
        assert hello.in_ == ("link",), hello
        self._out = len(hello.out)
        self._link = hello.out.index("link")
        self.link_bytes = 0
        self.ended: float | None = None
        self._owed = False  # the vehicle's first TICK is awaited first

    def _await(self, what: str) -> None:
        if not wall.wait_readable([self.wire], WATCHDOG_S):
            raise LockstepError(f"lockstep: no {what} from the vehicle for {WATCHDOG_S:g} s of "
                                f"wall time at t = {self.t:.6f} s (a deadlock)")

    def advance(self, wake: float, sent: int) -> None:
        """Answer the present TICK with DONE (next wake-up at vehicle time ``wake`` [s];
        ``sent``: the bytes the station has written on its link so far) and read the next TICK
        (at ``wake`` at the latest)."""
        if self.ended is not None:
            self.t = max(self.t, wake)
            return
        try:
            if self._owed:
                self.wire.send(Step(DONE, wake, (sent,)).encode())
            self._await("TICK")
            step = self.wire.read_step(TICK, self._out)
        except PeerGoneError:
            self.ended = self.t
            self.wire.close()
            self.t = max(self.t, wake)
            return
        self._owed = True
        self.t = max(self.t, step.t)
        self.link_bytes = step.counts[self._link]

    def close(self) -> None:
        self.wire.close()


class UdpStation:
    """A ground station's loopback UDP socket on its clock: it binds ``port`` (0: a free one),
    sends to whoever sent to it last, as ``udpin`` does, and counts the bytes both ways.
    ``latest[name]`` is the newest message of each type, ``log`` all of them with receive times
    (``now()``). On the host's monotonic clock until :meth:`attach`, in simulated time after.
    """

    def __init__(self, port: int = 0) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((LOOPBACK, port))
        self.port = self.sock.getsockname()[1]
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.peer: tuple[str, int] | None = None
        self.latest: dict[str, mavlink.MAVLink_message] = {}
        self.log: list[tuple[float, mavlink.MAVLink_message]] = []
        self.lockstep: Lockstep | None = None
        #: The setpoint stream whose next deadline ends a wait early (set by :class:`Streamer`).
        self.streamer: Streamer | None = None
        #: Bytes sent and received on the socket (the lockstep's counts).
        self.bytes_sent = 0
        self.bytes_received = 0

    def attach(self, listener: socket.socket, proc: subprocess.Popen, log_dir: Path) -> None:
        """Accept the plant ``proc``'s lockstep connection on ``listener`` (a bounded wall-clock
        wait) and read its HELLO: from now on the vehicle keeps the time."""
        self.lockstep = Lockstep(accept_plant(listener, proc, log_dir))

    def close(self) -> None:
        self.sock.close()
        if self.lockstep is not None:
            self.lockstep.close()

    def now(self) -> float:
        """The time [s]: the vehicle's (its last TICK) in lockstep, else the host's monotonic."""
        return time.monotonic() if self.lockstep is None else self.lockstep.t

    def unix(self) -> float:
        """The Unix time [s] to sign with: the vehicle's in lockstep (its simulated epoch)."""
        return time.time() if self.lockstep is None else SIM_EPOCH_UNIX_S + self.lockstep.t

    def send_raw(self, data: bytes) -> None:
        assert self.peer is not None, "no vehicle heard yet"
        self.sock.sendto(data, self.peer)
        self.bytes_sent += len(data)

    def pump(self, timeout_s: float) -> list[mavlink.MAVLink_message]:
        """Receive for up to ``timeout_s`` of ``now()``'s time (returns early once something
        came, or once the streamer's next setpoint is due). In lockstep the vehicle runs on
        meanwhile: each of its TICKs until then is answered, once the datagrams it counts are
        read, with a DONE naming the end of the wait and every byte sent so far."""
        end = self.now() + timeout_s
        if self.streamer is not None and self.now() < self.streamer.next:
            end = min(end, self.streamer.next)
        if self.lockstep is None:
            return self._pump_wall(end)
        while True:
            out = self._read_ticked()
            if out or self.now() >= end:
                return out
            self.lockstep.advance(end, self.bytes_sent)

    def _read_ticked(self) -> list[mavlink.MAVLink_message]:
        """The datagrams the last TICK counted and not read yet (a bounded wall-clock wait for
        those still in the kernel)."""
        assert self.lockstep is not None
        out = []
        self.sock.settimeout(WATCHDOG_S)
        while self.bytes_received < self.lockstep.link_bytes:
            try:
                data, addr = self.sock.recvfrom(65535)
            except TimeoutError:
                raise LockstepError(f"lockstep: the vehicle's datagrams of t = "
                                    f"{self.lockstep.t:.6f} s did not arrive") from None
            out += self._take(data, addr)
        return out

    def _pump_wall(self, end: float) -> list[mavlink.MAVLink_message]:
        """:meth:`pump` on the host's clock, until ``end`` [s, monotonic]."""
        self.sock.settimeout(max(end - time.monotonic(), 1e-4))
        try:
            data, addr = self.sock.recvfrom(65535)
        except TimeoutError:
            return []
        out = self._take(data, addr)
        self.sock.setblocking(False)
        while True:
            try:
                data, addr = self.sock.recvfrom(65535)
            except BlockingIOError:
                return out
            out += self._take(data, addr)

    def _take(self, data: bytes, addr: tuple[str, int]) -> list[mavlink.MAVLink_message]:
        """One datagram from ``addr``: counted, its messages parsed and logged at ``now()``."""
        self.peer = addr
        self.bytes_received += len(data)
        now = self.now()
        out = self.mav.parse_buffer(data) or []
        for msg in out:
            self.latest[msg.get_type()] = msg
            self.log.append((now, msg))
        return out

    def wait_vehicle_gone(self, timeout_s: float) -> float | None:
        """In lockstep: wait until the vehicle leaves it (its process ends) within ``timeout_s``;
        the vehicle time [s] it left at, else None."""
        assert self.lockstep is not None, "not in lockstep"
        end = self.now() + timeout_s
        while self.lockstep.ended is None and self.now() < end:
            self.pump(end - self.now())
        return self.lockstep.ended


class GroundStation(UdpStation):
    """A pymavlink ground station (system 255, component 190) on a :class:`UdpStation`,
    talking to the vehicle of system ``target_system``."""

    def __init__(self, port: int = 0, target_system: int = 1) -> None:
        super().__init__(port)
        self.target = target_system
        self.offset_s = 0.0

    def send(self, msg: mavlink.MAVLink_message) -> None:
        self.send_raw(bytes(msg.pack(self.mav)))
        self.mav.seq = (self.mav.seq + 1) % 256

    def wait_for(self, predicate: Callable[[mavlink.MAVLink_message], bool],
                 timeout_s: float, tick: Callable[[], None] | None = None
                 ) -> mavlink.MAVLink_message | None:
        """The first message matching ``predicate`` within ``timeout_s``; ``tick`` runs between
        receptions (e.g. to keep a setpoint stream going)."""
        end = self.now() + timeout_s
        while (left := end - self.now()) > 0:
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
        """TIMESYNC: vehicle time minus ``now()`` [s], from the round trip with the least
        delay (in lockstep: 0, the two clocks being one)."""
        best = (math.inf, 0.0)
        for _ in range(rounds):
            ts1 = round(self.now() * 1e9)
            self.send(mavlink.MAVLink_timesync_message(0, ts1))
            reply = self.wait_for(lambda m, ts1=ts1: m.get_type() == "TIMESYNC" and m.ts1 == ts1,
                                  1.0)
            assert reply is not None, "no TIMESYNC reply within 1 s"
            now = round(self.now() * 1e9)
            rtt = now - ts1
            best = min(best, (rtt, (reply.tc1 - (ts1 + now) / 2) * 1e-9))
        self.offset_s = best[1]
        return self.offset_s

    def vehicle_time(self, t: float) -> float:
        """The vehicle time [s] of ``now()``'s time ``t``."""
        return t + self.offset_s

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
    """Sends ``source()``'s setpoint every ``period_s`` on deadlines of the ground station's
    clock when ticked (the ground station's waits end at the next one)."""

    def __init__(self, gcs: GroundStation, source: Callable[[], tuple[tuple, float]],
                 period_s: float = 0.02) -> None:
        self.gcs, self.source, self.period_s = gcs, source, period_s
        self.next = gcs.now()
        self.sent: list[tuple[float, tuple, float]] = []
        gcs.streamer = self

    def tick(self) -> None:
        now = self.gcs.now()
        if now < self.next:
            return
        rates, thrust = self.source()
        self.gcs.setpoint(rates, thrust)
        self.sent.append((now, rates, thrust))
        self.next += self.period_s
        if self.next < now:
            self.next = now + self.period_s

    def run_for(self, seconds: float) -> None:
        end = self.gcs.now() + seconds
        while (left := end - self.gcs.now()) > 0:
            self.gcs.pump(min(left, max(self.next - self.gcs.now(), 0.0)))
            self.tick()
