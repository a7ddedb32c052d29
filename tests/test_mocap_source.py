"""MavlinkMocapSource over real UDP sockets on 127.0.0.1, with a pymavlink sender; and its
decoding of one wake-up's datagrams (MavlinkPoses), with given arrival times."""

from __future__ import annotations

import asyncio
import math
import socket
import sys
import time
from collections.abc import Awaitable, Callable

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.clock import wall_clock
from gcs_hybrid.clock.arrival import Arrivals, Datagram
from gcs_hybrid.clock.queued import datagram_bytes
from gcs_hybrid.config import ConfigError, MocapInputConfig
from gcs_hybrid.errors import MocapSourceError
from gcs_hybrid.mocap.frames import frame_conversion
from gcs_hybrid.mocap.mavlink_poses import DATAGRAMS_PER_WAKEUP, MavlinkPoses
from gcs_hybrid.mocap.mavlink_source import MavlinkMocapSource
from gcs_hybrid.mocap.pipeline import PoseFrame
from gcs_hybrid.rotations import euler_zyx_to_matrix, quat_from_matrix, quat_to_matrix

R_NED = euler_zyx_to_matrix(0.7, -0.2, 0.3)
Q_NED = quat_from_matrix(R_NED)
P_NED = np.array([0.5, -1.0, -1.2])
NAN_COV = [math.nan] * 21
#: Deadline of each wait for datagrams on the loopback to be handled [s] (a failure's cost only).
WAIT_S = 10.0


class FakeClock:
    """The ground station's clock, set by the test."""

    def __init__(self, t: float = 50.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


class Sender:
    """A mocap bridge: pymavlink frames sent from a UDP socket to the source."""

    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.addr = ("127.0.0.1", port)
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=197)

    def send(self, msg: mavlink.MAVLink_message, v1: bool = False) -> None:
        self.raw(bytes(msg.pack(self.mav, force_mavlink1=v1)))
        self.mav.seq = (self.mav.seq + 1) % 256

    def raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.addr)

    def mocap(self, t_us: int, p=P_NED, q=Q_NED, v1: bool = False) -> None:
        self.send(self.mav.att_pos_mocap_encode(t_us, list(q), *p), v1=v1)

    def odometry(self, t_us: int, p=P_NED, q=Q_NED, frame=mavlink.MAV_FRAME_LOCAL_NED,
                 child=mavlink.MAV_FRAME_BODY_FRD, quality: int = 100) -> None:
        self.send(self.mav.odometry_encode(t_us, frame, child, *p, list(q), 0, 0, 0, 0, 0, 0,
                                           NAN_COV, NAN_COV, quality=quality))

    def close(self) -> None:
        self.sock.close()


def cfg(**kw) -> MocapInputConfig:
    c = MocapInputConfig(**{"url": "udpin:127.0.0.1:0", **kw})
    c.validate("mocap_input")
    return c


async def until(cond: Callable[[], bool], timeout: float = WAIT_S) -> None:
    """Wait (bounded) until ``cond()`` holds: datagrams are handled by the event loop."""
    async with asyncio.timeout(timeout):
        while not cond():
            await asyncio.sleep(0.001)


def run_with_source(c: MocapInputConfig, body: Callable[..., Awaitable[None]],
                    vehicle_to_local=None, clock: FakeClock | None = None) -> None:
    async def main() -> None:
        async with MavlinkMocapSource(c, vehicle_to_local, clock or FakeClock()) as source:
            assert source.port > 0
            sender = Sender(source.port)
            try:
                await body(source, sender)
            finally:
                sender.close()
    asyncio.run(main())


async def take(source: MavlinkMocapSource, n: int) -> list[PoseFrame]:
    async with asyncio.timeout(WAIT_S):
        return [await anext(source) for _ in range(n)]


def assert_pose(frame: PoseFrame, p=P_NED, r=R_NED) -> None:
    np.testing.assert_allclose(frame.position, p, atol=1e-6)
    np.testing.assert_allclose(frame.rotation, r, atol=1e-6)
    np.testing.assert_allclose(quat_to_matrix(frame.quaternion), frame.rotation, atol=1e-12)
    assert np.linalg.norm(frame.quaternion) == pytest.approx(1.0, abs=1e-12)


