"""Bounded work per datagram, both sides: a 64 kB datagram holds thousands of frames (3,119
HEARTBEATs, 1,250 ATT_POS_MOCAP), and a local process can send many. Each end reads a datagram
up to a cap on frames and skips the rest unread (``frame_cap``), reads a bounded number of
frames per wake-up, and drains what a flood leaves waiting, dropping it unread and counted
(``wakeup_cap``): the ground station's link port (a readable callback), the SITL vehicle's link
(a physics step, or input between steps), and, through the frame reader, the mocap port.
"""

from __future__ import annotations

import collections
import math
from types import SimpleNamespace

from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.clock import wall
from gcs_hybrid.config import LinkFaultConfig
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
from sitl_plant.mavlink_io import (
    FRAMES_PER_DATAGRAM,
    FRAMES_PER_POLL,
    MAX_WAITING,
    READ_PER_POLL,
    UdpSocket,
    VehicleLink,
)
from tests.fuzz import heartbeat_flood, pack, packed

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
    port = StreamPort(conn, inbox, stats) if stream else UdpinPort(conn, inbox, stats,
                                                                   lambda: 0.0, 1.0)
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
