"""Bounded work per datagram, both sides: a 64 kB datagram holds thousands of frames (3,119
HEARTBEATs, 1,250 ATT_POS_MOCAP), and a local process can send many. Each end reads a datagram
up to a cap on frames and skips the rest unread (``frame_cap``), reads a bounded number of
frames per wake-up, and drains what a flood leaves waiting, dropping it unread and counted
(``wakeup_cap``): the ground station's link port (a readable callback), the SITL vehicle's link
(a physics step, or input between steps), and, through the frame reader, the mocap port.

In the SITL flight (simulated time, so the physics is never late by construction) the floods
are a fault of the vehicle's, ``plant.inject_file``: three 64 kB mocap datagrams at the ground
station's mocap port and twenty 64 kB HEARTBEAT datagrams into the vehicle's input, mid-circle.
The flight is the same as without them, and what each end read of them is the cap. (The
vehicle's physics deadlines under such floods in real time: ``bench/bench_fuzz.py``.)
"""

from __future__ import annotations

import collections
import io
import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.clock import wall
from gcs_hybrid.config import LinkFaultConfig, load_config
from gcs_hybrid.flight.sitl import run_sitl
from gcs_hybrid.mavlink.endpoint import Endpoint, Kind
from gcs_hybrid.mavlink.frames import MAX_FRAMES_PER_DATAGRAM, FrameReader
from gcs_hybrid.mavlink.inbox import Inbox
from gcs_hybrid.mavlink.stats import LinkStats
from gcs_hybrid.mavlink.transport import (
    MAX_DATAGRAMS_PER_CALLBACK,
    MAX_FRAMES_PER_CALLBACK,
    StreamPort,
    UdpinPort,
)
from gcs_hybrid.runlog.schema import CONTROL
from sitl_plant.mavlink_io import (
    FRAMES_PER_DATAGRAM,
    FRAMES_PER_POLL,
    MAX_WAITING,
    READ_PER_POLL,
    UdpSocket,
    VehicleLink,
)
from tests.fuzz import heartbeat_flood, mocap_flood, pack, packed, write_injection

VEHICLE = ("127.0.0.1", 14550)  #: the vehicle's address, as the station's port sees it
OTHER = ("127.0.0.1", 40000)


def _heartbeat(system: int = 1, component: int = 1) -> bytes:
    return pack(mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 0, 3), system, component)


class _Waiting:
    """The receive side of a socket holding ``datagrams`` ((bytes, address) each): what the
    ports read, without the kernel."""

    def __init__(self, datagrams: list[tuple[bytes, tuple[str, int]]]) -> None:
        self.waiting = collections.deque(datagrams)

    def recvfrom(self, _size: int) -> tuple[bytes, tuple[str, int]]:
        if not self.waiting:
            raise BlockingIOError
        return self.waiting.popleft()

    def recv(self, size: int) -> bytes:
        data, _ = self.recvfrom(size)
        return data


def _station_port(datagrams: list[tuple[bytes, tuple[str, int]]], stream: bool = False):
    """The ground station's udpin port (or a stream port) to vehicle 1 over ``datagrams``."""
    reader = FrameReader({1})
    stats = LinkStats(rejected=reader.rejected)
    inbox = Inbox(reader, stats, None, lambda: 0.0, lambda: 1.7e9)
    sock = _Waiting(datagrams)
    conn = SimpleNamespace(port=sock, recv=sock.recv)
    port = (StreamPort(conn, inbox, stats) if stream
            else UdpinPort(conn, inbox, stats, lambda: 0.0, 1.0, relock=False,
                           on_event=lambda kind, **data: None))
    return port, sock, stats


# -- the ground station's link ------------------------------------------------------------------

def test_a_flood_of_64_kB_datagrams_costs_a_callback_its_cap_and_is_drained() -> None:
    n_flood = 20
    flood = packed(_heartbeat())  # from the vehicle's own address and system
    port, sock, stats = _station_port([(_heartbeat(), VEHICLE)] + [(flood, VEHICLE)] * n_flood
                                      + [(_heartbeat(), OTHER), (_heartbeat(), VEHICLE)])
    port.on_readable()
    # Datagram after datagram until the callback's frames are spent (ending the one it is in),
    # each cut at its cap; everything after them read and dropped unread.
    cut = math.ceil((MAX_FRAMES_PER_CALLBACK - 1) / MAX_FRAMES_PER_DATAGRAM)
    assert stats.received["HEARTBEAT"] == 1 + cut * MAX_FRAMES_PER_DATAGRAM
    assert stats.rejected == {"frame_cap": cut, "other_address": 1,
                              "wakeup_cap": n_flood - cut + 1}
    assert not sock.waiting and stats.bytes_in == 3 * len(_heartbeat()) + n_flood * len(flood)
    # The next callback starts afresh: the vehicle's next datagram is read at once.
    sock.waiting.append((_heartbeat(), VEHICLE))
    port.on_readable()
    assert stats.received["HEARTBEAT"] == 2 + cut * MAX_FRAMES_PER_DATAGRAM