def test_good_frames_mavlink2_and_1_both_messages() -> None:
    clock = FakeClock(50.0)

    async def body(source: MavlinkMocapSource, tx: Sender) -> None:
        tx.mocap(1_000_000)
        tx.odometry(1_010_000)
        tx.mocap(1_020_000, v1=True)
        frames = await take(source, 3)
        tx.odometry(1_030_000, frame=mavlink.MAV_FRAME_LOCAL_FRD)
        frames += await take(source, 1)
        for f in frames:
            assert_pose(f)
            assert f.t_receive == 50.0
        assert [f.t_capture for f in frames] == pytest.approx([49.96, 49.97, 49.98, 49.99],
                                                              abs=1e-9)
        s = source.stats
        assert (s.received, s.accepted, s.rejected, s.time_fallbacks) == (4, 4, {}, 0)

    run_with_source(cfg(), body, vehicle_to_local=lambda t: t + 48.96, clock=clock)


@pytest.mark.parametrize("frame", ["zup", "yup"])
def test_frame_conversion_applied(frame: str) -> None:
    to_src = frame_conversion(frame).inverse()

    async def body(source: MavlinkMocapSource, tx: Sender) -> None:
        tx.mocap(1_000_000, p=to_src.position(P_NED), q=to_src.attitude(Q_NED))
        tx.odometry(1_010_000, p=to_src.position(P_NED), q=to_src.attitude(Q_NED))
        for f in await take(source, 2):
            assert_pose(f)

    run_with_source(cfg(frame=frame), body, vehicle_to_local=lambda t: t + 48.98)


def test_bad_frames_counted_by_reason_and_good_ones_still_yielded() -> None:
    clock = FakeClock(50.0)

    async def body(source: MavlinkMocapSource, tx: Sender) -> None:
        good = bytes(tx.mav.att_pos_mocap_encode(1, list(Q_NED), 0, 0, 0).pack(tx.mav))
        sends = [
            lambda: tx.mocap(1_000_000),                                       # good
            lambda: tx.mocap(1_010_000, p=(math.nan, 0.0, 0.0)),               # non_finite
            lambda: tx.mocap(1_020_000, q=(0.9, 0.0, 0.0, 0.0)),               # non_unit_quaternion
            lambda: tx.mocap(1_000_000),                                       # repeated_timestamp
            lambda: tx.mocap(990_000),                                         # backwards_timestamp
            lambda: tx.mocap(1_030_000, p=P_NED + [10.0, 0.0, 0.0]),           # position_jump
            lambda: tx.odometry(1_040_000, frame=mavlink.MAV_FRAME_LOCAL_FLU), # odometry_frame
            lambda: tx.odometry(1_040_000, child=mavlink.MAV_FRAME_BODY_NED),  # odometry_frame
            lambda: tx.odometry(1_040_000, quality=-1),                        # odometry_failed
            lambda: tx.raw(b"\x00garbage\xff\xfe not mavlink at all" * 3),     # bad_bytes
            lambda: tx.raw(good[:-3] + bytes([good[-3] ^ 0xFF]) + good[-2:]),  # bad_crc
            lambda: tx.raw(good[:12]),                                         # truncated
            lambda: tx.send(tx.mav.heartbeat_encode(18, 8, 0, 0, 0)),          # other_message
        ]
        for n, send in enumerate(sends, 1):  # one at a time: each is read, none dropped
            send()
            await until(lambda n=n: source.stats.received == n)
        clock.t = 50.05
        tx.mocap(1_050_000, p=P_NED + [0.3, 0.0, 0.0])            # good: 0.3 m in 50 ms
        frames = await take(source, 2)
        assert_pose(frames[0])
        assert_pose(frames[1], p=P_NED + [0.3, 0.0, 0.0])
        await until(lambda: source.stats.received == 14)
        s = source.stats
        assert s.accepted == 2
        assert s.rejected == {"backwards_timestamp": 1, "bad_bytes": 1, "bad_crc": 1,
                              "non_finite": 1, "non_unit_quaternion": 1, "odometry_failed": 1,
                              "odometry_frame": 2, "other_message": 1, "position_jump": 1,
                              "repeated_timestamp": 1, "truncated": 1}
        assert s.accepted + sum(s.rejected.values()) == s.received

    run_with_source(cfg(), body, vehicle_to_local=lambda t: t + 48.95, clock=clock)


