"""A pymavlink ground station flies the vehicle over real UDP sockets in simulated time (in
lockstep with it: every time here is the vehicle's, exact): OFFBOARD is refused before a setpoint
stream, accepted after one; a hover holds altitude; body-rate steps follow the identified
first-order response (1.5 Hz pole) and the rate limits; SYS_STATUS reports the battery the thrust
drew down; losing the setpoint stream lands and disarms the vehicle; its tlog and state CSV are
readable.

One flight (a module fixture, ~17 s of vehicle time) is recorded; each test checks one part of
it.
"""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import BatteryConfig
from gcs_hybrid.review.tlog import read_tlog
from gcs_hybrid.sim.battery import COULOMB_PER_MAH, current_draw, open_circuit_voltage
from sitl_plant.px4_state import LANDED_HOLD_S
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

#: Its module-scoped fixtures are computed once: the whole module on one worker.
pytestmark = pytest.mark.xdist_group("test_sitl_flight")

HOVER_Z_M = -0.5
HOLD_S = 5.0
#: LOCAL_POSITION_NED rate asked for [Hz].
POSITION_HZ = 50.0
#: The vehicle's physics step [s] and the counts' rounding of its times (to the ms) [s]: the
#: offboard-loss failsafe acts COM_OF_LOSS_T (1 s) after the last setpoint sent (read by the
#: vehicle at the time it was sent), at the first step from then on, and says so at that step.
STEP_S = 0.001
ROUND_S = 0.0005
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
    last_setpoint: float = 0.0
    setpoints_sent: int = 0
    landed_and_disarmed: float | None = None


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Flight:
    log_dir = tmp_path_factory.mktemp("sitl-flight")
    gcs = GroundStation()
    try:
        with plant_process(log_dir, f"udpout:{LOOPBACK}:{gcs.port}", lockstep=gcs) as plant:
            record = _fly(gcs, plant)
        return record
    finally:
        gcs.close()


