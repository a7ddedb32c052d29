"""The SITL vehicle's battery (gcs_hybrid.sim.battery, ``plant.battery``): a 1S LiPo's voltage
under load, drawn down by the motors' thrust; the vehicle reports it in SYS_STATUS, the ground
station's telemetry reads it as ``battery_v``, and below ``flight.min_battery_v`` for
LOW_BATTERY_S in flight the ground station lands (``low_battery``): pure, then one real flight."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as hst
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import BatteryConfig, ConfigError, config_from_dict
from gcs_hybrid.flight.ending import EXIT_FAILSAFE
from gcs_hybrid.flight.failsafes import LOW_BATTERY_S, BatteryWatch
from gcs_hybrid.mavlink.vehicle_state import UNKNOWN_VOLTAGE, VehicleTelemetry
from gcs_hybrid.review.tlog import read_tlog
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
from tests.test_ground_station_sitl import _events, _phases
from tests.test_ground_station_units import _from_vehicle, _Wire
from tests.test_link_chaos import (
    GS_LANDING_DRIFT_M,
    TOUCHDOWN_SPEED_M_S,
    _assert_on_the_floor_disarmed_and_readable,
    _fly,
    _gs_landing_drift,
    _hover_error,
    _phase_t,
    _touchdown_speed,
)

CFG = BatteryConfig()
HOVER_N = 0.08 * 9.81


@given(charge=hst.floats(-0.5, 1.5))
def test_the_rest_voltage_is_the_tables_linear_interpolation(charge):
    assert open_circuit_voltage(charge) == pytest.approx(np.interp(charge, OCV_CHARGE, OCV_V),
                                                         rel=1e-12)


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
    assert wire.handlers["SYS_STATUS"](_from_vehicle(status(0, -1))) is None  # no monitor
    assert (seen.state.battery_v, seen.state.battery_remaining) == (None, None)


def test_the_battery_is_low_from_its_first_low_report_until_one_at_or_above_the_limit():
    watch = BatteryWatch(3.3)
    assert watch.low_for(0.5, None, None) == 0.0  # nothing reported yet
    assert watch.low_for(1.0, 3.35, 1.0) == 0.0
    assert watch.low_for(2.02, 3.29, 2.0) == pytest.approx(0.02)
    assert watch.low_for(3.5, 3.25, 3.0) == pytest.approx(1.5)
    assert watch.low_for(4.0, 3.25, 3.0) == pytest.approx(LOW_BATTERY_S)
    assert watch.low_for(4.1, 3.3, 4.0) == 0.0  # at the limit is not below it
    assert watch.low_for(5.1, 3.1, 5.0) == pytest.approx(0.1)  # a new run
    assert watch.low_for(6.1, None, 6.0) == 0.0  # a report without a voltage ends it


@given(volts=hst.lists(hst.sampled_from([3.1, 3.29, 3.3, 3.4, None]), min_size=1, max_size=12),
       phase_s=hst.floats(0.0, 0.99))
def test_the_low_time_is_the_age_of_the_trailing_run_of_low_reports(volts, phase_s):
    """1 Hz reports (report k at k s), checked every 0.1 s from ``phase_s`` on: the low time is
    the time since the first report of the run of low ones that ends with the latest."""
    watch = BatteryWatch(3.3)
    for step in range(10 * len(volts)):
        now = phase_s + 0.1 * step
        k = min(int(now), len(volts) - 1)
        got = watch.low_for(now, volts[k], float(k))
        low = [v is not None and v < 3.3 for v in volts[:k + 1]]
        start = k
        while start >= 0 and low[start]:
            start -= 1
        assert got == pytest.approx(now - (start + 1) if low[k] else 0.0)


#: A battery that runs low a few seconds into the hover: 150 mAh, 6.5 % charged at power-on.
#: At 1.9 A in hover it falls 0.35 %/s and crosses 3.3 V (4.8 %) a few seconds into the hover
#: (the first report below it: measured 3.7-3.8 s), long before its planned end (10 s); the
#: landing leaves 3 % (measured).
LOW_BATTERY = {"plant.battery.capacity_mah": 150.0, "plant.battery.charge": 0.065,
               "flight.duration_s": 10.0}
#: From the first SYS_STATUS below the limit (sent) to the failsafe [s]: LOW_BATTERY_S plus the
#: report's way to the ground station and a loop period (20 ms) at most; measured 2-6 ms.
FAILSAFE_LATE_S = 0.1
#: The resolution of that measurement [s]: the vehicle's tlog is mapped to run time through
#: time_boot_ms fields (whole milliseconds); in simulated time the failsafe follows the report by
#: LOW_BATTERY_S exactly, which the mapping reads to within this.
MAPPING_RESOLUTION_S = 1e-3
#: Largest tracking error over the hover [m]: measured 1.4-3.6 cm in 7 flights; about twice.
HOVER_ERR_M = 0.08


def _vehicle_tlog_in_run_time(run: Path) -> dict[str, tuple[np.ndarray, dict]]:
    """The vehicle's tlog, per message type its times [s of the ground station's run time] and
    fields. The vehicle stamps its tlog (ATTITUDE's time_boot_ms maps the stamps to vehicle
    time); the ground station's setpoints in it carry its run time (their time_boot_ms): the
    vehicle's time minus the run time is their least difference, the least latency's (< 1 ms
    on loopback)."""
    tlog = read_tlog(run / "plant" / "link.tlog").messages
    att, sp = tlog["ATTITUDE"], tlog["SET_ATTITUDE_TARGET"]
    stamp_to_vehicle = float(np.median(att.fields["time_boot_ms"] * 1e-3 - att.t))
    offset = float(np.min(sp.t + stamp_to_vehicle - sp.fields["time_boot_ms"] * 1e-3))
    return {name: (m.t + stamp_to_vehicle - offset, m.fields) for name, m in tlog.items()}


def test_a_battery_running_low_in_the_hover_lands_the_vehicle_under_control(tmp_path):
    """The SITL vehicle's battery crosses flight.min_battery_v (3.3 V) in the hover by its own
    discharge (no report below it before the hover); LOW_BATTERY_S after its first report below
    the ground station's controlled landing begins, and ends on the floor, disarmed, named. The
    pre-flight battery row refuses so low a battery (its rest voltage is under min_battery_v +
    battery_sag_v): flown with --force, as a user would to test this failsafe."""
    run = tmp_path / "low_battery"
    summary, out, _ = _fly(run, force=True, **LOW_BATTERY)  # the battery row refuses it
    assert summary["overridden"] == ["battery"], out
    fs = [e for e in _events(run) if e["event"] == "failsafe"]
    assert [(f["kind"], f["action"]) for f in fs] == [("low_battery", "controlled landing")], out
    assert summary["ending"] == {"exit_status": EXIT_FAILSAFE, "text": (
        "flight ended by failsafe low_battery (controlled landing), disarmed")}
    assert _phases(run) == ["preflight", "arming", "takeoff", "track", "land", "touchdown",
                            "disarmed"], out
    t_report, fields = _vehicle_tlog_in_run_time(run)["SYS_STATUS"]
    volts = fields["voltage_battery"] * 1e-3
    low = np.flatnonzero(volts < 3.3)[0]
    first_low = float(t_report[low])
    track, land = _phase_t(run, "track"), _phase_t(run, "land")
    late = fs[0]["t"] - first_low
    state = _assert_on_the_floor_disarmed_and_readable(run)
    err, drift, speed = _hover_error(run), _gs_landing_drift(run), _touchdown_speed(state)
    print(f"{run.name}: first report below 3.3 V {first_low - track:.2f} s into the hover, "
          f"failsafe {late:.3f} s after it, landing {land - fs[0]['t']:.3f} s after that; "
          f"{volts.min():.3f} V at the lowest, {fields['battery_remaining'][-1]:.0f} % left; "
          f"hover error max {100 * err:.1f} cm, landing drift {100 * drift:.1f} cm, "
          f"touchdown {speed:.2f} m/s")
    assert np.all(volts[t_report < track] >= 3.3)  # the takeoff did not sag it below
    # In the hover, early enough to land before its planned end; at the charge of the model's
    # 3.3 V in hover (4.8 %) less at most a report period's 0.35 %.
    assert 1.0 <= first_low - track <= LOW_BATTERY["flight.duration_s"] - LOW_BATTERY_S - 1.0
    assert fields["battery_remaining"][low] in (4, 5)
    assert LOW_BATTERY_S - MAPPING_RESOLUTION_S <= late <= LOW_BATTERY_S + FAILSAFE_LATE_S
    assert 0.0 <= land - fs[0]["t"] < 0.05
    assert err < HOVER_ERR_M
    assert fields["battery_remaining"][-1] >= 1  # landed with charge left
    assert drift < GS_LANDING_DRIFT_M and speed < TOUCHDOWN_SPEED_M_S