def test_vehicle_time_base_maps_and_falls_back() -> None:
    clock = FakeClock(200.0)
    mapping: dict[str, float | None] = {"offset": None}

    def vehicle_to_local(t: float) -> float | None:
        return None if mapping["offset"] is None else t + mapping["offset"]

    async def body(source: MavlinkMocapSource, tx: Sender) -> None:
        tx.mocap(3_000_000)                    # no mapping yet: receive - latency
        (f,) = await take(source, 1)
        assert (f.t_capture, f.t_receive) == pytest.approx((199.97, 200.0))
        mapping["offset"] = 196.99
        clock.t = 200.05
        tx.mocap(3_010_000)
        (f,) = await take(source, 1)
        assert (f.t_capture, f.t_receive) == pytest.approx((200.0, 200.05))
        mapping["offset"] = 196.9                # re-estimated: 3.02 s maps before 200.0
        tx.mocap(3_020_000)
        await until(lambda: source.stats.received == 3)
        mapping["offset"] = 196.99
        tx.mocap(3_030_000)
        (f,) = await take(source, 1)
        assert f.t_capture == pytest.approx(200.02)
        s = source.stats
        assert (s.time_fallbacks, s.rejected) == (1, {"capture_time_backwards": 1})

    run_with_source(cfg(latency_s=0.03), body, vehicle_to_local=vehicle_to_local, clock=clock)


def test_vehicle_time_base_without_mapping_callable() -> None:
    clock = FakeClock(10.0)

    async def body(source: MavlinkMocapSource, tx: Sender) -> None:
        tx.mocap(5_000_000)
        (f,) = await take(source, 1)
        assert f.t_capture == pytest.approx(9.99)
        assert source.stats.time_fallbacks == 1

    run_with_source(cfg(latency_s=0.01), body, clock=clock)


def test_receive_time_base_with_latency_ignores_time_usec() -> None:
    clock = FakeClock(10.0)

    async def body(source: MavlinkMocapSource, tx: Sender) -> None:
        for i in range(3):
            clock.t = 10.0 + 0.01 * i
            tx.mocap(0)                        # a bridge that sends no time stamp
            (f,) = await take(source, 1)
            assert (f.t_capture, f.t_receive) == pytest.approx((clock.t - 0.025, clock.t))
        s = source.stats
        assert (s.accepted, s.time_fallbacks, s.rejected) == (3, 0, {})

    run_with_source(cfg(time_base="receive", latency_s=0.025), body,
                    vehicle_to_local=lambda t: 1e9, clock=clock)


def test_rate_estimate_and_slow_consumer() -> None:
    clock = FakeClock(0.0)

    async def body(source: MavlinkMocapSource, tx: Sender) -> None:
        for i in range(300):                   # 300 frames at 100 Hz, nobody reading
            clock.t = 0.01 * i
            tx.mocap(1_000_000 + 10_000 * i)
            await until(lambda n=i + 1: source.stats.received == n)
        s = source.stats
        assert s.accepted == 300 and s.dropped == 300 - 256
        assert s.rate_hz == pytest.approx(100.0, abs=1.0)
        clock.t = 10.0
        assert source.stats.rate_hz == 0.0
        frames = await take(source, 256)
        assert frames[0].t_receive == pytest.approx(0.44)

    run_with_source(cfg(), body, vehicle_to_local=lambda t: t - 1.0, clock=clock)


def test_close_ends_iteration_and_bind_errors_are_clear() -> None:
    async def main() -> None:
        source = MavlinkMocapSource(cfg())
        with pytest.raises(MocapSourceError, match="call start"):
            await anext(source)
        await source.start()
        other = MavlinkMocapSource(cfg(url=f"udpin:127.0.0.1:{source.port}"))
        with pytest.raises(MocapSourceError, match="cannot bind"):
            await other.start()

        async def consume() -> list[PoseFrame]:
            return [f async for f in source]

        task = asyncio.create_task(consume())
        await asyncio.sleep(0.01)
        source.close()
        async with asyncio.timeout(WAIT_S):
            assert await task == []

    asyncio.run(main())


def test_url_must_be_udpin() -> None:
    with pytest.raises(ConfigError, match=r"^mocap_input\.url: expected 'udpin:HOST:PORT'"):
        MavlinkMocapSource(cfg(url="udpout:127.0.0.1:14550"))


