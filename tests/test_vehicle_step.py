"""The SITL vehicle's cheap physics step: the plant integrated only when read
(sitl_plant.vehicle_physics) flies, sends, captures and logs as the plant stepped at every step.
"""

from __future__ import annotations

import csv
import io
from dataclasses import replace

import numpy as np
import pytest

from gcs_hybrid.config import BatteryConfig, MocapConfig, PlantConfig, VehicleConfig
from gcs_hybrid.sim.battery import battery_at, discharge, discharge_steps
from gcs_hybrid.sim.dynamics import RateCommand, RatePlant
from sitl_plant.commands import MOTORS_OFF
from sitl_plant.mocap_stream import MocapStream
from sitl_plant.telemetry import StreamSchedule
from sitl_plant.vehicle_physics import TOUCH_HEIGHT_M, ContactBounds, touching
from tests.vehicle_flight import FlightRecord, fly, scripted_vehicle

#: Its module-scoped fixtures are computed once: the whole module on one worker.
pytestmark = pytest.mark.xdist_group("test_vehicle_step")

VEHICLE = VehicleConfig()
HOVER_N = VEHICLE.mass_kg * VEHICLE.gravity_m_s2


#: A steady wind and a disturbance step between two physics steps, for the second pair.
WINDY = {"plant.wind.velocity_m_s": [0.5, -0.3, 0.0],
         "plant.disturbance_steps": [{"t_s": 5.0005, "accel_m_s2": [0.2, 0.0, 0.05]}]}


def _flight(tmp_path, name: str, defer: bool, settings=None) -> FlightRecord:
    vehicle, link, mocap = scripted_vehicle(tmp_path / name, settings)
    vehicle.physics.defer = defer
    return fly(vehicle, link, mocap)


def _rows(text: str) -> list[list[str]]:
    return list(csv.reader(io.StringIO(text)))


@pytest.fixture(scope="module", params=["calm", "windy"])
def flights(request, tmp_path_factory) -> tuple[FlightRecord, FlightRecord]:
    """The scripted flight with the plant stepped at every step (as before the look-ahead) and
    integrated ahead; in calm air, and in a steady wind with a disturbance step."""
    tmp = tmp_path_factory.mktemp(request.param)
    settings = WINDY if request.param == "windy" else None
    return (_flight(tmp, "stepped", False, settings), _flight(tmp, "deferred", True, settings))


def test_the_scripted_flight_takes_off_flies_offboard_loses_it_lands_and_disarms(flights):
    stepped, _ = flights
    z = np.array([float(r[3]) for r in _rows(stepped.state_csv)[1:]])  # NED p_z
    assert z.min() < -0.5 and z[-1] == 0.0
    assert stepped.offboard_losses == [10.001]
    assert stepped.landed_changes[0][1] is False and stepped.landed_changes[-1][1] is True
    assert stepped.disarmed_at == stepped.landed_changes[-1][0]


def test_the_deferred_plant_sends_the_same_messages_at_the_same_steps(flights):
    stepped, deferred = flights
    assert deferred.link == stepped.link
    assert deferred.mocap == stepped.mocap


def test_the_deferred_plant_has_the_same_events_at_the_same_steps(flights):
    stepped, deferred = flights
    assert deferred.offboard_losses == stepped.offboard_losses
    assert deferred.landed_changes == stepped.landed_changes
    assert deferred.disarmed_at == stepped.disarmed_at


def test_the_deferred_plant_logs_the_same_state_rows_to_round_off(flights):
    stepped, deferred = flights
    rows_a, rows_b = _rows(stepped.state_csv), _rows(deferred.state_csv)
    assert rows_a[0] == rows_b[0] and len(rows_a) == len(rows_b) > 1000
    for a, b in zip(rows_a[1:], rows_b[1:], strict=True):
        assert np.allclose(np.array(a, dtype=float), np.array(b, dtype=float), rtol=0.0,
                           atol=1e-9), (a, b)
    assert np.abs(deferred.final_p - stepped.final_p).max() <= 1e-9


def test_a_held_command_s_thrust_path_is_what_stepping_the_plant_leaves():
    plant = RatePlant(VEHICLE, PlantConfig(initial_position_m=(0.0, 0.0, -1.0)))
    cmd = RateCommand(1.1, np.array([0.2, 0.0, -0.1]))
    path = plant.thrust_path(cmd, 40)
    stepped = [plant.advance(k * 1e-3, cmd).thrust_N for k in range(1, 41)]
    assert path == pytest.approx(stepped, rel=1e-13)
    assert RatePlant(VEHICLE, PlantConfig(lag=False)).thrust_path(cmd, 2) == [1.1, 1.1]


