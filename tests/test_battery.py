"""The SITL vehicle's battery (gcs_hybrid.sim.battery, ``plant.battery``): a 1S LiPo's voltage
under load, drawn down by the motors' thrust; the vehicle reports it in SYS_STATUS and the
ground station's telemetry reads it as ``battery_v``."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as hst
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import BatteryConfig, ConfigError, config_from_dict
from gcs_hybrid.mavlink.vehicle_state import UNKNOWN_VOLTAGE, VehicleTelemetry
from gcs_hybrid.sim.battery import (
    COULOMB_PER_MAH,
    OCV_CHARGE,
    OCV_V,
    battery_at,
    current_draw,
    discharge,
    open_circuit_voltage,
)
from gcs_hybrid.sim.dynamics import RateCommand
from sitl_plant.commands import MOTORS_OFF
from sitl_plant.px4_state import Px4State
from sitl_plant.telemetry import Snapshot, StreamEncoder
from sitl_plant.vehicle_physics import VehiclePhysics
from tests.test_ground_station_units import _from_vehicle, _Wire

CFG = BatteryConfig()
HOVER_N = 0.08 * 9.81


def test_a_full_cell_rests_at_4_2_v_and_an_empty_one_at_3_0_v():
    assert open_circuit_voltage(1.0) == 4.2 and open_circuit_voltage(0.0) == 3.0
    assert open_circuit_voltage(1.5) == 4.2 and open_circuit_voltage(-0.1) == 3.0
    assert all(a < b for a, b in zip(OCV_V, OCV_V[1:], strict=False))
    assert OCV_CHARGE[0] == 0.0 and OCV_CHARGE[-1] == 1.0


def test_the_mqx_draws_a_few_amps_in_hover_and_its_voltage_sags_by_i_r():
    """The defaults' figures, as the model's docstring states them."""
    hover = current_draw(CFG, HOVER_N, HOVER_N)
    assert hover == pytest.approx(CFG.idle_current_a + CFG.hover_current_a) == 1.9
    assert current_draw(CFG, 0.0, HOVER_N) == CFG.idle_current_a
    assert current_draw(CFG, 1.37, HOVER_N) == pytest.approx(4.25, abs=0.01)
    full = battery_at(CFG, 0.0, 1.0, hover)
    assert full.voltage_v == pytest.approx(4.2 - 1.9 * CFG.internal_resistance_ohm)
    assert full.voltage_v == pytest.approx(3.915)
    assert battery_at(CFG, 0.0, 0.048, hover).voltage_v == pytest.approx(3.3, abs=0.01)


def test_a_constant_current_draws_the_charge_down_by_i_t_over_the_capacity():
    """1.9 A for 60 s out of 200 mAh (720 C): 114 C, 15.8 % of the charge."""
    start = battery_at(CFG, 0.0, 1.0, 1.9)
    end = discharge(CFG, start, 60.0, 1.9)
    assert end.t == 60.0
    assert end.charge == pytest.approx(1.0 - 1.9 * 60.0 / (200 * COULOMB_PER_MAH), rel=1e-12)
    assert end.voltage_v == pytest.approx(open_circuit_voltage(end.charge) - 1.9 * 0.15)


def test_the_charge_stops_at_empty_and_time_goes_forward_only():
    start = battery_at(CFG, 0.0, 0.01, 4.0)
    empty = discharge(CFG, start, 3600.0, 4.0)
    assert empty.charge == 0.0 and empty.voltage_v == pytest.approx(3.0 - 4.0 * 0.15)
    with pytest.raises(ValueError, match="earlier than the battery's time"):
        discharge(CFG, empty, 10.0, 4.0)


@given(charge=hst.floats(0.0, 1.0), thrusts=hst.lists(hst.floats(0.0, 1.37), min_size=1,
                                                       max_size=40),
       dt=hst.floats(1e-3, 5.0))
def test_discharge_only_lowers_the_charge_and_more_thrust_only_lowers_the_voltage(
        charge, thrusts, dt):
    """Under any thrust sequence the charge never rises and stays in [0, 1]; the rest voltage
    follows it down; at one charge, more thrust draws more current and sags the voltage more."""
    state = battery_at(CFG, 0.0, charge, current_draw(CFG, thrusts[0], HOVER_N))
    for k, thrust in enumerate(thrusts[1:], start=1):
        nxt = discharge(CFG, state, k * dt, current_draw(CFG, thrust, HOVER_N))
        assert 0.0 <= nxt.charge <= state.charge
        assert open_circuit_voltage(nxt.charge) <= open_circuit_voltage(state.charge)
        state = nxt
    low, high = sorted(thrusts[:2] if len(thrusts) > 1 else [0.0, thrusts[0]])
    i_low, i_high = current_draw(CFG, low, HOVER_N), current_draw(CFG, high, HOVER_N)
    assert CFG.idle_current_a <= i_low <= i_high
    assert battery_at(CFG, 0.0, charge, i_high).voltage_v <= battery_at(
        CFG, 0.0, charge, i_low).voltage_v


@pytest.mark.parametrize(("overrides", "message"), [
    ({"plant.battery.charge": 1.2}, "plant.battery.charge: expected a state of charge in [0, 1]"),
    ({"plant.battery.capacity_mah": 0}, "plant.battery.capacity_mah: expected a capacity > 0"),
    ({"plant.battery.internal_resistance_ohm": -0.1},
     "plant.battery.internal_resistance_ohm: expected a resistance in [0, 1] ohm"),
    ({"plant.battery.hover_current_a": -1}, "plant.battery.hover_current_a: expected a current"),
    ({"plant.battery.volts": 4}, "plant.battery.volts: unknown key"),
    ({"flight.min_battery_v": 0}, "flight.min_battery_v: expected a voltage > 0 V, got 0.0"),
])
def test_bad_battery_values_are_one_line_errors_naming_the_key(overrides, message):
    with pytest.raises(ConfigError) as err:
        config_from_dict({}, overrides)
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


def test_the_sitl_vehicle_draws_its_battery_by_the_thrust_it_makes():
    """In-process physics steps at 1 kHz: disarmed on the floor only the idle current; at the
    hover thrust (in the air) the hover current, the charge falling as I t / capacity."""
    cfg = config_from_dict({}, {"plant.start_on_floor": False, "plant.battery.charge": 0.5})
    physics = VehiclePhysics(cfg)
    assert physics.battery.charge == 0.5
    physics.command = RateCommand(HOVER_N, np.zeros(3))
    for k in range(1, 2001):
        physics.advance(k * 1e-3)
    b = physics.battery
    assert b.t == pytest.approx(2.0) and b.current_a == pytest.approx(1.9, rel=1e-6)
    assert b.charge == pytest.approx(0.5 - 1.9 * 2.0 / 720.0, rel=1e-6)
    assert b.voltage_v == pytest.approx(open_circuit_voltage(b.charge) - 1.9 * 0.15, rel=1e-9)
    physics.command = MOTORS_OFF
    for k in range(2001, 4001):  # the thrust's 1.5 Hz lag: 1e-8 of it left after 2 s
        physics.advance(k * 1e-3)
    assert physics.battery.current_a == pytest.approx(CFG.idle_current_a, abs=1e-3)


def test_the_vehicles_sys_status_carries_its_battery_to_the_ground_stations_battery_v():
    """The plant's SYS_STATUS, packed and parsed as on the wire: its voltage to the mV, its
    charge to the percent; a SYS_STATUS without a battery reads as unknown."""
    cfg = config_from_dict({}, {"plant.battery.charge": 0.3})
    physics = VehiclePhysics(cfg)
    encoder = StreamEncoder(cfg, Px4State(1.0, landed=True), 0.0, home=np.zeros(3))
    wire = _Wire()
    seen = VehicleTelemetry(wire, "px4")
    snap = Snapshot(physics.state, MOTORS_OFF, battery=physics.battery)
    msg = _from_vehicle(encoder.message("SYS_STATUS", 0.0, snap))
    assert wire.handlers["SYS_STATUS"](msg) is None
    expected_v = open_circuit_voltage(0.3) - CFG.idle_current_a * CFG.internal_resistance_ohm
    st = seen.state
    assert st.battery_v == pytest.approx(expected_v, abs=5e-4) and st.battery_t == 7.0
    assert st.battery_remaining == 0.3 and msg.current_battery == 10  # 0.1 A in cA
    msg = _from_vehicle(encoder.message("SYS_STATUS", 0.0, Snapshot(physics.state, MOTORS_OFF)))
    assert msg.voltage_battery == UNKNOWN_VOLTAGE
    assert wire.handlers["SYS_STATUS"](msg) is None
    assert (st.battery_v, st.battery_remaining) == (None, None)


def test_a_sys_status_from_another_component_or_out_of_range_is_refused():
    wire = _Wire()
    seen = VehicleTelemetry(wire, "px4")

    def status(mv: int, remaining: int):
        return mavlink.MAVLink_sys_status_message(0, 0, 0, 0, mv, -1, remaining, 0, 0, 0, 0, 0, 0)

    assert wire.handlers["SYS_STATUS"](_from_vehicle(status(3700, 50))) is None
    camera = _from_vehicle(status(3000, 10), mavlink.MAV_COMP_ID_CAMERA)
    refused = [wire.handlers["SYS_STATUS"](camera),
               wire.handlers["SYS_STATUS"](_from_vehicle(status(3000, 101)))]
    assert refused == ["other_component", "out_of_range"]
    assert (seen.state.battery_v, seen.state.battery_remaining) == (3.7, 0.5)
