"""TIMESYNC: the vehicle's clock placed on the ground station's, and the link's round trip, from
PX4-style exchanges (a fake link and clocks, so every delay is known)."""

from __future__ import annotations

from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.mavlink.timesync import TimeSync

#: The vehicle's clock runs this far ahead of the ground station's [s].
OFFSET_S = 12.5


class FakeLink:
    """What TimeSync uses of MavlinkLink: ``mav``, ``subscribe`` and ``send``."""

    def __init__(self) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.sent: list[Any] = []
        self.handlers: dict[str, Any] = {}

    def subscribe(self, msg_type: str, handler: Any) -> None:
        self.handlers[msg_type] = handler

    def send(self, msg: Any) -> None:
        self.sent.append(msg)


class Clock:
    def __init__(self) -> None:
        self.ns = 1_000_000_000

    def __call__(self) -> int:
        return self.ns


def _exchange(sync: TimeSync, link: FakeLink, clock: Clock, up_s: float, down_s: float) -> None:
    """One request answered by a vehicle ``up_s`` away one way and ``down_s`` the other."""
    ts1 = sync.request()
    clock.ns += round(up_s * 1e9)
    tc1 = clock.ns + round(OFFSET_S * 1e9)  # the vehicle's time when it answers
    clock.ns += round(down_s * 1e9)
    link.handlers["TIMESYNC"](mavlink.MAVLink_timesync_message(tc1, ts1))
    clock.ns += 200_000_000


def test_before_any_answer_nothing_is_claimed() -> None:
    sync = TimeSync(FakeLink(), clock_ns=Clock())
    assert not sync.synced
    assert sync.rtt_s is None and sync.one_way_s is None and sync.offset_s is None
    assert sync.vehicle_to_local(3.0) is None


def test_the_least_delayed_exchange_gives_the_offset_and_the_median_the_round_trip() -> None:
    link, clock = FakeLink(), Clock()
    sync = TimeSync(link, clock_ns=clock)
    # Symmetric 1 ms legs, except two exchanges queued on the way back (their midpoint is off).
    for up, down in ((0.001, 0.001), (0.001, 0.030), (0.001, 0.001), (0.001, 0.050)):
        _exchange(sync, link, clock, up, down)
    assert sync.offset_s == pytest.approx(OFFSET_S, abs=1e-9)
    assert sync.rtt_s == pytest.approx(0.5 * (0.002 + 0.031))
    assert sync.one_way_s == pytest.approx(0.001)
    assert sync.vehicle_to_local(OFFSET_S + 2.0) == pytest.approx(2.0, abs=1e-9)


def test_an_asymmetric_link_biases_the_offset_by_half_the_difference() -> None:
    link, clock = FakeLink(), Clock()
    sync = TimeSync(link, clock_ns=clock)
    _exchange(sync, link, clock, 0.001, 0.003)
    assert sync.offset_s == pytest.approx(OFFSET_S - 0.001, abs=1e-9)


def test_the_vehicles_own_requests_are_answered_with_our_time() -> None:
    link, clock = FakeLink(), Clock()
    sync = TimeSync(link, clock_ns=clock)
    link.handlers["TIMESYNC"](mavlink.MAVLink_timesync_message(0, 777))
    [reply] = link.sent
    assert (reply.tc1, reply.ts1) == (clock(), 777)
    assert not sync.synced


def test_answers_to_requests_never_made_or_answered_already_are_refused() -> None:
    link, clock = FakeLink(), Clock()
    sync = TimeSync(link, clock_ns=clock)
    forged = mavlink.MAVLink_timesync_message(5 * 10**18, clock() - 1_000_000)
    assert link.handlers["TIMESYNC"](forged) == "unmatched"
    assert not sync.synced
    ts1 = sync.request()
    clock.ns += 2_000_000
    answer = mavlink.MAVLink_timesync_message(clock.ns + round(OFFSET_S * 1e9), ts1)
    assert link.handlers["TIMESYNC"](answer) is None
    offset = sync.offset_s
    clock.ns += 2_000_000
    replayed = mavlink.MAVLink_timesync_message(10**18, ts1)
    assert link.handlers["TIMESYNC"](replayed) == "unmatched"
    assert sync.offset_s == offset
