"""The mocap input cannot be moved by a stranger (finding D5): only the configured sender is heard,
stamps must fit their receive times, and the flight rejects poses that disagree with its
prediction; a sustained disagreement is a failsafe."""

from __future__ import annotations

import asyncio
import io
import json
import math
import socket
import types

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.clock.arrival import Arrivals, Datagram
from gcs_hybrid.config import ConfigError, MocapInputConfig, config_from_dict, load_config
from gcs_hybrid.estimation.kalman import kf_init, kf_update, prediction_gate
from gcs_hybrid.flight.context import Connections
from gcs_hybrid.flight.flight import Flight
from gcs_hybrid.flight.phases import Phase
from gcs_hybrid.mavlink.vehicle_state import VehicleState
from gcs_hybrid.mocap.mavlink_poses import MavlinkPoses
from gcs_hybrid.mocap.mavlink_source import MavlinkMocapSource
from gcs_hybrid.mocap.pipeline import MocapStats, PoseFrame
from tests.test_mocap_source import WAIT_S, FakeClock, take, until

Q = [1.0, 0.0, 0.0, 0.0]
R = np.eye(3)
#: The vehicle's clock minus the ground station's [s].
OFFSET_S = 40.0
#: Another host, as far as the ground station can tell: Linux routes all of 127/8 to loopback.
OTHER_HOST = "127.0.0.2"


def to_local(stamp: float) -> float:
    """The TIMESYNC mapping of the vehicle's stamps to the ground station's clock."""
    return stamp - OFFSET_S


def mocap_bytes(mav: mavlink.MAVLink, stamp: float, p: np.ndarray) -> bytes:
    data = bytes(mav.att_pos_mocap_encode(round(stamp * 1e6), Q, *p).pack(mav))
    mav.seq = (mav.seq + 1) % 256
    return data


def mocap_cfg(**kw) -> MocapInputConfig:
    c = MocapInputConfig(**{"url": "udpin:127.0.0.1:0", **kw})
    c.validate("mocap_input")
    return c


# -- only the configured sender ----------------------------------------------------------------
def test_the_default_sender_is_the_sitl_plant_on_loopback_with_the_vehicles_system_id() -> None:
    cfg = config_from_dict({})
    assert cfg.mocap_input.source_hosts == ("127.0.0.1",) and cfg.mocap_input.system_id is None
    source = MavlinkMocapSource(cfg.mocap_input, link_target=cfg.link.target_system)
    assert source.system_id == cfg.link.target_system == cfg.plant.system_id
    other = config_from_dict({}, {"link.target_system": 3})
    assert MavlinkMocapSource(other.mocap_input, link_target=3).system_id == 3
    pinned = config_from_dict({}, {"mocap_input.system_id": 9}).mocap_input
    assert MavlinkMocapSource(pinned, link_target=3).system_id == 9


@pytest.mark.parametrize(("overrides", "message"), [
    ({"mocap_input.source_hosts": ["localhost"]},
     "mocap_input.source_hosts: expected a list of IP addresses, got ['localhost']"),
    ({"mocap_input.source_hosts": []}, "mocap_input.source_hosts: expected a list of IP"),
    ({"mocap_input.system_id": 0}, "mocap_input.system_id: expected null (the link's target"),
    ({"mocap_input.latency_s": 0.3}, "mocap_input.max_latency_s: expected a latency > 0 s and "
                                     ">= latency_s=0.3, got 0.25"),
    ({"mocap_input.stamp_tolerance_s": -1}, "mocap_input.stamp_tolerance_s: expected a tolerance"),
    ({"estimator.gate_m": 0}, "estimator.gate_m: expected a distance > 0 m, got 0.0"),
    ({"estimator.gate_sigmas": -1}, "estimator.gate_sigmas: expected a number >= 0"),
])
def test_bad_sender_and_gate_settings_are_one_line_errors(overrides, message) -> None:
    with pytest.raises(ConfigError) as err:
        config_from_dict({}, overrides)
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


