"""The SITL vehicle takes input at the time it arrived, not at the time its process got round to
reading it: a plant that runs late (a busy machine) and catches up on its physics grid still
applies each setpoint from the step it arrived at. Real UDP sockets on loopback."""

from __future__ import annotations

import socket
import sys
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import LinkFaultConfig
from sitl_plant.mavlink_io import Endpoint, MavlinkLink, UdpSocket

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="arrival stamps: Linux only")

#: How long the "stalled" plant leaves a datagram unread [s].
STALL_S = 0.05


def _link(t0: float) -> tuple[MavlinkLink, socket.socket]:
    vehicle = UdpSocket(Endpoint.parse("udpin:127.0.0.1:0"))
    assert vehicle.arrival_stamps
    link = MavlinkLink(vehicle, 1, LinkFaultConfig(), None, lambda t: t,
                       vehicle_time=lambda mono: mono - t0)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sender.connect(vehicle.local_address)
    return link, sender


def _heartbeat() -> bytes:
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    return bytes(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav))


def test_a_datagram_read_late_carries_the_time_it_arrived() -> None:
    vehicle = UdpSocket(Endpoint.parse("udpin:127.0.0.1:0"))
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sent = time.monotonic()
    sender.sendto(b"x", vehicle.local_address)
    time.sleep(STALL_S)
    [(data, arrival)] = vehicle.receive(8)
    assert data == b"x"
    assert sent <= arrival + 1e-4 < sent + 0.5 * STALL_S


def test_input_read_while_catching_up_is_handled_at_the_step_it_arrived_at() -> None:
    t0 = time.monotonic()
    link, sender = _link(t0)
    handled: list[float] = []

    def handler(t: float, msg: mavlink.MAVLink_message) -> None:
        handled.append(t)

    sender.send(_heartbeat())
    arrived = time.monotonic() - t0
    time.sleep(STALL_S)  # the plant is late; it now runs the steps it missed, in order
    assert link.poll(arrived - 0.01, handler) == 0  # a step before it arrived: not yet
    assert handled == []
    assert link.poll(arrived + 0.002, handler) == 1  # the first step after it arrived
    assert handled == [pytest.approx(arrived + 0.002)]
