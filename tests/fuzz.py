"""Fuzz input for both ends of the link, and a relay that injects it into a live flight.

Three generators, one per port a hostile peer or a bad radio can reach, each returning datagrams
that nothing may act on: :func:`bad_datagrams` for the vehicle (what a ground station sends),
:func:`bad_telemetry` for the ground station's link (what a vehicle sends) and
:func:`bad_mocap` for the ground station's mocap port. Each mixes random bytes, frames cut
short, frames with flipped bits (bad CRC), unknown message ids and well-formed messages whose
fields are non-finite or out of range. And two 64 kB datagrams a local process can send, many
frames each: :func:`heartbeat_flood` (for the vehicle) and :func:`mocap_flood`.

:func:`fly_fuzzed_simulated` flies it in simulated time: the fuzz is a fault of the vehicle's
(``plant.inject_file``, :mod:`sitl_plant.injection`), sent at vehicle times from its own
sockets, so the flight is the same every run. :class:`FuzzRelay` (the real-time bench's) sits
between the ground station and the vehicle on the loopback, forwards every genuine datagram both
ways, and sends fuzz into each direction (from the relay's own addresses, which both ends take
for their peer's) and into the mocap port, on the wall clock.
"""

from __future__ import annotations

import io
import json
import math
import select
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import Config
from gcs_hybrid.flight.sitl import free_udp_port, run_sitl, start_plant, stop_plant

LOOPBACK = "127.0.0.1"
NASTY = (math.nan, math.inf, -math.inf, 1e38, -1e38)
#: The largest UDP payload over IPv4 [bytes]: 65,535 less the IP and UDP headers.
MAX_UDP_PAYLOAD = 65_507


def pack(msg: mavlink.MAVLink_message, src: int, comp: int) -> bytes:
    """``msg`` framed as MAVLink 2 from system ``src``, component ``comp``."""
    return bytes(msg.pack(mavlink.MAVLink(None, srcSystem=src, srcComponent=comp)))


def unknown_message(rng: np.random.Generator, src: int = 255, comp: int = 190) -> bytes:
    """A well-formed MAVLink 2 frame with a message id no dialect defines."""
    payload = bytes(rng.integers(0, 256, int(rng.integers(1, 40)), dtype=np.uint8))
    msg_id = int(rng.integers(50_000, 2**24))
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, 0, src, comp,
                         msg_id & 0xFFFF, msg_id >> 16)
    return header + payload + bytes(rng.integers(0, 256, 2, dtype=np.uint8))


