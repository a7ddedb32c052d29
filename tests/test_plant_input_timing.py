"""The SITL vehicle takes input at the time it arrived, not at the time its process got round to
reading it: a plant that runs late (a busy machine) and catches up on its physics grid still
applies each setpoint from the step it arrived at. Real UDP sockets on loopback."""

from __future__ import annotations

import select
import socket
import sys
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import LinkFaultConfig
from gcs_hybrid.mavlink.endpoint import Endpoint, Kind
from sitl_plant.mavlink_io import UdpSocket, VehicleLink

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="arrival stamps: Linux only")

#: How long the "stalled" plant leaves a datagram unread [s].
STALL_S = 0.05
#: Error of an arrival stamp's conversion from the real-time clock to the monotonic one [s].
CLOCK_TOL_S = 1e-4


def _link(t0: float) -> tuple[VehicleLink, socket.socket]:
    vehicle = UdpSocket(Endpoint(Kind.UDPIN, "127.0.0.1", 0))
    assert vehicle.arrival_stamps
    link = VehicleLink(vehicle, 1, LinkFaultConfig(), None, lambda t: t,
                       vehicle_time=lambda mono: mono - t0)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sender.connect(vehicle.local_address)
    return link, sender


def _queued(sock: UdpSocket) -> float:
    """Wait until the datagram just sent waits in ``sock`` (so the kernel has stamped it: on a
    busy machine loopback delivery can lag the send by tens of ms), then the monotonic time."""
    assert select.select([sock.sock], [], [], 10.0)[0], "the datagram sent never arrived"
    return time.monotonic()


def _heartbeat() -> bytes:
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    return bytes(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav))


def test_a_datagram_read_late_carries_the_time_it_arrived() -> None:
    vehicle = UdpSocket(Endpoint(Kind.UDPIN, "127.0.0.1", 0))
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    before = time.monotonic()
    sender.sendto(b"x", vehicle.local_address)
    after = _queued(vehicle)
    time.sleep(STALL_S)
    [(data, arrival)] = vehicle.receive(8)
    read = time.monotonic()
    assert data == b"x"
    # Stamped between its send and its queueing, not when read (at least STALL_S later).
    assert before - CLOCK_TOL_S <= arrival <= after + CLOCK_TOL_S, (before, arrival, after)
    assert read - arrival >= STALL_S


def test_input_read_while_catching_up_is_handled_at_the_step_it_arrived_at() -> None:
    t0 = time.monotonic()
    link, sender = _link(t0)
    handled: list[float] = []

    def handler(t: float, msg: mavlink.MAVLink_message) -> None:
        handled.append(t)

    before = time.monotonic() - t0
    sender.send(_heartbeat())
    after = _queued(link.sock) - t0
    time.sleep(STALL_S)  # the plant is late; it now runs the steps it missed, in order
    step = 0.001  # the physics grid
    assert link.poll(before - step, handler) == 0  # a step before it arrived: not yet
    assert handled == []
    assert link.poll(after + step, handler) == 1  # the first step after it arrived
    assert handled == [pytest.approx(after + step)]
