"""A busy moment of the ground station is no mocap fault (issue 19): its mocap path (the source's
decoding and pose gate, the flight's intake and filter, its failsafe checks, as the flight loop
runs them) fed an honest 100 Hz stream of the paper's circle while its clock stalls, then drains
the backlog slowly, each datagram it handles costing it 0.5-9 ms.

Deterministic: the station's clock is scripted (a :class:`~gcs_hybrid.clock.Clock` whose time the
test sets, on the wall clock's terms: the kernel's arrival stamps are on the host's real time,
put on the clock by their offset), the datagrams are the bytes a mocap bridge sends, each stamped
with its arrival as the kernel would, and nothing waits on the wall clock.

- A stall of 100-450 ms, whatever the drain: no failsafe; the estimate (the filter's, predicted
  to the station's time) within 1 cm of the truth before the stall and from 0.2 s after it on.
- A stall of 1 s: the station had no pose for longer than ``flight.mocap_timeout_s``: the
  designed failsafe (``mocap_timeout``, the vehicle's LAND), its text naming the stall.
"""

from __future__ import annotations

import asyncio
import io
import json
import types
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.clock import Clock
from gcs_hybrid.clock.arrival import Datagram
from gcs_hybrid.config import load_config
from gcs_hybrid.estimation.kalman import kf_predict
from gcs_hybrid.flight.context import Connections
from gcs_hybrid.flight.flight import Flight
from gcs_hybrid.flight.phases import Phase
from gcs_hybrid.mavlink.vehicle_state import VehicleState
from gcs_hybrid.mocap.mavlink_poses import DATAGRAMS_PER_WAKEUP, MavlinkPoses
from gcs_hybrid.mocap.pipeline import MocapStats
from gcs_hybrid.reference.trajectory import reference_from_config

SCENARIO = "config/scenarios/sitl_paper.yaml"
CFG = load_config(SCENARIO)
RATE_HZ = CFG.mocap.rate_hz
LATENCY_S = CFG.mocap.latency_s
NOISE_M = CFG.mocap.position_noise_m
#: The host's real time minus the station's clock [s] (the kernel stamps arrivals on real time).
REALTIME_OFFSET_S = 1.767e9
#: The vehicle's clock (the mocap's time stamps) minus the station's [s] (TIMESYNC's mapping).
VEHICLE_OFFSET_S = 40.0
#: The stream before the stall [s], and after it.
BEFORE_S, AFTER_S = 3.0, 1.5
#: How soon after a stall the estimate must be back within ESTIMATE_M [s], and that bound [m].
RECOVERY_S, ESTIMATE_M = 0.2, 0.01
#: The flight loop's longest wait for a frame: a control period [s].
PERIOD_S = 1.0 / CFG.controller.rate_hz


REFERENCE = reference_from_config(CFG)


def truth(t: float) -> np.ndarray:
    """Where the body is at station time ``t`` [s]: on the paper's circle (eq. 57)."""
    return REFERENCE(t).p


class Bridge:
    """An honest mocap bridge: the pose captured every 1 / RATE_HZ, with the scenario's noise,
    sent LATENCY_S later as one ATT_POS_MOCAP datagram (stamped by the vehicle's clock); each
    arrives at its send time, stamped so by the kernel."""

    def __init__(self, t0: float) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=CFG.link.target_system, srcComponent=197)
        self.rng = np.random.default_rng(0)
        self.k = round(t0 * RATE_HZ)

    def next_arrival(self) -> float:
        return self.k / RATE_HZ + LATENCY_S

    def arrived(self, t: float) -> list[Datagram]:
        """The datagrams that arrived by station time ``t`` [s] and were not taken yet."""
        out = []
        while self.next_arrival() <= t:
            t_capture = self.k / RATE_HZ
            p = truth(t_capture) + self.rng.normal(0.0, NOISE_M, 3)
            msg = self.mav.att_pos_mocap_encode(round((t_capture + VEHICLE_OFFSET_S) * 1e6),
                                                [1.0, 0.0, 0.0, 0.0], *p)
            self.mav.seq = (self.mav.seq + 1) % 256
            out.append(Datagram(bytes(msg.pack(self.mav)), ("127.0.0.1", 14600),
                                self.next_arrival() + REALTIME_OFFSET_S))
            self.k += 1
        return out


