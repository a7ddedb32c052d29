"""The GO / NO-GO checks (gcs_hybrid.preflight), each judged on hand-made observations at the
boundaries of its limit: a check is a pure function of what the dry-run window saw and the
config, so each row's verdict is specified here without a vehicle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_hybrid.config import load_config
from gcs_hybrid.flight.flight import flight_config
from gcs_hybrid.mocap.frames import frame_conversion
from gcs_hybrid.mocap.pipeline import PoseFrame
from gcs_hybrid.preflight import flight_checks, link_checks, mocap_checks, vehicle_checks
from gcs_hybrid.preflight.evaluate import evaluate
from gcs_hybrid.preflight.observations import (
    AttitudeSample,
    HeartbeatSeen,
    LinkSeen,
    MocapSeen,
    Observations,
)
from gcs_hybrid.preflight.verdict import CheckResult, Verdict, no_go, table
from gcs_hybrid.rotations import euler_zyx_to_matrix, quat_from_rotation

CFG = flight_config(load_config("config/scenarios/sitl_paper.yaml"))
GO, NO_GO = Verdict.GO, Verdict.NO_GO
#: The SITL vehicle's HEARTBEAT: a quadrotor, PX4.
HEARTBEAT = HeartbeatSeen(type=2, autopilot=12, mode="POSCTL", armed=False, count=3)
RATE_HZ = CFG.mocap.rate_hz


def _link(**changes) -> LinkSeen:
    base = {"heartbeat": HEARTBEAT, "received": {"HEARTBEAT": 3, "ATTITUDE": 150},
            "budget_s": 3.0, "rejected": {}, "signing": False, "rtt_s": 0.001, "exchanges": 15}
    return LinkSeen(**{**base, **changes})


def _frame(t: float, position=(0.0, 1.0, 0.0), rotation=None, latency_s: float = 0.02
           ) -> PoseFrame:
    r = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    return PoseFrame(t, t + latency_s, np.asarray(position, dtype=float), r,
                     quat_from_rotation(r))


def _frames(n: int = 300, rate_hz: float = RATE_HZ, **kw) -> tuple[PoseFrame, ...]:
    return tuple(_frame(k / rate_hz, **kw) for k in range(n))


def _obs(frames=None, attitude=(), link=None, rejected=None, battery_v=4.1,
         guid_options=None) -> Observations:
    frames = _frames() if frames is None else tuple(frames)
    rejected = rejected or {}
    mocap = MocapSeen(frames, len(frames) + sum(rejected.values()), rejected)
    return Observations(link or _link(), mocap, tuple(attitude), battery_v, guid_options)


def _attitude(t: float, yaw: float = 0.0, pitch: float = 0.0, roll: float = 0.0,
              rates=(0.0, 0.0, 0.0)) -> AttitudeSample:
    return AttitudeSample(t, roll, pitch, yaw, np.array(rates))


# -- link -------------------------------------------------------------------------------------
def test_a_vehicle_not_heard_is_no_go_naming_the_url_and_system():
    row = link_checks.heartbeat_check(_link(heartbeat=None), CFG)
    assert row.verdict is NO_GO and "link.url" in row.hint and "link.target_system" in row.hint
    heard = link_checks.heartbeat_check(_link(), CFG)
    assert heard.verdict is GO and heard.measured == "QUADROTOR PX4 POSCTL, 3 heard"


def test_signing_is_go_as_configured_and_no_go_when_the_vehicle_signs_otherwise():
    assert link_checks.signing_check(_link(), CFG).verdict is GO  # off, as configured
    on = link_checks.signing_check(_link(signing=True), CFG)
    assert on.verdict is GO and "none rejected" in on.measured
    wrong = link_checks.signing_check(
        _link(signing=True, heartbeat=None, rejected={"bad_signature": 40}), CFG)
    assert wrong.verdict is NO_GO and "bad_signature 40" in wrong.measured


@given(st.floats(0.0, 1.0))
def test_the_timesync_round_trip_is_go_up_to_max_rtt_s(rtt_s):
    row = link_checks.timesync_check(_link(rtt_s=rtt_s), CFG)
    assert row.go is (rtt_s <= CFG.link.max_rtt_s)


def test_no_timesync_answer_is_no_go():
    assert link_checks.timesync_check(_link(rtt_s=None, exchanges=0), CFG).verdict is NO_GO


def test_the_link_budget_is_no_go_only_over_the_radios_capacity():
    assert link_checks.budget_check(_link(), CFG).measured.endswith("B/s down")  # UDP: no limit
    radio = CFG.replace({"link.url": "serial:/dev/ttyUSB0:57600", "link.forward_mocap": "none"})
    busy = link_checks.budget_check(_link(received={"ATTITUDE": 30}, budget_s=1.0), radio)
    assert busy.verdict is GO and busy.measured.endswith("(over the margin)")
    fast = radio.replace({"controller.rate_hz": 100.0})
    over = link_checks.budget_check(_link(received={"ATTITUDE": 30}, budget_s=1.0), fast)
    assert over.verdict is NO_GO and "5760 B/s" in over.limit and "controller.rate_hz" in over.hint


# -- mocap ------------------------------------------------------------------------------------
@given(st.floats(50.0, 150.0))
def test_the_mocap_rate_is_go_from_90_percent_of_mocap_rate_hz(rate_hz):
    row = mocap_checks.rate_check(MocapSeen(_frames(200, rate_hz), 200, {}), CFG)
    assert row.go is (rate_hz >= 0.9 * RATE_HZ) or abs(rate_hz - 0.9 * RATE_HZ) < 1e-6


def test_jitter_of_more_than_half_a_period_is_no_go():
    regular = MocapSeen(_frames(), 300, {})
    assert mocap_checks.jitter_check(regular, CFG).verdict is GO
    period = 1.0 / RATE_HZ
    shaken = tuple(_frame(k * period + (0.6 * period if k % 2 else 0.0)) for k in range(300))
    assert mocap_checks.jitter_check(MocapSeen(shaken, 300, {}), CFG).verdict is NO_GO


def test_the_jitter_is_the_arrivals_a_bridge_sending_in_bursts_is_no_go():
    """Regular captures sent two at a time, 20 ms apart (a loaded mocap host, a bridge that
    batches): the arrivals are what the loop runs on, and they jitter by a whole period."""
    period = 1.0 / RATE_HZ
    frames = tuple(PoseFrame(k * period, (k // 2 * 2 + 1) * period + 0.02, np.zeros(3),
                             np.eye(3), np.array([1.0, 0, 0, 0]), stamp=5.0 + k * period)
                   for k in range(100))
    mocap = MocapSeen(frames, 100, {})
    assert mocap_checks.jitter_check(mocap, CFG).verdict is NO_GO
    assert mocap_checks.jitter_check(mocap, CFG).measured == "p95 20.00 ms"
    assert mocap_checks.rate_check(mocap, CFG).verdict is GO


def test_rate_and_jitter_are_not_the_clock_mappings_steps():
    """Each of 10 steps of the TIMESYNC mapping moves the capture times 8 ms back: the stamps on
    the source's clock stay regular, and so do the arrivals: neither the rate nor the jitter
    judged moves."""
    period = 1.0 / RATE_HZ
    frames = tuple(PoseFrame(k * period - 0.008 * (k // 10), k * period + 0.02, np.zeros(3),
                             np.eye(3), np.array([1.0, 0, 0, 0]), stamp=5.0 + k * period)
                   for k in range(100))
    mocap = MocapSeen(frames, 100, {})
    assert mocap_checks.jitter_check(mocap, CFG).measured == "p95 0.00 ms"
    assert mocap_checks.rate_check(mocap, CFG).measured == "100.0 Hz (100 frames)"


def test_a_mocap_latency_over_half_max_latency_s_is_no_go():
    bound = 0.5 * CFG.mocap_input.max_latency_s
    for latency, verdict in ((0.02, GO), (bound - 1e-3, GO), (bound + 1e-3, NO_GO)):
        row = mocap_checks.latency_check(MocapSeen(_frames(latency_s=latency), 300, {}), CFG)
        assert row.verdict is verdict, (latency, row)
    receive = CFG.replace({"mocap_input.time_base": "receive", "mocap_input.latency_s": 0.03})
    row = mocap_checks.latency_check(MocapSeen(_frames(), 300, {}), receive)
    assert row.verdict is GO and "assumed" in row.measured


def test_rejected_frames_are_counted_by_reason_and_no_go_over_5_percent():
    ok = mocap_checks.rejected_check(MocapSeen(_frames(95), 100, {"stamp_stale": 5}), CFG)
    assert ok.verdict is GO and ok.measured == "5 of 100: stamp_stale 5"
    bad = mocap_checks.rejected_check(
        MocapSeen(_frames(94), 100, {"position_jump": 4, "stamp_stale": 2}), CFG)
    assert bad.verdict is NO_GO and bad.measured == "6 of 100: position_jump 4, stamp_stale 2"
    # The clock mapping settling (TIMESYNC's first exchanges) is not the mocap's fault.
    settling = mocap_checks.rejected_check(
        MocapSeen(_frames(90), 100, {"capture_time_backwards": 8, "stamp_stale": 2}), CFG)
    assert settling.verdict is GO and settling.measured.startswith("10 of 100")


def test_a_rigid_body_never_seen_is_no_go():
    row = mocap_checks.rigid_body_check(MocapSeen((), 500, {"other_system": 500}), CFG)
    assert row.verdict is NO_GO and row.measured == "not seen (500 frames received)"
    assert mocap_checks.rigid_body_check(MocapSeen(_frames(), 300, {}), CFG).verdict is GO


def _zup_read_as_ned(r_true: np.ndarray) -> np.ndarray:
    """The attitude a Z-up mocap's pose of ``r_true`` becomes when read as NED."""
    return frame_conversion("zup").inverse().rotation(r_true)