def _fly(gcs: GroundStation, plant: PlantProcess) -> Flight:
    gcs.wait_heartbeat()
    assert gcs.sync_clock() == 0.0  # in lockstep the two clocks are one
    assert gcs.set_rate(mavlink.MAVLINK_MSG_ID_ATTITUDE, 200.0) == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.set_rate(mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, POSITION_HZ) == 0
    early = gcs.set_mode(PX4_OFFBOARD)
    hold = AltitudeHold(gcs)
    stream = Streamer(gcs, lambda: (hold.rates, hold.thrust()))
    assert gcs.arm(tick=stream.tick) == mavlink.MAV_RESULT_ACCEPTED
    stream.run_for(1.2)
    offboard = gcs.set_mode(PX4_OFFBOARD, tick=stream.tick)
    # Climb along a smooth ramp to HOVER_Z_M, settle, hold.
    start = gcs.now()
    ramp_s = 2.0

    def climb() -> None:
        s = min((gcs.now() - start) / ramp_s, 1.0)
        hold.z_ref = HOVER_Z_M * s * s * (3.0 - 2.0 * s)
        stream.tick()

    end = start + ramp_s + 1.5
    while gcs.now() < end:
        gcs.pump(0.005)
        climb()
    hold_start = gcs.now()
    stream.run_for(HOLD_S)
    record = Flight(gcs, plant, early, offboard, (hold_start, gcs.now()))
    for axis, rate, duration in RATE_STEPS:
        rates = [0.0, 0.0, 0.0]
        rates[axis] = rate
        hold.rates = tuple(rates)
        stream.next = gcs.now()
        stream.tick()
        record.steps.append((stream.sent[-1][0], axis, rate))
        stream.run_for(duration)
    hold.rates = (0.0, 0.0, 0.0)
    stream.run_for(0.5)
    record.stop_time = gcs.now()
    record.last_setpoint, record.setpoints_sent = stream.sent[-1][0], len(stream.sent)
    disarmed = gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT" and not is_armed(m), 8.0)
    record.landed_and_disarmed = None if disarmed is None else gcs.now()
    # What the vehicle reports after it disarmed: the next landed state and position.
    for name in ("EXTENDED_SYS_STATE", "LOCAL_POSITION_NED"):
        gcs.wait_for(lambda m, name=name: m.get_type() == name, 5.0)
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
    """Every LOCAL_POSITION_NED the vehicle stamped inside the hold (by its own stamps)."""
    gcs = flight.gcs
    t0, t1 = (gcs.vehicle_time(t) for t in flight.hold_window)
    z = np.array([m.z for _, m in gcs.messages("LOCAL_POSITION_NED")
                  if t0 <= m.time_boot_ms * 1e-3 <= t1])
    assert t1 - t0 >= HOLD_S and len(z) >= math.floor(POSITION_HZ * (t1 - t0)), len(z)
    print(f"hover: |z - z_ref| max {1e3 * np.max(np.abs(z - HOVER_Z_M)):.1f} mm "
          f"over {len(z)} samples")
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
    ts the vehicle time the setpoint arrived (the time it was sent), lam = 2 pi 1.5 Hz."""
    gcs = flight.gcs
    bounds = [gcs.vehicle_time(s[0]) for s in flight.steps] + [
        gcs.vehicle_time(flight.steps[-1][0]) + RATE_STEPS[-1][2]]
    previous = {0: 0.0, 1: 0.0, 2: 0.0}
    worst = 0.0
    for (_, axis, rate), ts, t_next in zip(flight.steps, bounds, bounds[1:], strict=False):
        c = float(np.clip(rate, -MAX_RATE[axis], MAX_RATE[axis]))
        t, x = _rate_samples(flight, axis, ts + 0.003, t_next)
        w0 = previous[axis]
        model = c + (w0 - c) * np.exp(-LAM * (t - ts))
        tol = 0.03 * abs(c - w0) + 0.03
        worst = max(worst, np.max(np.abs(x - model)) / tol)
        assert np.max(np.abs(x - model)) < tol, (axis, rate, np.max(np.abs(x - model)))
        previous[axis] = float(c + (w0 - c) * math.exp(-LAM * (t_next - ts)))
        # The pole itself: log-linear fit of the approach to c.
        gap = (x - c) / (w0 - c)
        use = gap > 0.1
        if abs(c - w0) > 0.5 and use.sum() > 20:
            slope = np.polyfit(t[use] - ts, np.log(gap[use]), 1)[0]
            assert -slope == pytest.approx(LAM, rel=0.05)
    print(f"rate steps: worst |w - model| {worst:.2f} of its tolerance")
    saturated = [s for s in flight.steps if abs(s[2]) > MAX_RATE[s[1]]]
    assert saturated, "the steps include one beyond the rate limit"


def test_sys_status_reports_the_battery_the_thrust_drew_down(flight: Flight) -> None:
    """The default battery (full, 200 mAh, 0.15 ohm), rebuilt from the thrust in state.csv
    (100 Hz): every SYS_STATUS the vehicle sent (1 Hz, its tlog: sent at vehicle times mapped
    by ATTITUDE's time_boot_ms) carries the current of the thrust then, the charge that current
    drew down since the start, and the voltage under load OCV(charge) - I R; in the hold the
    current is the hover's 1.9 A and the voltage sags by it. What the ground station heard of
    them is what was sent."""
    bat = BatteryConfig()
    log_dir = Path(flight.plant.log_dir)
    table = np.genfromtxt(log_dir / "state.csv", delimiter=",", names=True)
    t = np.concatenate([[0.0], table["t_s"]])
    current = np.array([current_draw(bat, x, VEHICLE.mass_kg * VEHICLE.gravity_m_s2)
                        for x in np.concatenate([[0.0], table["thrust_N"]])])
    drawn_c = np.concatenate([[0.0], np.cumsum(np.diff(t) * 0.5 * (current[1:] + current[:-1]))])
    charge = 1.0 - drawn_c / (bat.capacity_mah * COULOMB_PER_MAH)
    tlog = read_tlog(log_dir / "link.tlog").messages
    att = tlog["ATTITUDE"]
    offset = float(np.median(att.fields["time_boot_ms"] * 1e-3 - att.t))
    sys_status = tlog["SYS_STATUS"]
    tv = sys_status.t + offset
    amps = sys_status.fields["current_battery"] * 1e-2
    volts = sys_status.fields["voltage_battery"] * 1e-3
    q_model = np.interp(tv, t, charge)
    ocv = np.array([open_circuit_voltage(q) for q in q_model])
    v_model = ocv - amps * bat.internal_resistance_ohm
    heard = {(m.voltage_battery, m.current_battery) for _, m in flight.gcs.messages("SYS_STATUS")}
    sent = set(zip(sys_status.fields["voltage_battery"].astype(int),
                   sys_status.fields["current_battery"].astype(int), strict=True))
    assert len(tv) >= 15 and len(heard) >= 10 and heard <= sent
    np.testing.assert_allclose(amps, np.interp(tv, t, current), atol=0.01)
    assert np.all(np.abs(sys_status.fields["battery_remaining"] - 100 * q_model) <= 0.501)
    hold = (tv >= flight.gcs.vehicle_time(flight.hold_window[0])) & (
        tv <= flight.gcs.vehicle_time(flight.hold_window[1]))
    print(f"SYS_STATUS: {len(tv)} sent, |V - model| <= {1e3 * np.abs(volts - v_model).max():.2f}"
          f" mV, |I - model| <= {np.abs(amps - np.interp(tv, t, current)).max():.4f} A; in the"
          f" hold {amps[hold].min():.2f}-{amps[hold].max():.2f} A, {volts[hold].min():.3f}-"
          f"{volts[hold].max():.3f} V; charge at the end {charge[-1]:.4f}")
    np.testing.assert_allclose(volts, v_model, atol=1e-3)  # the mV and cA rounding: 0.5 + 0.75 mV
    assert hold.sum() >= 4 and np.all((amps[hold] >= 1.8) & (amps[hold] <= 2.0))
    assert np.all((volts[hold] >= 3.87) & (volts[hold] <= 3.92))


def _first_text(flight: Flight, part: str) -> float:
    """Vehicle time [s] at which the first STATUSTEXT containing ``part`` after the setpoints
    stopped was received."""
    gcs = flight.gcs
    return next(gcs.vehicle_time(t) for t, m in gcs.messages("STATUSTEXT")
                if t > flight.stop_time and part in m.text)


def test_stopping_the_setpoints_lands_and_disarms(flight: Flight) -> None:
    """The failsafe acts COM_OF_LOSS_T = 1 s after the last setpoint arrived (to its 1 ms
    physics step) and says so at once; its 1 Hz HEARTBEAT shows AUTO.LAND
    within a period; the descent is at 0.5 m/s; touchdown disarms."""
    gcs = flight.gcs
    assert flight.landed_and_disarmed is not None, "not disarmed within 8 s of the last setpoint"
    [loss_t] = flight.plant.counts["offboard_losses_s"]  # vehicle time, to the ms
    delay = loss_t - gcs.vehicle_time(flight.last_setpoint)
    land_t = next(gcs.vehicle_time(t) for t, m in gcs.messages("HEARTBEAT")
                  if t > flight.stop_time and custom_mode(m) == PX4_AUTO_LAND)
    said_t, disarmed_t = _first_text(flight, "no offboard"), _first_text(flight, "disarmed")
    print(f"offboard loss {1e3 * delay:.2f} ms after the last setpoint; STATUSTEXT "
          f"{1e3 * (said_t - loss_t):.1f} ms, AUTO.LAND HEARTBEAT {1e3 * (land_t - loss_t):.0f} ms "
          f"after it")
    assert 1.0 - ROUND_S <= delay <= 1.0 + STEP_S + ROUND_S, delay
    assert abs(said_t - loss_t) <= ROUND_S, said_t - loss_t
    assert -ROUND_S <= land_t - loss_t <= 1.0 + ROUND_S, land_t - loss_t
    last = gcs.latest["LOCAL_POSITION_NED"]  # one sent after the disarm
    assert last.z == pytest.approx(0.0, abs=0.01) and abs(last.vz) < 0.05
    states = [m.landed_state for t, m in gcs.messages("EXTENDED_SYS_STATE")
              if t > flight.stop_time]
    assert mavlink.MAV_LANDED_STATE_LANDING in states
    assert states[-1] == mavlink.MAV_LANDED_STATE_ON_GROUND  # one sent after the disarm
    # From 1 s into the landing to 0.2 s before touchdown (the disarm less the land detector's
    # LANDED_HOLD_S).
    descent = [m.vz for _, m in gcs.messages("LOCAL_POSITION_NED")
               if loss_t + 1.0 < m.time_boot_ms * 1e-3 < disarmed_t - LANDED_HOLD_S - 0.2]
    print(f"descent: median {np.median(descent):.3f} m/s over {len(descent)} samples")
    assert len(descent) >= 10 and np.median(descent) == pytest.approx(0.5, abs=0.1)


def test_mavlogdump_reads_the_tlog(flight: Flight) -> None:
    tlog = Path(flight.plant.log_dir) / "link.tlog"
    dump = Path(sys.executable).parent / "mavlogdump.py"
    out = subprocess.run([sys.executable, str(dump), "--types",
                          "HEARTBEAT,SET_ATTITUDE_TARGET,COMMAND_ACK", str(tlog)],
                         capture_output=True, text=True, timeout=60, check=True).stdout
    for name in ("HEARTBEAT", "SET_ATTITUDE_TARGET", "COMMAND_ACK"):
        assert name in out


def test_the_state_csv_and_counts_are_written(flight: Flight) -> None:
    """A row every 10 ms (plant.state_log_hz) of the vehicle's whole run; every setpoint sent
    accepted, no datagram rejected."""
    log_dir = Path(flight.plant.log_dir)
    table = np.genfromtxt(log_dir / "state.csv", delimiter=",", names=True)
    counts = flight.plant.counts
    assert abs(len(table) - 100 * counts["vehicle_time_s"]) <= 1, (len(table), counts)
    np.testing.assert_allclose(np.diff(table["t_s"]), 0.01, atol=1e-9)
    assert np.all(np.isfinite(table["z_m"]))
    assert table["z_m"].min() == pytest.approx(HOVER_Z_M, abs=0.15)
    assert counts["input"]["datagrams_rejected"] == 0, counts["input"]
    assert counts["input"]["messages_accepted"] >= flight.setpoints_sent > 500
