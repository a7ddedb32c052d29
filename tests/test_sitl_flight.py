"""A pymavlink ground station flies the real-time vehicle over real UDP sockets: OFFBOARD is
refused before a setpoint stream, accepted after one; a hover holds altitude; body-rate steps
follow the identified first-order response (1.5 Hz pole) and the rate limits; losing the
setpoint stream lands and disarms the vehicle; its tlog and state CSV are readable.

One flight (a module fixture, ~17 s) is recorded; each test checks one part of it.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from tests.sitl_support import (
    LOOPBACK,
    PX4_AUTO_LAND,
    PX4_OFFBOARD,
    VEHICLE,
    AltitudeHold,
    GroundStation,
    PlantProcess,
    Streamer,
    custom_mode,
    is_armed,
    plant_process,
)

#: Real-time flights run one at a time, on one worker (see pyproject.toml, [tool.pytest]).
pytestmark = pytest.mark.xdist_group("realtime")

HOVER_Z_M = -0.5
HOLD_S = 5.0
LAM = VEHICLE.lag_rad_s
MAX_RATE = VEHICLE.max_rate_rad_s
#: (axis, commanded rate [rad/s], duration [s]) of the rate steps flown after the hold.
RATE_STEPS = ((2, 1.0, 0.5), (2, -8.0, 0.6), (2, 0.0, 0.5), (0, 0.6, 0.25), (0, -0.6, 0.25),
              (0, 0.0, 0.4))


@dataclass
class Flight:
    """What the ground station saw and did."""

    gcs: GroundStation
    plant: PlantProcess
    early_offboard: tuple[int, list[str]]
    offboard: tuple[int, list[str]]
    hold_window: tuple[float, float]
    steps: list[tuple[float, int, float]] = field(default_factory=list)
    stop_time: float = 0.0
    landed_and_disarmed: float | None = None


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Flight:
    log_dir = tmp_path_factory.mktemp("sitl-flight")
    gcs = GroundStation()
    try:
        with plant_process(log_dir, f"udpout:{LOOPBACK}:{gcs.port}") as plant:
            record = _fly(gcs, plant)
        return record
    finally:
        gcs.close()


def _fly(gcs: GroundStation, plant: PlantProcess) -> Flight:
    gcs.wait_heartbeat()
    gcs.sync_clock()
    assert gcs.set_rate(mavlink.MAVLINK_MSG_ID_ATTITUDE, 200.0) == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.set_rate(mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 50.0) == 0
    early = gcs.set_mode(PX4_OFFBOARD)
    hold = AltitudeHold(gcs)
    stream = Streamer(gcs, lambda: (hold.rates, hold.thrust()))
    assert gcs.arm(tick=stream.tick) == mavlink.MAV_RESULT_ACCEPTED
    stream.run_for(1.2)
    offboard = gcs.set_mode(PX4_OFFBOARD, tick=stream.tick)
    # Climb along a smooth ramp to HOVER_Z_M, settle, hold.
    start = time.monotonic()
    ramp_s = 2.0

    def climb() -> None:
        s = min((time.monotonic() - start) / ramp_s, 1.0)
        hold.z_ref = HOVER_Z_M * s * s * (3.0 - 2.0 * s)
        stream.tick()

    end = start + ramp_s + 1.5
    while time.monotonic() < end:
        gcs.pump(0.005)
        climb()
    hold_start = time.monotonic()
    stream.run_for(HOLD_S)
    record = Flight(gcs, plant, early, offboard, (hold_start, time.monotonic()))
    for axis, rate, duration in RATE_STEPS:
        rates = [0.0, 0.0, 0.0]
        rates[axis] = rate
        hold.rates = tuple(rates)
        stream.next = time.monotonic()
        stream.tick()
        record.steps.append((stream.sent[-1][0], axis, rate))
        stream.run_for(duration)
    hold.rates = (0.0, 0.0, 0.0)
    stream.run_for(0.5)
    record.stop_time = time.monotonic()
    disarmed = gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT" and not is_armed(m), 8.0)
    record.landed_and_disarmed = None if disarmed is None else time.monotonic()
    gcs.pump(0.3)
    return record


def test_offboard_before_any_setpoint_stream_is_denied_with_a_statustext(flight: Flight) -> None:
    result, texts = flight.early_offboard
    assert result == mavlink.MAV_RESULT_DENIED
    assert any("Offboard" in t and "not possible" in t for t in texts), texts


def test_offboard_is_accepted_after_a_second_of_setpoints(flight: Flight) -> None:
    assert flight.offboard[0] == mavlink.MAV_RESULT_ACCEPTED
    modes = [custom_mode(m) for t, m in flight.gcs.messages("HEARTBEAT")
             if flight.hold_window[0] <= t <= flight.hold_window[1]]
    assert modes and all(mode == (PX4_OFFBOARD, 0) for mode in modes)


def test_hover_holds_altitude_within_5_cm_for_5_s(flight: Flight) -> None:
    t0, t1 = flight.hold_window
    z = np.array([m.z for t, m in flight.gcs.messages("LOCAL_POSITION_NED") if t0 <= t <= t1])
    assert t1 - t0 >= HOLD_S and len(z) > 100 * HOLD_S * 0.3
    assert np.max(np.abs(z - HOVER_Z_M)) < 0.05, (z.min(), z.max())


def _rate_samples(flight: Flight, axis: int, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
    """(vehicle time [s], body rate [rad/s]) from ATTITUDE in the vehicle-time window."""
    field_name = ("rollspeed", "pitchspeed", "yawspeed")[axis]
    rows = [(m.time_boot_ms * 1e-3, getattr(m, field_name)) for _, m in
            flight.gcs.messages("ATTITUDE")]
    t = np.array([r[0] for r in rows])
    x = np.array([r[1] for r in rows])
    keep = (t >= t0) & (t < t1)
    return t[keep], x[keep]


def test_body_rate_steps_follow_the_first_order_model_and_the_limits(flight: Flight) -> None:
    """Each step: w(t) = c + (w0 - c) exp(-lam (t - ts)), c the command clipped to the limit,
    ts the vehicle time the setpoint arrived (TIMESYNC), lam = 2 pi 1.5 Hz."""
    gcs = flight.gcs
    bounds = [gcs.vehicle_time(s[0]) for s in flight.steps] + [
        gcs.vehicle_time(flight.steps[-1][0]) + RATE_STEPS[-1][2]]
    previous = {0: 0.0, 1: 0.0, 2: 0.0}
    for (_, axis, rate), ts, t_next in zip(flight.steps, bounds, bounds[1:], strict=False):
        c = float(np.clip(rate, -MAX_RATE[axis], MAX_RATE[axis]))
        t, x = _rate_samples(flight, axis, ts + 0.003, t_next)
        w0 = previous[axis]
        model = c + (w0 - c) * np.exp(-LAM * (t - ts))
        tol = 0.03 * abs(c - w0) + 0.03
        assert np.max(np.abs(x - model)) < tol, (axis, rate, np.max(np.abs(x - model)))
        previous[axis] = float(c + (w0 - c) * math.exp(-LAM * (t_next - ts)))
        # The pole itself: log-linear fit of the approach to c.
        gap = (x - c) / (w0 - c)
        use = gap > 0.1
        if abs(c - w0) > 0.5 and use.sum() > 20:
            slope = np.polyfit(t[use] - ts, np.log(gap[use]), 1)[0]
            assert -slope == pytest.approx(LAM, rel=0.05)
    saturated = [s for s in flight.steps if abs(s[2]) > MAX_RATE[s[1]]]
    assert saturated, "the steps include one beyond the rate limit"


def test_stopping_the_setpoints_lands_and_disarms(flight: Flight) -> None:
    gcs = flight.gcs
    assert flight.landed_and_disarmed is not None, "not disarmed within 8 s of the last setpoint"
    after = [(t, m) for t, m in gcs.messages("HEARTBEAT") if t > flight.stop_time]
    land_t = next(t for t, m in after if custom_mode(m) == PX4_AUTO_LAND)
    assert land_t - flight.stop_time == pytest.approx(1.0, abs=1.1)  # COM_OF_LOSS_T, 1 Hz HB
    texts = [m.text for t, m in gcs.messages("STATUSTEXT") if t > flight.stop_time]
    assert any("no offboard" in s for s in texts) and any("disarmed" in s for s in texts)
    last = gcs.latest["LOCAL_POSITION_NED"]
    assert last.z == pytest.approx(0.0, abs=0.01) and abs(last.vz) < 0.05
    states = [m.landed_state for t, m in gcs.messages("EXTENDED_SYS_STATE")
              if t > flight.stop_time]
    assert mavlink.MAV_LANDED_STATE_LANDING in states
    assert states[-1] == mavlink.MAV_LANDED_STATE_ON_GROUND
    descent = [m.vz for t, m in gcs.messages("LOCAL_POSITION_NED")
               if land_t + 1.0 < t < flight.landed_and_disarmed - 0.7]
    assert descent and np.median(descent) == pytest.approx(0.5, abs=0.1)


def test_mavlogdump_reads_the_tlog(flight: Flight) -> None:
    tlog = Path(flight.plant.log_dir) / "link.tlog"
    dump = Path(sys.executable).parent / "mavlogdump.py"
    out = subprocess.run([sys.executable, str(dump), "--types",
                          "HEARTBEAT,SET_ATTITUDE_TARGET,COMMAND_ACK", str(tlog)],
                         capture_output=True, text=True, timeout=60, check=True).stdout
    for name in ("HEARTBEAT", "SET_ATTITUDE_TARGET", "COMMAND_ACK"):
        assert name in out


def test_the_state_csv_and_counts_are_written(flight: Flight) -> None:
    log_dir = Path(flight.plant.log_dir)
    table = np.genfromtxt(log_dir / "state.csv", delimiter=",", names=True)
    assert len(table) > 100 * 15 and np.all(np.isfinite(table["z_m"]))
    assert table["z_m"].min() == pytest.approx(HOVER_Z_M, abs=0.15)
    counts = flight.plant.counts
    assert counts["input"]["datagrams_rejected"] == 0, counts["input"]
    assert counts["input"]["messages_accepted"] > 500