def _paired(r_mocap: np.ndarray, yaw: float, pitch: float, roll: float = 0.0,
            **kw) -> Observations:
    """The mocap at ``r_mocap`` beside a vehicle reporting these ZYX angles [rad]."""
    frames = _frames(40, rotation=r_mocap)
    attitude = [_attitude(f.t_capture, yaw, pitch, roll) for f in frames[::2]]
    return _obs(frames, attitude, **kw)


@settings(deadline=None)  # the shared machine's timing is not this test's subject
@given(st.floats(-math.pi, math.pi))
def test_a_zup_mocap_read_as_ned_disagrees_with_attitude_by_twice_the_yaw(yaw):
    r_true = euler_zyx_to_matrix(yaw, 0.0, 0.0)
    assert mocap_checks.attitude_check(_paired(r_true, yaw, 0.0), CFG).verdict is GO
    row = mocap_checks.attitude_check(_paired(_zup_read_as_ned(r_true), yaw, 0.0), CFG)
    heading = math.degrees(abs(math.remainder(2 * yaw, math.tau)))
    assert row.go is (heading <= CFG.flight.attitude_tolerance_deg) or abs(
        heading - CFG.flight.attitude_tolerance_deg) < 0.01
    if not row.go:
        assert "mocap_input.frame" in row.hint