def test_spoofers_on_another_host_or_with_another_system_id_are_rejected_and_counted() -> None:
    """D5: a spoofer from another system id moved the estimate 12.7 cm. Real sockets: the genuine
    bridge (127.0.0.1, system 1) and two spoofers sending plausible poses 5 ms after each genuine
    one, 2 cm off: one from 127.0.0.2, one from 127.0.0.1 as system 2."""
    clock = FakeClock(50.0)
    genuine = [(OFFSET_S + 49.8 + 0.01 * k, np.array([0.001 * k, 0.0, -1.0])) for k in range(20)]

    async def main() -> None:
        async with MavlinkMocapSource(mocap_cfg(), to_local, clock) as source:
            dest = ("127.0.0.1", source.port)
            socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(3)]
            try:
                socks[1].bind((OTHER_HOST, 0))
                senders = [(socks[0], mavlink.MAVLink(None, srcSystem=1, srcComponent=197)),
                           (socks[1], mavlink.MAVLink(None, srcSystem=1, srcComponent=197)),
                           (socks[2], mavlink.MAVLink(None, srcSystem=2, srcComponent=197))]
                for stamp, p in genuine:
                    for i, (sock, mav) in enumerate(senders):
                        sock.sendto(mocap_bytes(mav, stamp + 0.005 * (i > 0),
                                                p + [0.02 * (i > 0), 0, 0]), dest)
                    await until(lambda n=source.stats.received + 3: source.stats.received == n)
                frames = await take(source, len(genuine))
            finally:
                for sock in socks:
                    sock.close()
            s = source.stats
            assert (s.received, s.accepted) == (60, 20)
            assert s.rejected == {"other_source": 20, "other_system": 20}
            np.testing.assert_allclose([f.position for f in frames], [p for _, p in genuine])

    asyncio.run(main())


def test_the_configured_sender_is_heard_wherever_it_is() -> None:
    clock = FakeClock(50.0)
    cfg = mocap_cfg(url="udpin:0.0.0.0:0", source_hosts=(OTHER_HOST,), system_id=7)

    async def main() -> None:
        async with MavlinkMocapSource(cfg, to_local, clock, link_target=1) as source:
            bridge, plant = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
            try:
                bridge.bind((OTHER_HOST, 0))
                mav7, mav1 = (mavlink.MAVLink(None, srcSystem=i, srcComponent=197) for i in (7, 1))
                bridge.sendto(mocap_bytes(mav7, OFFSET_S + 49.99, np.zeros(3)),
                              ("127.0.0.1", source.port))
                plant.sendto(mocap_bytes(mav1, OFFSET_S + 49.995, np.zeros(3)),
                             ("127.0.0.1", source.port))
                (frame,) = await take(source, 1)
                await until(lambda: source.stats.received == 2)
            finally:
                bridge.close()
                plant.close()
            assert frame.t_capture == pytest.approx(49.99)
            assert source.stats.rejected == {"other_source": 1}

    asyncio.run(main())


def test_a_motioncapture_source_takes_only_its_rigid_body() -> None:
    pytest.importorskip("motioncapture")
    from gcs_hybrid.mocap.motioncapture_source import MotionCaptureSource

    cfg = MocapInputConfig(source="motioncapture", backend="mock", time_base="receive",
                           rigid_body="mqx")
    cfg.validate("mocap_input")
    bodies = "intruder(4,5,6,1,0,0,0);mqx(1,2,3,1,0,0,0);mqx2(7,8,9,1,0,0,0)"

    async def main() -> list[PoseFrame]:
        options = {"rigid_bodies": bodies, "frequency": "200"}
        async with MotionCaptureSource(cfg, options=options) as source:
            async with asyncio.timeout(WAIT_S):
                return [await anext(source) for _ in range(5)]

    for frame in asyncio.run(main()):
        np.testing.assert_allclose(frame.position, [1.0, 2.0, 3.0], atol=1e-6)


# -- the property: exactly the genuine frames --------------------------------------------------
KINDS = ("other_host", "other_system", "future", "stale", "jump", "replay")


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 120),
       forged=st.lists(st.tuples(st.floats(0.0, 1.0), st.sampled_from(KINDS),
                                 st.floats(0.0, 4.0)), max_size=40))
