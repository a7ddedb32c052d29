"""Bounded work per datagram: a 64 kB datagram holds thousands of frames (3,119 HEARTBEATs),
and a local process can send many. The ground station's link port (a readable callback) reads a
datagram up to a cap on frames and skips the rest unread (``frame_cap``), reads a bounded number
of frames per wake-up, and drains what a flood leaves waiting, dropping it unread and counted
(``wakeup_cap``).
"""

from __future__ import annotations

import collections
import math
from types import SimpleNamespace

from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.mavlink.frames import MAX_FRAMES_PER_DATAGRAM, FrameReader
from gcs_hybrid.mavlink.inbox import Inbox
from gcs_hybrid.mavlink.stats import LinkStats
from gcs_hybrid.mavlink.transport import (
    MAX_DATAGRAMS_PER_CALLBACK,
    MAX_FRAMES_PER_CALLBACK,
    StreamPort,
    UdpinPort,
)
from tests.fuzz import pack, packed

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