def test_without_compare_heading_only_the_vertical_is_judged():
    own = CFG.replace({"flight.compare_heading": False})
    r_true = euler_zyx_to_matrix(1.5, 0.0, 0.0)  # level: the swap shows only in heading
    assert mocap_checks.attitude_check(_paired(_zup_read_as_ned(r_true), 1.5, 0.0),
                                       own).verdict is GO
    tilted = euler_zyx_to_matrix(1.5, 0.3, 0.0)  # tilted by hand: the vertical disagrees
    row = mocap_checks.attitude_check(_paired(_zup_read_as_ned(tilted), 1.5, 0.3), own)
    assert row.verdict is NO_GO and row.measured.startswith("vertical 34.")


def test_a_vehicle_without_attitude_telemetry_is_not_compared():
    row = mocap_checks.attitude_check(_obs(), CFG)
    assert row.verdict is GO and row.measured == "not compared: no ATTITUDE"


@pytest.mark.parametrize(("tilt_deg", "verdict"), [(19.9, GO), (20.1, NO_GO), (90.0, NO_GO)])
def test_a_vehicle_at_rest_tilted_more_than_20_deg_is_no_go(tilt_deg, verdict):
    r = euler_zyx_to_matrix(0.0, 0.0, math.radians(tilt_deg))
    row = mocap_checks.level_check(_obs(_frames(rotation=r)), CFG)
    assert row.verdict is verdict and row.measured == f"tilt {tilt_deg:.1f} deg"