def test_of_genuine_and_forged_frames_exactly_the_genuine_ones_are_accepted(seed, n, forged):
    """A body moving at up to 3 m/s (max_speed_m_s 10), 0.5 mm noise, 100 Hz, 0-50 ms latency,
    the vehicle clock mapped (TIMESYNC), the first frame genuine; after genuine frame k, forged
    ones arrive at the same receive time: from another host or system id (plausible: 5 ms later,
    at the body), stamped 0.1 s to 10^4 s ahead or 0.3 s to 10^2 s behind, 5 ms later but moved
    0.5 m to 10^4 m, or a replay of frame k. Such frames can pass only if their stamp lies within
    stamp_tolerance_s ahead of their receive time AND their position within the allowed jump (see
    pose_filter's docstring): none of these does. The datagrams are handed to the source's
    decoding directly, each at a wake-up of its own, with its receive time and sender address."""
    rng = np.random.default_rng(seed)
    velocity = rng.uniform(-1.0, 1.0, 3) * math.sqrt(3.0)
    stamps = 100.0 + 0.01 * np.arange(n)
    positions = (rng.uniform(-2, 2, 3) + (stamps - stamps[0])[:, None] * velocity
                 + rng.normal(0.0, 5e-4, (n, 3)))
    receive = np.maximum.accumulate(to_local(stamps) + rng.uniform(0.0, 0.05, n))
    mav = {sid: mavlink.MAVLink(None, srcSystem=sid, srcComponent=197) for sid in (1, 2)}
    here, there = ("127.0.0.1", 40000), (OTHER_HOST, 40000)
    after: dict[int, list[tuple[str, float]]] = {}
    for where, kind, size in forged:
        after.setdefault(int(where * (n - 1)), []).append((kind, size))

    def forgery(k: int, kind: str, size: float) -> tuple[bytes, tuple[str, int]]:
        stamp, p = stamps[k] + 0.005, positions[k]
        if kind == "other_host":
            return mocap_bytes(mav[1], stamp, p), there
        if kind == "other_system":
            return mocap_bytes(mav[2], stamp, p), here
        if kind == "future":
            return mocap_bytes(mav[1], stamps[k] + 0.1 * 10 ** size, p), here
        if kind == "stale":
            return mocap_bytes(mav[1], stamps[k] - 0.3 * 10 ** (size / 2), p), here
        if kind == "jump":
            direction = rng.normal(size=3)
            step = 0.5 * 10 ** size * direction / np.linalg.norm(direction)
            return mocap_bytes(mav[1], stamp, p + step), here
        return replay, here

    poses = MavlinkPoses(mocap_cfg(), 1, to_local)
    frames: list[PoseFrame] = []
    for k in range(n):
        replay = mocap_bytes(mav[1], stamps[k], positions[k])
        for data, addr in [(replay, here), *(forgery(k, kind, size)
                                             for kind, size in after.get(k, []))]:
            frames += poses.read([Datagram(data, addr, None)], Arrivals(receive[k]))
    stats = poses.pipeline.stats(receive[-1])
    n_forged = sum(len(v) for v in after.values())
    assert (stats.received, stats.accepted) == (n + n_forged, n), stats.rejected
    np.testing.assert_allclose([f.position for f in frames], positions, atol=1e-5)
    kinds = [kind for v in after.values() for kind, _ in v]
    assert stats.rejected.get("other_source", 0) == kinds.count("other_host")
    assert stats.rejected.get("other_system", 0) == kinds.count("other_system")


# -- the flight's prediction gate --------------------------------------------------------------
def circle(t: float) -> np.ndarray:
    """The paper's circle (eq. 57): radius 1 m at 1 rad/s, 1 m up (NED)."""
    return np.array([math.sin(t), math.cos(t), -1.0])


def test_the_prediction_gate_is_tight_while_frames_arrive_and_widens_after_a_dropout() -> None:
    est = config_from_dict({}).estimator
    rng = np.random.default_rng(1)
    kf = kf_init(0.0, circle(0.0), est)
    for k in range(1, 500):
        kf = kf_update(kf, 0.01 * k, circle(0.01 * k) + rng.normal(0, 5e-4, 3), est)
    error, bound = prediction_gate(kf, 5.0, circle(5.0), 0.01, est)
    assert error < 0.003 and 0.03 < bound < 0.035
    assert prediction_gate(kf, 5.0, circle(5.0) + [0.1, 0, 0], 0.01, est)[0] > bound
    # 0.31 s unseen: the bound covers the prediction's spread (the filter's acceleration is
    # noisy: 39 mm off here, 45 mm in the SITL flight); rejected frames keep it tight
    error, wide = prediction_gate(kf, 5.3, circle(5.3), 0.31, est)
    assert 0.03 < error < 0.1 < 0.2 < wide
    assert prediction_gate(kf, 5.3, circle(5.3), 0.01, est)[1] == pytest.approx(bound, rel=0.05)


class _Mocap:
    stats = MocapStats()


class _Link:
    def __init__(self, clock: FakeClock) -> None:
        self.clock = clock

    @property
    def last_heard(self) -> float:
        return self.clock.t