def test_the_battery_discharged_over_many_steps_at_once_equals_step_by_step():
    cfg = BatteryConfig(charge=0.2)
    currents = [1.0 + 0.1 * k for k in range(25)]
    start = battery_at(cfg, 1.0, 0.2, 2.0)
    b = start
    for k, i in enumerate(currents, 1):
        b = discharge(cfg, b, 1.0 + k * 1e-3, i)
    at_once = discharge_steps(cfg, start, 1.0 + 25e-3, currents)
    assert at_once.t == pytest.approx(b.t) and at_once.current_a == b.current_a
    assert at_once.charge == pytest.approx(b.charge, abs=1e-15)
    assert at_once.voltage_v == pytest.approx(b.voltage_v, abs=1e-14)


@pytest.mark.parametrize("z0, vz0", [(-1.0, 0.0), (-0.2, 2.0), (-0.05, -1.0), (-0.0051, 0.0)])
def test_the_vehicle_stays_above_the_touching_height_for_as_long_as_the_bound_says(z0, vz0):
    """Flown upside down at full thrust (the fastest way down), it reaches the height at which
    :func:`touching` may hold only after the bound's time."""
    plant = RatePlant(VEHICLE, PlantConfig(initial_position_m=(0.0, 0.0, z0),
                                           initial_velocity_m_s=(0.0, 0.0, vz0),
                                           initial_roll_deg=180.0))
    cmd = RateCommand(VEHICLE.max_thrust_N, np.zeros(3))
    start = replace(plant.state, thrust_N=VEHICLE.max_thrust_N)
    free_s = ContactBounds(VEHICLE, PlantConfig(), (0.0, 0.0, 0.0)).free_for(start, cmd)
    states = [plant.advance(k * 1e-3, cmd) for k in range(1, 801)]
    low = next(s.t for s in states if s.p[2] >= -TOUCH_HEIGHT_M)
    assert free_s < low
    assert free_s > 0.0 or z0 > -0.006


def test_a_vehicle_resting_under_less_than_its_weight_stays_resting():
    bounds = ContactBounds(VEHICLE, PlantConfig(), (0.0, 0.0, 0.0))
    plant = RatePlant(VEHICLE, PlantConfig(initial_position_m=(0.0, 0.0, 0.0)))
    light = RateCommand(0.99 * HOVER_N, np.array([0.3, -0.2, 0.5]))
    assert bounds.stays_resting(plant.state, light)
    assert all(touching(plant.advance(k * 1e-3, light)) for k in range(1, 2001))
    assert not bounds.stays_resting(plant.state, RateCommand(1.01 * HOVER_N, np.zeros(3)))
    assert bounds.stays_resting(plant.state, MOTORS_OFF)
    windy = ContactBounds(VEHICLE, PlantConfig(), (0.0, 0.0, -0.2))  # the wind lifts a little
    assert not windy.stays_resting(plant.state, light)


def test_the_mocap_stream_is_busy_exactly_at_the_steps_it_captures_or_releases():
    cfg = MocapConfig(rate_hz=100.0, latency_s=0.0205, position_noise_m=0.0,
                      attitude_noise_deg=0.0)
    stream = MocapStream(cfg)
    plant = RatePlant(VEHICLE, PlantConfig())
    for k in range(1, 200):
        state = plant.advance(k * 1e-3, RateCommand(HOVER_N, np.zeros(3)))
        pending = len(stream._pending)
        busy = stream.busy(state.t)
        stream.on_step(state)
        captured = len(stream._pending) > pending
        assert busy == (captured or bool(stream.due(state.t)))


def test_the_stream_schedule_s_next_due_time_is_its_earliest_stream():
    schedule = StreamSchedule({"A": 50.0, "B": 30.0, "C": 0.0}, 0.0)
    due_at = []
    for k in range(0, 200):
        t = k * 1e-3
        early = t < schedule.next_due
        names = schedule.due(t)
        assert not (early and names)
        due_at += [(k, n) for n in names]
    assert [k for k, n in due_at if n == "B"][:3] == [0, 34, 67]
    schedule.set_rate("C", 1000.0, 0.15)  # before A's and B's next
    assert schedule.next_due == 0.15 and schedule.due(0.15) == ["C"]


def test_a_stream_whose_period_is_a_whole_number_of_steps_goes_out_on_them_for_a_long_flight():
    # 50 Hz and 10 Hz on the 1 kHz physics grid (t = k / 1000, as the vehicle steps): every 20th
    # and 100th step for 100 s, never one step late (summed periods drift past the grid).
    schedule = StreamSchedule({"A": 50.0, "T": 10.0, "B": 30.0}, 0.0)
    due_at: dict[str, list[int]] = {"A": [], "T": [], "B": []}
    for k in range(100_001):
        for name in schedule.due(k / 1000.0):
            due_at[name].append(k)
    assert due_at["A"] == list(range(0, 100_001, 20))
    assert due_at["T"] == list(range(0, 100_001, 100))
    # 30 Hz: the first step at or after each n / 30 s.
    assert due_at["B"] == [-(-1000 * n // 30) for n in range(3001)]