def test_a_level_vehicle_read_through_the_wrong_frame_looks_tilted_or_inverted():
    # A Y-up mocap's pose of a level vehicle turned 90 deg, read as NED: its yaw becomes a
    # pitch (a level vehicle at yaw 0 looks level in every convention).
    y_up = frame_conversion("yup").inverse().rotation(euler_zyx_to_matrix(math.pi / 2, 0, 0))
    row = mocap_checks.level_check(_obs(_frames(rotation=y_up)), CFG)
    assert row.verdict is NO_GO and row.measured == "tilt 90.0 deg"
    assert "mocap_input.frame" in row.hint
    upside_down = euler_zyx_to_matrix(0.0, 0.0, math.pi)
    row = mocap_checks.level_check(_obs(_frames(rotation=upside_down)), CFG)
    assert row.verdict is NO_GO and row.measured == "inverted, tilt 180.0 deg"


def test_a_moving_vehicle_is_not_judged_for_tilt():
    r = euler_zyx_to_matrix(0.0, 0.0, 1.0)
    moving = tuple(_frame(k / RATE_HZ, position=(0.001 * k, 1.0, 0.0), rotation=r)
                   for k in range(300))
    row = mocap_checks.level_check(_obs(moving), CFG)
    assert row.verdict is GO and row.measured == "moving: not judged"
    turning = [_attitude(k / RATE_HZ, rates=(0.0, 0.0, 0.5)) for k in range(10)]
    assert mocap_checks.level_check(_obs(_frames(rotation=r), turning), CFG).go


# -- the flight -------------------------------------------------------------------------------
def test_an_infeasible_configuration_is_no_go_naming_the_equation():
    assert flight_checks.feasibility_check(_obs(), CFG).verdict is GO
    row = flight_checks.feasibility_check(_obs(), CFG.replace({"vehicle.max_thrust_N": 0.9}))
    assert row.verdict is NO_GO and "eq. (59)" in row.hint


def test_the_whole_reference_from_the_takeoff_point_must_be_inside_the_geofence():
    assert flight_checks.reference_check(_obs(), CFG).verdict is GO
    small = CFG.replace({"flight.geofence_min_m": [-0.9, -4.0, -3.0]})  # the circle's r = 1 m
    row = flight_checks.reference_check(_obs(), small)
    assert row.verdict is NO_GO and row.measured.startswith("spans [-1.00, -1.00, -1.00]")
    far = _frames(position=(3.5, 3.5, 0.0))  # taking off from a corner: the blend stays inside
    assert flight_checks.reference_check(_obs(far), CFG).verdict is GO
    outside = _frames(position=(4.5, 0.0, 0.0))
    assert flight_checks.reference_check(_obs(outside), CFG).verdict is NO_GO


def test_the_vehicle_must_be_inside_the_geofence_now():
    assert flight_checks.vehicle_check(_obs(), CFG).verdict is GO
    row = flight_checks.vehicle_check(_obs(_frames(position=(0.0, 4.2, 0.0))), CFG)
    assert row.verdict is NO_GO and row.measured == "at [0.00, 4.20, 0.00] m"
    assert flight_checks.vehicle_check(_obs(()), CFG).verdict is NO_GO


@pytest.mark.parametrize("floor", [0.0, -0.06])
def test_the_vehicle_at_rest_must_be_where_the_landing_ends(floor):
    """flight.floor_z_m: the z of the mocap's point on the vehicle resting on the floor."""
    cfg = CFG.replace({"flight.floor_z_m": floor})
    tol = flight_checks.FLOOR_TOLERANCE_M
    for z, verdict in ((floor, GO), (floor - tol + 0.001, GO), (floor + tol - 0.001, GO),
                       (floor - tol - 0.001, NO_GO), (floor + tol + 0.001, NO_GO)):
        row = flight_checks.floor_check(_obs(_frames(position=(0.0, 0.0, z))), cfg)
        assert row.verdict is verdict, (z, row)
    row = flight_checks.floor_check(_obs(_frames(position=(0.0, 0.0, -0.082))), cfg)
    assert row.measured == "z -0.082 m" and "set flight.floor_z_m: -0.082" in row.hint
    assert flight_checks.floor_check(_obs(()), cfg).verdict is NO_GO
    far = flight_checks.floor_check(_obs(_frames(position=(0.0, 0.0, -1.0))), cfg)
    assert far.verdict is NO_GO and "mocap_input.frame" in far.hint and "set" not in far.hint