def _broken(rng: np.random.Generator, frames: list[bytes]) -> bytes:
    """Random bytes, or one of ``frames`` with flipped bits, or cut short."""
    kind = int(rng.integers(0, 3))
    if kind == 0:
        return bytes(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8))
    frame = bytearray(frames[int(rng.integers(0, len(frames)))])
    if kind == 1:
        for bit in rng.choice(len(frame) * 8, int(rng.integers(1, 4)), replace=False):
            frame[bit // 8] ^= 1 << (bit % 8)
        return bytes(frame)
    return bytes(frame[:int(rng.integers(1, len(frame)))])


def _nasty(rng: np.random.Generator) -> float:
    return NASTY[int(rng.integers(0, len(NASTY)))]


def _setpoint(target: int = 1, type_mask: int = 128, rates=(0.0, 0.0, 0.0),
              thrust: float = 0.0) -> bytes:
    return pack(mavlink.MAVLink_set_attitude_target_message(
        0, target, 1, type_mask, [1.0, 0.0, 0.0, 0.0], *rates, thrust), 255, 190)


def bad_datagrams(rng: np.random.Generator, n: int) -> list[bytes]:
    """``n`` datagrams to the vehicle none of which it may act on."""
    valid = [_setpoint(rates=(3.0, -3.0, 5.0), thrust=0.9),
             pack(mavlink.MAVLink_command_long_message(
                 1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0.0, 21196.0, 0, 0, 0, 0, 0),
                 255, 190)]
    out = []
    for _ in range(n):
        kind = int(rng.integers(0, 6))
        if kind == 0:
            out.append(_broken(rng, valid))
        elif kind == 1:  # an unsupported type_mask
            mask = int(rng.choice([m for m in range(256) if m != 128]))
            out.append(_setpoint(type_mask=mask, rates=(2.0, 2.0, 2.0), thrust=0.8))
        elif kind == 2:  # non-finite fields
            fields = [0.0, 0.0, 0.0, 0.5]
            fields[int(rng.integers(0, 4))] = NASTY[int(rng.integers(0, 3))]
            out.append(_setpoint(rates=tuple(fields[:3]), thrust=fields[3]))
        elif kind == 3:  # for another system
            target = int(rng.integers(2, 256))
            if rng.random() < 0.5:
                out.append(_setpoint(target=target, rates=(4.0, 0.0, 0.0), thrust=1.0))
            else:
                out.append(pack(mavlink.MAVLink_command_long_message(
                    target, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0.0, 21196.0,
                    0, 0, 0, 0, 0), 255, 190))
        elif kind == 4:
            out.append(unknown_message(rng))
        else:  # known messages the vehicle does not take
            out.append(pack(mavlink.MAVLink_param_request_list_message(1, 1), 255, 190))
    return out


def packed(frame: bytes, size: int = MAX_UDP_PAYLOAD) -> bytes:
    """One datagram of ``frame`` repeated, as many whole copies as ``size`` bytes hold."""
    return frame * (size // len(frame))


def heartbeat_flood() -> bytes:
    """A 64 kB datagram of a ground station's HEARTBEATs (system 255): 3,119 frames."""
    return packed(pack(mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3),
        255, 190))


def mocap_flood(system: int = 1) -> bytes:
    """A 64 kB datagram of ATT_POS_MOCAP frames from ``system``, a pose at the circle's start
    stamped at time 0 (stale): 1,250 frames of 52 bytes."""
    covariance = [math.nan] + [0.0] * 20  # unknown, as a mocap forwarder sends it
    return packed(pack(mavlink.MAVLink_att_pos_mocap_message(
        0, [1.0, 0.0, 0.0, 0.0], 0.0, 1.0, -1.0, covariance), system,
        mavlink.MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY), 65_000)


def bad_telemetry(rng: np.random.Generator, n: int, system: int = 1) -> list[bytes]:
    """``n`` datagrams to the ground station's link, as if from vehicle ``system``, that must
    change nothing it knows: broken frames, non-finite ATTITUDE and LOCAL_POSITION_NED, landed
    states and results out of their enums, answers to commands never sent, TIMESYNC answers to
    requests never made, and HEARTBEATs of another component claiming another mode."""
    valid = [pack(mavlink.MAVLink_attitude_message(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), system, 1),
             pack(mavlink.MAVLink_heartbeat_message(
                 mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 0, 3), system, 1)]
    out = []
    for _ in range(n):
        kind = int(rng.integers(0, 8))
        ms = int(rng.integers(0, 2**32))
        if kind == 0:
            out.append(_broken(rng, valid))
        elif kind == 1:
            v = [0.0] * 6
            v[int(rng.integers(0, 6))] = _nasty(rng)
            out.append(pack(mavlink.MAVLink_attitude_message(ms, *v), system, 1))
        elif kind == 2:
            v = [0.0] * 6
            v[int(rng.integers(0, 6))] = _nasty(rng)
            out.append(pack(mavlink.MAVLink_local_position_ned_message(ms, *v), system, 1))
        elif kind == 3:
            out.append(pack(mavlink.MAVLink_extended_sys_state_message(
                int(rng.integers(5, 256)), int(rng.integers(5, 256))), system, 1))
        elif kind == 4:  # an answer to a command never sent, with a result out of MAV_RESULT
            out.append(pack(mavlink.MAVLink_command_ack_message(
                int(rng.integers(50_000, 65536)), int(rng.integers(10, 256)), 0, 0, 255, 190),
                system, 1))
        elif kind == 5:  # a TIMESYNC answer to a request never made
            out.append(pack(mavlink.MAVLink_timesync_message(
                int(rng.integers(1, 2**62)), int(rng.integers(1, 2**62))), system, 1))
        elif kind == 6:  # another component (a gimbal) claiming to be disarmed in another mode
            out.append(pack(mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_GIMBAL, mavlink.MAV_AUTOPILOT_INVALID, 0,
                int(rng.integers(0, 2**32)), mavlink.MAV_STATE_STANDBY, 3), system,
                mavlink.MAV_COMP_ID_GIMBAL))
        else:
            out.append(unknown_message(rng, system, 1))
    return out