# -- arrivals and backlogs (issue 19) ---------------------------------------------------------
@pytest.mark.skipif(sys.platform != "linux", reason="the kernel's arrival stamps: Linux")
def _wait_in_kernel(sock: socket.socket, nbytes: int) -> None:
    """Wait (blocking the loop, as a stalled station) until ``nbytes`` of datagrams wait in
    ``sock``: loopback delivers within the send call on an idle machine, tens of ms later on a
    busy one."""
    clock = wall_clock()
    start = clock()
    while datagram_bytes(sock, nbytes) < nbytes:
        assert clock() - start < 10.0, "the datagrams sent never arrived"
        time.sleep(0.001)


def test_a_frame_read_late_is_received_when_it_arrived() -> None:
    """The loop busy for 0.3 s after the datagrams came: each frame's receive time is its
    datagram's arrival (the kernel's stamp), not the moment the loop read it."""
    clock = wall_clock()

    async def body(source: MavlinkMocapSource, tx: Sender) -> None:
        sent_from = clock()
        for k in range(3):
            tx.mocap(1_000_000 + 10_000 * k)
        _wait_in_kernel(source._sock, 3 * 48)  # stamped by then: a busy machine's loopback lags
        sent_by = clock()
        time.sleep(0.3)  # the loop does not run: a stall of the ground station
        read_from = clock()
        frames = await take(source, 3)
        for f in frames:
            assert sent_from <= f.t_receive <= sent_by + 0.005 < read_from - 0.29

    t0 = clock()  # the stamps 1.0 s, 1.01 s, 1.02 s map to 20 ms before now on
    run_with_source(cfg(), body, vehicle_to_local=lambda t: t - 1.02 + t0, clock=clock)


def test_all_datagrams_waiting_are_read_at_one_wake_up_and_a_backlog_cut_to_the_newest() -> None:
    """Ten datagrams waiting when the loop wakes, more than DATAGRAMS_PER_WAKEUP: all ten are
    read then, the newest decoded and yielded, the older ones counted as ``backlog`` (dropped
    undecoded), not left to be read one a loop iteration behind the fresh ones."""
    clock = FakeClock(50.0)

    async def body(source: MavlinkMocapSource, tx: Sender) -> None:
        for k in range(10):
            tx.mocap(1_000_000 + 10_000 * k)
        _wait_in_kernel(source._sock, 10 * 48)
        await until(lambda: source.stats.received == 10)
        s = source.stats
        assert 10 > DATAGRAMS_PER_WAKEUP and (s.accepted, s.rejected) == (1, {"backlog": 9})
        (frame,) = await take(source, 1)
        assert frame.stamp == pytest.approx(1.09)
        tx.mocap(1_100_000)
        tx.mocap(1_110_000)  # no backlog: both decoded, in order
        frames = await take(source, 2)
        assert [f.stamp for f in frames] == pytest.approx([1.1, 1.11])

    run_with_source(cfg(), body, vehicle_to_local=lambda t: t + 48.9, clock=clock)


def test_poses_are_received_at_their_datagrams_arrival_on_the_clock() -> None:
    """The kernel stamps arrivals on the host's real time: each is put on the flight's clock
    by the clocks' offset at the wake-up (never later than the wake-up itself); a datagram
    without a stamp arrived when it was read."""
    offset = 1.7e9
    poses = MavlinkPoses(cfg(), 1, lambda t: t + 48.9)
    tx = mavlink.MAVLink(None, srcSystem=1, srcComponent=197)

    def datagram(k: int, stamp: float | None) -> Datagram:
        msg = tx.att_pos_mocap_encode(1_000_000 + 10_000 * k, list(Q_NED), *P_NED)
        return Datagram(bytes(msg.pack(tx)), ("127.0.0.1", 5000), stamp)

    assert DATAGRAMS_PER_WAKEUP >= 3  # all three decoded
    frames = poses.read([datagram(0, offset + 49.92), datagram(1, offset + 49.93),
                         datagram(2, offset + 50.2)], Arrivals(50.0, offset))
    frames += poses.read([datagram(3, None)], Arrivals(50.01, offset))
    assert [f.t_receive for f in frames] == pytest.approx([49.92, 49.93, 50.0, 50.01])
    assert [f.t_capture for f in frames] == pytest.approx([49.9, 49.91, 49.92, 49.93])