def test_a_callback_drains_up_to_its_datagrams_and_decodes_up_to_its_frames() -> None:
    n = MAX_DATAGRAMS_PER_CALLBACK + 100
    port, sock, stats = _station_port([(_heartbeat(), VEHICLE)] * n)
    port.on_readable()
    assert len(sock.waiting) == n - MAX_DATAGRAMS_PER_CALLBACK  # for the next callback
    assert stats.received["HEARTBEAT"] == MAX_FRAMES_PER_CALLBACK
    assert stats.rejected == {"wakeup_cap": MAX_DATAGRAMS_PER_CALLBACK - MAX_FRAMES_PER_CALLBACK}


def test_a_stream_read_is_decoded_up_to_the_callbacks_frames() -> None:
    port, _, stats = _station_port([(packed(_heartbeat(), 16384), VEHICLE)], stream=True)
    port.on_readable()
    assert stats.received["HEARTBEAT"] == MAX_FRAMES_PER_CALLBACK
    assert stats.rejected == {"frame_cap": 1}


# -- the vehicle's link -------------------------------------------------------------------------

class _VehicleSocket:
    """The vehicle's UDP socket holding ``datagrams``, unstamped (read at the poll's time)."""

    datagram = True

    def __init__(self, datagrams: list[bytes]) -> None:
        self.waiting = collections.deque(datagrams)
        self.read = 0

    def receive(self, max_datagrams: int) -> list[tuple[bytes, float | None]]:
        out = []
        while self.waiting and len(out) < max_datagrams:
            out.append((self.waiting.popleft(), None))
        self.read += len(out)
        return out

    def send(self, data: bytes) -> None:
        pass


def _vehicle_link(datagrams: list[bytes]) -> tuple[VehicleLink, _VehicleSocket]:
    sock = _VehicleSocket(datagrams)
    return VehicleLink(sock, 1, LinkFaultConfig(), None, lambda t: 1.7e9 + t), sock


def test_a_vehicle_read_of_many_datagrams_reads_the_clocks_once(monkeypatch) -> None:
    offsets = [0]
    realtime_minus_monotonic = wall.realtime_minus_monotonic

    def counted() -> float:
        offsets[0] += 1
        return realtime_minus_monotonic()

    sock = UdpSocket(Endpoint(Kind.UDPIN, "127.0.0.1", 0))
    sender = UdpSocket(Endpoint(Kind.UDPOUT, *sock.local_address), arrival_stamps=False)
    monkeypatch.setattr(wall, "realtime_minus_monotonic", counted)
    try:
        for _ in range(READ_PER_POLL):
            sender.send(_heartbeat())
        got = sock.receive(READ_PER_POLL)
    finally:
        sock.close()
        sender.close()
    assert len(got) == READ_PER_POLL and offsets[0] == int(sock.arrival_stamps)
    if sock.arrival_stamps:  # Linux: each stamped, in the order they arrived
        stamps = [arrival for _, arrival in got]
        assert None not in stamps and stamps == sorted(stamps)


def test_a_vehicle_poll_reads_a_64_kB_datagram_up_to_its_cap() -> None:
    n = 40
    link, sock = _vehicle_link([heartbeat_flood()] * n)
    handled: list[mavlink.MAVLink_message] = []
    assert link.poll(0.0, lambda t, m: handled.append(m)) == 1
    assert sock.read == READ_PER_POLL
    assert len(handled) == FRAMES_PER_DATAGRAM and link.counts.datagrams_cut == 1
    for k in range(1, n):  # one datagram a poll, each cut: none waits long, none is dropped
        assert link.poll(k * 1e-3, lambda t, m: handled.append(m)) == 1
    assert sock.read == n and link.poll(1.0, lambda t, m: handled.append(m)) == 0
    assert link.counts.as_dict() == {
        "datagrams": n, "datagrams_rejected": 0, "messages_accepted": n * FRAMES_PER_DATAGRAM,
        "frames_read": n * FRAMES_PER_DATAGRAM, "datagrams_cut": n, "rejected": {}}