def bad_mocap(rng: np.random.Generator, n: int, system: int = 1) -> list[bytes]:
    """``n`` datagrams to the mocap port, as if from the mocap sender ``system``, none of which
    may become a pose: broken frames, non-finite or absurd positions, non-unit quaternions,
    time stamps far from now, ODOMETRY in unsupported frames or of failed quality."""
    comp = mavlink.MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY
    q = [1.0, 0.0, 0.0, 0.0]
    valid = [pack(mavlink.MAVLink_att_pos_mocap_message(0, q, 0.0, 1.0, -1.0), system, comp)]
    out = []
    for _ in range(n):
        kind = int(rng.integers(0, 6))
        usec = int(rng.integers(0, 2**63))
        if kind == 0:
            out.append(_broken(rng, valid))
        elif kind == 1:  # a non-finite or absurd coordinate
            p = [0.0, 1.0, -1.0]
            p[int(rng.integers(0, 3))] = _nasty(rng)
            out.append(pack(mavlink.MAVLink_att_pos_mocap_message(usec, q, *p), system, comp))
        elif kind == 2:  # a quaternion that is not one
            bad_q = [float(x) for x in rng.normal(0.0, 2.0, 4)]
            bad_q[int(rng.integers(0, 4))] = _nasty(rng) if rng.random() < 0.5 else 0.0
            out.append(pack(mavlink.MAVLink_att_pos_mocap_message(usec, bad_q, 0.0, 1.0, -1.0),
                            system, comp))
        elif kind == 3:  # a plausible pose stamped far from now
            out.append(pack(mavlink.MAVLink_att_pos_mocap_message(
                usec, q, *(float(x) for x in rng.uniform(-3.0, 3.0, 3))), system, comp))
        elif kind == 4:  # ODOMETRY in an unsupported frame, or of failed quality
            frame_id = int(rng.choice([mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_BODY_NED]))
            quality = -1 if rng.random() < 0.5 else 100
            if quality == -1:
                frame_id = mavlink.MAV_FRAME_LOCAL_NED
            out.append(pack(mavlink.MAVLink_odometry_message(
                usec, frame_id, mavlink.MAV_FRAME_BODY_FRD, 0.0, 1.0, -1.0, q, 0.0, 0.0, 0.0,
                0.0, 0.0, 0.0, [math.nan] * 21, [math.nan] * 21, 0, 0, quality), system, comp))
        else:
            out.append(unknown_message(rng, system, comp))
    return out


@dataclass
class RelayCounts:
    """Datagrams the relay forwarded and injected, per direction."""

    to_gcs: int = 0
    to_vehicle: int = 0
    fuzz_to_gcs: int = 0
    fuzz_to_vehicle: int = 0
    fuzz_to_mocap: int = 0
    errors: list[str] = field(default_factory=list)