class _Source:
    """The flight's view of its mocap source: the counters of the decoding under test."""

    def __init__(self, poses: MavlinkPoses, clock: Clock) -> None:
        self.poses, self.clock = poses, clock

    @property
    def stats(self) -> MocapStats:
        return self.poses.pipeline.stats(self.clock())


class _Commander:
    """The vehicle, as far as the failsafes ask it for something: a mode."""

    async def set_mode(self, mode) -> None:
        pass


class Station:
    """The ground station's mocap path on a scripted clock (from t = 10 s): the flight's parts
    with stand-ins for the vehicle, reading the bridge's datagrams as its loop does. At each
    wake-up it reads all that wait, hands them to the intake, takes them (from the takeoff on: the
    pre-flight phase only queues them) and checks its failsafes; each datagram it decodes costs
    it ``drain_s`` of its clock. It wakes for each frame, or after a control period."""

    def __init__(self, run_dir: Path, drain_s: float, phase: Phase = Phase.TRACK) -> None:
        self.t, self.drain_s, self.run_dir = 10.0, drain_s, run_dir
        self.clock = Clock(lambda: self.t, REALTIME_OFFSET_S,
                           realtime_offset=lambda: REALTIME_OFFSET_S)
        self.poses = MavlinkPoses(CFG.mocap_input, CFG.link.target_system,
                                  lambda stamp: stamp - VEHICLE_OFFSET_S)
        self.flight = Flight(CFG, run_dir, io.StringIO(), self.clock)
        self.link = types.SimpleNamespace(last_heard=None)
        telemetry = types.SimpleNamespace(state=VehicleState())
        self.flight.attach(Connections(self.link, telemetry, _Commander(), None,
                                       _Source(self.poses, self.clock)), None)
        self.flight.phases.start()
        for p in (Phase.ARMING, Phase.TAKEOFF, Phase.TRACK)[:(Phase.PREFLIGHT, Phase.ARMING,
                                                              Phase.TAKEOFF,
                                                              Phase.TRACK).index(phase)]:
            self.flight.phases.enter(p)
        self.bridge = Bridge(self.t - 0.05)  # frames waiting at the start
        #: Each wake-up's time [s] and the estimate's error then [m] (from the takeoff on).
        self.times: list[float] = []
        self.errors: list[float] = []

    def stall(self, seconds: float) -> None:
        """The process does not run for ``seconds``: its clock jumps."""
        self.t += seconds

    def wake(self) -> None:
        """One iteration of the loop: read, take, check, then wait for the next frame."""
        self.link.last_heard = self.t  # the vehicle's messages: read when the station runs
        waiting = self.bridge.arrived(self.t)
        for frame in self.poses.read(waiting, self.clock.arrivals()):
            self.flight.intake.put(frame)
        self.t += self.drain_s * (len(waiting) if 0 < len(waiting) <= DATAGRAMS_PER_WAKEUP else 1)
        if self.flight.phases.phase in (Phase.TAKEOFF, Phase.TRACK):
            self.flight.intake.take_waiting()
            asyncio.run(self.flight.response.check(self.t))
            estimate = kf_predict(self.flight.intake.kf, self.t, CFG.estimator).position
            self.times.append(self.t)
            self.errors.append(float(np.linalg.norm(estimate - truth(self.t))))
        self.t = max(self.t, min(self.bridge.next_arrival(), self.t + PERIOD_S))

    def run(self, seconds: float) -> None:
        """Wake after wake for ``seconds`` (until a failsafe)."""
        end = self.t + seconds
        while self.t < end and not self.flight.response.failsafes:
            self.wake()

    def failsafes(self) -> list[tuple[str, str, float]]:
        """The failsafes taken: (kind, text, clock time [s])."""
        self.flight.log.flush()
        events = [json.loads(line)
                  for line in (self.run_dir / "events.jsonl").read_text().splitlines()]
        return [(e["kind"], e["text"], self.flight.ctx.t_start + e["t"]) for e in events
                if e["event"] == "failsafe"]

    def error_from(self, t: float) -> float:
        """The estimate's largest error [m] from clock time ``t`` [s] on."""
        return max(e for time, e in zip(self.times, self.errors, strict=True) if time >= t)