def test_a_flood_at_the_vehicle_is_drained_its_oldest_dropped_and_the_ping_behind_it_answered():
    flood = pack(mavlink.MAVLink_param_request_list_message(1, 1), 255, 190)  # not taken
    ping = pack(mavlink.MAVLink_ping_message(7, 0, 0, 0), 255, 190)
    n = 1000
    link, sock = _vehicle_link([flood] * n + [ping])
    answered_at = None
    for k in range(n):
        t = k * 1e-3
        per_poll: list[str] = []

        def handler(_t: float, msg: mavlink.MAVLink_message, got=per_poll) -> str | None:
            got.append(msg.get_type())
            return None if msg.get_type() == "PING" else "unsupported_message"

        link.poll(t, handler)
        # The work of a poll: FRAMES_PER_POLL frames and the rest of the datagram it ends.
        assert len(per_poll) <= FRAMES_PER_POLL + FRAMES_PER_DATAGRAM - 1
        assert link.uplink.due_count(t) <= MAX_WAITING
        if "PING" in per_poll:
            answered_at = k
            break
    # Read as fast as the socket is drained, then behind what is left waiting at most.
    assert answered_at is not None
    assert answered_at <= math.ceil((n + 1) / READ_PER_POLL) + MAX_WAITING // FRAMES_PER_POLL
    counts = link.counts
    assert counts.rejected["wakeup_cap"] == counts.datagrams - counts.frames_read > 0
    assert counts.messages_accepted == 1 and counts.datagrams == n + 1


# -- the SITL flight ----------------------------------------------------------------------------

SCENARIO = "config/scenarios/sitl_paper.yaml"
#: Vehicle time [s] the floods begin at: on the circle, in the window the tracking is judged on
#: (10 s after the takeoff's blend, which ends at 9 s).
FLOOD_AT_S = 19.2
N_MOCAP, N_VEHICLE = 3, 20


def _fly(tmp_path: Path, name: str, floods: dict[str, list[bytes]]) -> tuple[dict, dict, Path]:
    """The paper's flight in simulated time with ``floods`` injected over 0.2 s from FLOOD_AT_S;
    its summary, the vehicle's counts and the run directory."""
    inject = tmp_path / f"{name}.jsonl"
    write_injection(inject, floods, FLOOD_AT_S, 0.2)
    cfg = load_config(SCENARIO, {"flight.duration_s": 12.0, "flight.status_hz": 0.5,
                                 "trajectory.landing_s": 2.5, "plant.inject_file": str(inject)})
    run = tmp_path / name
    summary = run_sitl(cfg, run, io.StringIO())
    return summary, json.loads((run / "plant" / "counts.json").read_text()), run


@pytest.fixture(scope="module")
def flights(tmp_path_factory) -> tuple[tuple[dict, dict, Path], tuple[dict, dict, Path]]:
    """The flight flooded and the same flight without the floods."""
    tmp = tmp_path_factory.mktemp("bounded")
    flooded = _fly(tmp, "flooded", {"mocap": [mocap_flood()] * N_MOCAP,
                                    "vehicle": [heartbeat_flood()] * N_VEHICLE})
    return flooded, _fly(tmp, "clean", {})


def _positions(run: Path) -> np.ndarray:
    table = np.genfromtxt((run / "control.csv").read_text().splitlines()[1:], delimiter=",")
    return CONTROL.quantity(table, "p")


def test_the_floods_change_nothing_of_the_flight(flights) -> None:
    (s, counts, run), (clean, _, clean_run) = flights
    assert counts["injected"] == {"link": 0, "mocap": N_MOCAP, "vehicle": N_VEHICLE}
    assert s["ending"]["exit_status"] == 0 and s["converged"] and s["failsafes"] == []
    assert s["mocap_rate_hz"] == clean["mocap_rate_hz"]  # no genuine frame lost
    flooded_p, clean_p = _positions(run), _positions(clean_run)
    assert flooded_p.shape == clean_p.shape
    assert np.max(np.abs(flooded_p - clean_p)) <= 1e-3  # [m]: the tracking error is ~3 mm
    assert s["rms_err_after_10s_m"] <= 0.01


def test_the_mocap_port_reads_each_64_kB_datagram_up_to_its_cap(flights) -> None:
    (s, _, _), (clean, _, _) = flights
    extra = collections.Counter(s["mocap_rejected"]) - collections.Counter(clean["mocap_rejected"])
    # Of 3,750 stale frames, the cap's are read (and judged stale by the gate), the rest skipped.
    assert extra == {"frame_cap": N_MOCAP, "stamp_stale": N_MOCAP * MAX_FRAMES_PER_DATAGRAM}


def test_the_vehicle_reads_each_64_kB_datagram_up_to_its_cap(flights) -> None:
    (_, counts, _), _ = flights
    c = counts["input"]
    # The station's datagrams hold one message each, all taken; of the floods' 62,380
    # HEARTBEATs, the cap's.
    assert c["datagrams_rejected"] == 0
    assert c["messages_accepted"] - (c["datagrams"] - N_VEHICLE) \
        == N_VEHICLE * FRAMES_PER_DATAGRAM
    assert c["datagrams_cut"] == N_VEHICLE
    assert c["frames_read"] == c["messages_accepted"]