class FuzzRelay(threading.Thread):
    """A UDP relay: the vehicle sends to :attr:`vehicle_port`, the relay forwards to the ground
    station's link port ``gcs_port`` and back. While running it injects ``fuzz_to_gcs``,
    ``fuzz_to_vehicle`` and ``fuzz_to_mocap`` datagrams (the last to ``mocap_port``), each spread
    evenly over ``spread_s`` seconds from when ``start_fuzz()`` is called."""

    def __init__(self, gcs_port: int, mocap_port: int, fuzz_to_gcs: list[bytes],
                 fuzz_to_vehicle: list[bytes], fuzz_to_mocap: list[bytes],
                 spread_s: float, clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__(daemon=True)
        self.gcs_addr, self.mocap_addr = (LOOPBACK, gcs_port), (LOOPBACK, mocap_port)
        self.gcs_side = self._socket()
        self.vehicle_side = self._socket()
        self.mocap_side = self._socket()
        self.vehicle_port = self.vehicle_side.getsockname()[1]
        self.vehicle_addr: tuple[str, int] | None = None
        self.queues = {"gcs": list(fuzz_to_gcs), "vehicle": list(fuzz_to_vehicle),
                       "mocap": list(fuzz_to_mocap)}
        self.spread_s, self.clock = spread_s, clock
        self.counts = RelayCounts()
        self._fuzz_start: float | None = None
        self._done = threading.Event()

    @staticmethod
    def _socket() -> socket.socket:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        s.bind((LOOPBACK, 0))
        s.setblocking(False)
        return s

    def start_fuzz(self) -> None:
        self._fuzz_start = self.clock()

    @property
    def fuzz_done(self) -> bool:
        return not any(self.queues.values())

    def stop(self) -> None:
        self._done.set()
        self.join()
        for s in (self.gcs_side, self.vehicle_side, self.mocap_side):
            s.close()

    def run(self) -> None:
        sent = {name: 0 for name in self.queues}
        totals = {name: len(q) for name, q in self.queues.items()}
        while not self._done.is_set():
            readable, _, _ = select.select([self.gcs_side, self.vehicle_side], [], [], 0.002)
            for sock in readable:
                self._forward(sock)
            if self._fuzz_start is None:
                continue
            share = min((self.clock() - self._fuzz_start) / self.spread_s, 1.0)
            for name, queue in self.queues.items():
                if name == "vehicle" and self.vehicle_addr is None:
                    continue  # nothing heard from the vehicle yet
                due = math.ceil(share * totals[name]) - sent[name]
                for _ in range(min(due, len(queue))):
                    self._inject(name, queue.pop())
                    sent[name] += 1

    def _forward(self, sock: socket.socket) -> None:
        while True:
            try:
                data, addr = sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionRefusedError:
                continue
            if sock is self.vehicle_side:
                self.vehicle_addr = addr
                self._send(self.gcs_side, data, self.gcs_addr)
                self.counts.to_gcs += 1
            elif self.vehicle_addr is not None:
                self._send(self.vehicle_side, data, self.vehicle_addr)
                self.counts.to_vehicle += 1

    def _inject(self, name: str, data: bytes) -> None:
        if name == "gcs":
            self._send(self.gcs_side, data, self.gcs_addr)
            self.counts.fuzz_to_gcs += 1
        elif name == "vehicle":
            self._send(self.vehicle_side, data, self.vehicle_addr)
            self.counts.fuzz_to_vehicle += 1
        elif name == "mocap":
            self._send(self.mocap_side, data, self.mocap_addr)
            self.counts.fuzz_to_mocap += 1

    def _send(self, sock: socket.socket, data: bytes, addr: tuple[str, int]) -> None:
        try:
            sock.sendto(data, addr)
        except OSError as exc:
            self.counts.errors.append(f"{addr}: {exc}")


@dataclass
class FuzzedFlight:
    """The outcome of :func:`fly_fuzzed`: the ground station's exit status and output, its
    summary.json, the vehicle's counts.json and what the relay did."""

    returncode: int
    output: str
    summary: dict
    vehicle_counts: dict
    relay: RelayCounts
    fuzz_done: bool


def _events(path: Path) -> list[dict]:
    text = path.read_text() if path.exists() else ""
    return [json.loads(line) for line in text[:text.rfind("\n") + 1].splitlines()]


def _with_floods(rng: np.random.Generator, datagrams: list[bytes], flood: bytes,
                 n: int) -> list[bytes]:
    """``datagrams`` with ``n`` copies of ``flood`` among them, at random places."""
    out = list(datagrams)
    for at in sorted(rng.integers(0, len(out) + 1, n), reverse=True):
        out.insert(int(at), flood)
    return out


def fly_fuzzed(cfg: Config, run: Path, n_frames: int, spread_s: float, seed: int = 7,
               timeout_s: float = 120.0, floods: int = 0) -> FuzzedFlight:
    """Fly ``cfg`` with ``gcs-hybrid fly`` against ``sitl-plant`` through a :class:`FuzzRelay`
    that sends ``n_frames`` bad datagrams to each port over ``spread_s`` from the takeoff, and
    among them ``floods`` 64 kB datagrams to the vehicle (:func:`heartbeat_flood`) and to the
    mocap port (:func:`mocap_flood`). The ground station's run directory is ``run/gcs``, the
    vehicle's ``run/plant``."""
    rng = np.random.default_rng(seed)
    fuzz = (bad_telemetry(rng, n_frames),
            _with_floods(rng, bad_datagrams(rng, n_frames), heartbeat_flood(), floods),
            _with_floods(rng, bad_mocap(rng, n_frames), mocap_flood(), floods))
    link_port, mocap_port = free_udp_port(), free_udp_port()
    cfg = cfg.replace({"link.url": f"udpin:{LOOPBACK}:{link_port}",
                       "mocap_input.url": f"udpin:{LOOPBACK}:{mocap_port}"})
    run.mkdir(parents=True)
    config = run / "gcs.yaml"
    config.write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
    relay = FuzzRelay(link_port, mocap_port, *fuzz, spread_s)
    relay.start()
    plant = start_plant(cfg, run / "plant", relay.vehicle_port, mocap_port)
    gcs = subprocess.Popen([sys.executable, "-m", "gcs_hybrid.cli", "fly", str(config),
                            "--out", str(run / "gcs")], stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True)
    try:
        end = time.monotonic() + timeout_s
        events = run / "gcs" / "events.jsonl"
        while gcs.poll() is None and time.monotonic() < end and not any(
                e.get("phase") == "takeoff" for e in _events(events)):
            time.sleep(0.05)
        relay.start_fuzz()
        try:
            out, _ = gcs.communicate(timeout=max(end - time.monotonic(), 1.0))
        except subprocess.TimeoutExpired:
            gcs.kill()
            out, _ = gcs.communicate()
    finally:
        if gcs.poll() is None:
            gcs.kill()
        stop_plant(plant)
        relay.stop()
    summary_path = run / "gcs" / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    counts = json.loads((run / "plant" / "counts.json").read_text())
    return FuzzedFlight(gcs.returncode, out, summary, counts, relay.counts, relay.fuzz_done)


@dataclass
class SimulatedFuzz:
    """The outcome of :func:`fly_fuzzed_simulated`: the flight's summary and the vehicle's
    counts.json (its ``injected``: the fuzz datagrams sent, per target)."""

    summary: dict
    vehicle_counts: dict


def write_injection(path: Path, fuzz: dict[str, list[bytes]], start_s: float,
                    spread_s: float) -> None:
    """``plant.inject_file`` sending each target's datagrams (``fuzz``: ``link``, ``mocap``,
    ``vehicle``) evenly over ``spread_s`` from vehicle time ``start_s`` [s]."""
    lines = []
    for to, datagrams in fuzz.items():
        times = start_s + spread_s * np.arange(len(datagrams)) / max(len(datagrams), 1)
        lines += [json.dumps({"t": float(t), "to": to, "hex": d.hex()})
                  for t, d in zip(times, datagrams, strict=True)]
    path.write_text("\n".join(lines) + "\n")


def fly_fuzzed_simulated(cfg: Config, run: Path, n_frames: int, start_s: float,
                         spread_s: float, seed: int = 7) -> SimulatedFuzz:
    """Fly ``cfg`` with ``gcs-hybrid sitl`` in simulated time while the vehicle injects
    ``n_frames`` bad datagrams into each of the ground station's link and mocap port and its
    own input, spread over ``spread_s`` from vehicle time ``start_s`` [s]."""
    rng = np.random.default_rng(seed)
    fuzz = {"link": bad_telemetry(rng, n_frames), "vehicle": bad_datagrams(rng, n_frames),
            "mocap": bad_mocap(rng, n_frames)}
    run.mkdir(parents=True)
    inject = run.parent / f"{run.name}-fuzz.jsonl"
    write_injection(inject, fuzz, start_s, spread_s)
    summary = run_sitl(cfg.replace({"plant.inject_file": str(inject)}), run, io.StringIO())
    counts = json.loads((run / "plant" / "counts.json").read_text())
    return SimulatedFuzz(summary, counts)