# -- the vehicle ------------------------------------------------------------------------------
@given(st.floats(0.0, 5.0), st.floats(2.5, 4.2), st.floats(0.0, 1.0))
def test_the_battery_at_rest_is_go_from_min_battery_v_plus_the_sag_under_load(battery_v, min_v,
                                                                              sag_v):
    row = vehicle_checks.battery_check(battery_v, min_v, sag_v)
    assert row.go is (battery_v >= min_v + sag_v)


def test_a_battery_at_the_failsafes_voltage_at_rest_is_no_go():
    fl = CFG.flight
    row = vehicle_checks.battery_check(fl.min_battery_v + 0.1, fl.min_battery_v, fl.battery_sag_v)
    assert row.verdict is NO_GO and row.limit.startswith(">= 3.70 V at rest")


def test_a_battery_not_reported_is_no_go():
    row = vehicle_checks.battery_check(None, 3.3, 0.4)
    assert row.verdict is NO_GO and "SYS_STATUS" in row.hint


def test_an_armed_vehicle_is_no_go():
    armed = _link(heartbeat=HeartbeatSeen(2, 12, "POSCTL", True, 3))
    assert vehicle_checks.disarmed_check(_obs(link=armed), CFG).verdict is NO_GO
    assert vehicle_checks.disarmed_check(_obs(), CFG).verdict is GO


def test_the_offboard_mode_needs_the_configured_autopilot_and_ardupilots_guid_options():
    assert vehicle_checks.mode_check(_obs(), CFG).measured == "OFFBOARD (PX4)"
    ardu = CFG.replace({"link.autopilot": "ardupilot"})
    assert vehicle_checks.mode_check(_obs(), ardu).verdict is NO_GO  # a PX4 vehicle
    apm = _link(heartbeat=HeartbeatSeen(2, 3, "STABILIZE", False, 3))
    no_bit = vehicle_checks.mode_check(_obs(link=apm, guid_options=0.0), ardu)
    assert no_bit.verdict is NO_GO and "GUID_OPTIONS bit 3" in no_bit.hint
    assert vehicle_checks.mode_check(_obs(link=apm, guid_options=8.0), ardu).verdict is GO


# -- the table --------------------------------------------------------------------------------
def test_the_table_has_a_row_per_check_then_the_no_go_names_and_their_hints():
    rows = [CheckResult("heartbeat", GO, "QUADROTOR PX4", "heard"),
            CheckResult("battery", NO_GO, "3.10 V", ">= 3.30 V", "charge the battery")]
    text = table(rows).splitlines()
    assert text[0].split() == ["check", "verdict", "measured", "limit"]
    assert text[1].split()[:2] == ["heartbeat", "GO"] and text[2].split()[:2] == ["battery",
                                                                                  "NO-GO"]
    assert text[3:] == ["NO-GO: battery", "  battery: charge the battery"]
    assert no_go(rows) == ["battery"]
    assert table(rows[:1]).splitlines()[-1] == "GO: all 1 checks"


def test_a_nominal_window_is_go_on_every_row_in_the_tables_order():
    frames = _frames()
    attitude = [_attitude(f.t_capture) for f in frames[::2]]
    rows = evaluate(_obs(frames, attitude, rejected={"capture_time_backwards": 2}), CFG)
    assert [r.name for r in rows] == [
        "heartbeat", "signing", "timesync", "link_budget", "mocap_rate", "mocap_jitter",
        "mocap_latency", "mocap_rejected", "rigid_body", "mocap_attitude", "level_at_rest",
        "feasibility", "reference_in_geofence", "vehicle_in_geofence", "on_floor", "battery",
        "disarmed", "offboard_mode"]
    assert no_go(rows) == [], table(rows)