class _Commander:
    def __init__(self) -> None:
        self.modes: list[str] = []

    async def set_mode(self, mode) -> None:
        self.modes.append(mode.name)


def flight_in_track(tmp_path) -> tuple[Flight, FakeClock]:
    """A Flight in its track phase with stand-ins for the link, the commander and the source:
    only its frame path and checks run."""
    clock = FakeClock(0.0)
    flight = Flight(load_config("config/scenarios/sitl_paper.yaml"), tmp_path, io.StringIO(),
                    clock)
    telemetry = types.SimpleNamespace(state=VehicleState())  # nothing reported: no battery failsafe
    flight.attach(Connections(_Link(clock), telemetry, _Commander(), None, _Mocap()), task=None)
    for phase in (Phase.ARMING, Phase.TAKEOFF, Phase.TRACK):
        flight.phases.enter(phase)
    return flight, clock


def fly_frames(flight: Flight, clock: FakeClock, times: np.ndarray, offset=(0.0, 0.0, 0.0),
               seed: int = 0) -> list[bool]:
    """Frames of the circle (0.5 mm noise, 20 ms latency) at ``times``, each taken and followed
    by the loop's checks, as the flight loop does; whether each was fused."""
    rng = np.random.default_rng(seed)
    fused = []
    for t in times:
        if flight.response.failsafes:
            break
        clock.t = t + 0.02
        p = circle(t) + np.asarray(offset) + rng.normal(0, 5e-4, 3)
        fused.append(flight.intake.take(PoseFrame(t, clock.t, p, R, np.array(Q))))
        asyncio.run(flight.response.check(clock.t))
    return fused


def _rejected_events(tmp_path) -> list[dict]:
    flight_events = [json.loads(line) for line in (tmp_path / "events.jsonl").open()]
    return [e for e in flight_events if e["event"] == "rejected"]


def test_the_flight_fuses_a_noisy_flight_with_a_short_dropout(tmp_path) -> None:
    flight, clock = flight_in_track(tmp_path)
    times = np.concatenate([np.arange(0, 300) * 0.01, 3.3 + np.arange(0, 200) * 0.01])
    assert all(fly_frames(flight, clock, times))
    assert flight.response.failsafes == [] and flight.intake.rejected(_Mocap.stats.rejected) == {}


def test_a_10_cm_step_is_rejected_and_held_it_is_the_disagreement_failsafe(tmp_path) -> None:
    flight, clock = flight_in_track(tmp_path)
    assert all(fly_frames(flight, clock, np.arange(0, 300) * 0.01))
    estimate = flight.intake.kf.position.copy()
    fused = fly_frames(flight, clock, 3.0 + np.arange(0, 100) * 0.01, offset=(0.1, 0, 0))
    assert not any(fused)
    # the last fused: unmoved
    assert np.linalg.norm(flight.intake.frame.position - estimate) < 0.015
    # every frame rejected for longer than flight.mocap_timeout_s (of capture time) while frames
    # kept arriving
    assert [f.kind for f in flight.response.failsafes] == ["mocap_disagreement"]
    assert flight.conn.commander.modes == ["AUTO.LAND"]
    age = clock.t - flight.intake.frame.t_capture
    assert flight.cfg.flight.mocap_timeout_s < age <= flight.cfg.flight.mocap_timeout_s + 0.011
    assert {e["reason"] for e in _rejected_events(tmp_path)} == {"prediction_mismatch"}
    assert flight.intake.rejected(_Mocap.stats.rejected) == {"prediction_mismatch": len(fused)}


def test_frames_that_stop_are_still_the_timeout_failsafe(tmp_path) -> None:
    flight, clock = flight_in_track(tmp_path)
    assert all(fly_frames(flight, clock, np.arange(0, 100) * 0.01))
    clock.t += 0.51
    asyncio.run(flight.response.check(clock.t))
    assert [f.kind for f in flight.response.failsafes] == ["mocap_timeout"]


def test_a_new_anchoring_of_the_source_starts_the_filter_afresh(tmp_path) -> None:
    flight, clock = flight_in_track(tmp_path)
    assert all(fly_frames(flight, clock, np.arange(0, 100) * 0.01))
    moved = PoseFrame(0.5, 1.1, np.array([3.0, 0.0, -1.0]), R, np.array(Q), anchor=1)
    assert flight.intake.take(moved)
    np.testing.assert_allclose(flight.intake.kf.position, moved.position)
    assert flight.intake.kf.t == 0.5