def stalled_in_flight(run_dir: Path, stall_s: float, drain_s: float) -> Station:
    """BEFORE_S of tracking, a stall of ``stall_s``, AFTER_S of tracking."""
    station = Station(run_dir, drain_s)
    station.run(BEFORE_S)
    station.stall(stall_s)
    station.run(AFTER_S)
    return station


@pytest.mark.parametrize("drain_s", [0.5e-3, 3e-3, 9e-3])
@pytest.mark.parametrize("stall_s", [0.1, 0.3, 0.45])
def test_a_stall_of_up_to_450_ms_is_flown_through_and_the_estimate_recovers_in_200_ms(
        tmp_path, stall_s, drain_s):
    station = stalled_in_flight(tmp_path, stall_s, drain_s)
    assert station.failsafes() == []
    stall_end = 10.0 + BEFORE_S + stall_s
    before = max(e for t, e in zip(station.times, station.errors, strict=True)
                 if 11.0 < t < 10.0 + BEFORE_S)
    after = station.error_from(stall_end + RECOVERY_S)
    print(f"stall {1e3 * stall_s:.0f} ms, {1e3 * drain_s:.1f} ms a datagram: estimate "
          f"{1e3 * before:.2f} mm before, {1e3 * after:.2f} mm from {1e3 * RECOVERY_S:.0f} ms "
          f"after; {station.poses.pipeline.rejected.get('backlog', 0)} datagrams dropped")
    assert before < ESTIMATE_M and after < ESTIMATE_M


def test_a_stall_of_1_s_is_the_timeout_failsafe_naming_the_stall(tmp_path):
    station = stalled_in_flight(tmp_path, 1.0, 3e-3)
    [(kind, text, t)] = station.failsafes()
    print(f"{kind}: {text}")
    assert kind == "mocap_timeout"
    assert "the ground station stalled for 1.0" in text and "disagree" not in text
    stall_end = 10.0 + BEFORE_S + 1.0
    first_check_after = min(x for x in station.times if x > stall_end)
    assert t == pytest.approx(first_check_after, abs=1e-6)


@pytest.mark.parametrize("stall_s", [0.6, 2.9])
def test_a_stall_before_the_takeoff_is_not_the_flights(tmp_path, stall_s):
    """The issue's: the pre-flight evaluation blocking the loop 0.6-2.9 s, the arming's
    setpoint stream (link.setpoint_stream_s, its frames queued), then the takeoff, the loop's
    first wait for a frame in vain (frames lost): the stream is judged from the takeoff on (the
    pose was not old while nothing flew); no failsafe, the estimate within 1 cm 0.2 s after."""
    station = Station(tmp_path, 3e-3, Phase.PREFLIGHT)
    station.run(1.0)
    station.stall(stall_s)  # evaluate()
    station.run(0.01)
    station.flight.intake.take_waiting()  # the first frame waited for: fused with all queued
    station.flight.phases.enter(Phase.ARMING)
    station.run(CFG.link.setpoint_stream_s)
    station.flight.intake.watch()  # as Flight._arm does, then the takeoff
    station.flight.phases.enter(Phase.TAKEOFF)
    takeoff = station.t
    station.bridge.k += 4  # the frames of the loop's first wait are lost: it times out
    station.t += PERIOD_S
    station.wake()
    station.run(AFTER_S)
    assert station.failsafes() == []
    assert station.error_from(takeoff + RECOVERY_S) < ESTIMATE_M
