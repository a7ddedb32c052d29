"""The ground station's pure pieces: modes, setpoints, link budget, time sync, flight log, its
reading of the plant's HEARTBEAT; and the flight's parts (phases, failsafe monitor, mocap intake,
control step) with injected times."""

from __future__ import annotations

import ast
import asyncio
import gc
import io
import json
import math
import os
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hst

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from gcs_hybrid.config import LinkConfig, config_from_dict, load_config  # noqa: E402
from gcs_hybrid.errors import CommandError, LinkError  # noqa: E402
from gcs_hybrid.estimation.kalman import kf_init  # noqa: E402
from gcs_hybrid.flight.console import Status, status_line  # noqa: E402
from gcs_hybrid.flight.context import Connections  # noqa: E402
from gcs_hybrid.flight.control_step import ControlStep  # noqa: E402
from gcs_hybrid.flight.ending import EXIT_FAILSAFE, OPERATOR, Ending, Failsafe, flight_ending  # noqa: E402
from gcs_hybrid.flight.failsafes import (  # noqa: E402
    LOW_BATTERY_S,
    VEHICLE_GONE_S,
    VEHICLE_LAND_WAIT_S,
    Action,
    VehicleLand,
    check,
    vehicle_land_check,
)
from gcs_hybrid.flight.flight import Flight, flight_config  # noqa: E402
from gcs_hybrid.flight.heap import frozen_heap  # noqa: E402
from gcs_hybrid.flight.mocap_health import DISAGREEING_FRAMES, MocapHealth  # noqa: E402
from gcs_hybrid.flight.mocap_intake import MocapIntake  # noqa: E402
from gcs_hybrid.flight.phases import TRANSITIONS, Phase, PhaseError, Phases, advance  # noqa: E402
from gcs_hybrid.flight.touchdown import (  # noqa: E402
    LANDED_WAIT_S,
    LANDED_Z_M,
    LANDING_OVERTIME_S,
    TOUCHDOWN_RAMP_S,
    landing_overtime,
    touchdown_due,
    touchdown_over,
    touchdown_thrust,
)
from gcs_hybrid.mavlink.autopilot import (  # noqa: E402
    guid_options_take_thrust,
    heartbeat_mode,
    land_mode,
    offboard_mode,
)
from gcs_hybrid.mavlink.budget import link_budget  # noqa: E402
from gcs_hybrid.mavlink.commands import Commander  # noqa: E402
from gcs_hybrid.mavlink.setpoints import normalise_thrust, rate_setpoint, thrust_newtons  # noqa: E402
from gcs_hybrid.mavlink.signing import SigningKeyError, read_signing_key  # noqa: E402
from gcs_hybrid.mavlink.vehicle_state import VehicleTelemetry  # noqa: E402
from gcs_hybrid.mocap.pipeline import PoseFrame  # noqa: E402
from gcs_hybrid.mocap.verdicts import Verdicts  # noqa: E402
from gcs_hybrid.reference.trajectory import Hover  # noqa: E402
from gcs_hybrid.runlog.flight_log import FlightLog  # noqa: E402
from gcs_hybrid.runlog.schema import CONTROL  # noqa: E402
from gcs_hybrid.sim.dynamics import make_plant  # noqa: E402
from sitl_plant.commands import MOTORS_OFF  # noqa: E402
from sitl_plant.px4_state import FlightMode, Px4State, Result  # noqa: E402
from sitl_plant.telemetry import Snapshot, StreamEncoder  # noqa: E402


def test_px4_modes_round_trip_through_the_heartbeat_encoding():
    for mode in (offboard_mode("px4"), land_mode("px4")):
        custom = (mode.param2 << 16) | (mode.param3 << 24)
        assert heartbeat_mode("px4", custom).name == mode.name
    assert offboard_mode("px4").param2 == 6  # PX4_CUSTOM_MAIN_MODE_OFFBOARD
    assert land_mode("px4").name == "AUTO.LAND"
    assert offboard_mode("ardupilot").param2 == 20  # GUIDED_NOGPS
    assert heartbeat_mode("ardupilot", 20).name == "GUIDED_NOGPS"


def test_ardupilot_must_take_the_thrust_field_as_thrust():
    assert guid_options_take_thrust(8) and guid_options_take_thrust(9)
    assert not guid_options_take_thrust(0) and not guid_options_take_thrust(7)


def test_thrust_is_normalised_through_the_inverse_thrust_map():
    v = config_from_dict({}, {"vehicle.thrust_map_normalized": [0.0, 0.5, 1.0],
                              "vehicle.thrust_map_fraction": [0.0, 0.25, 1.0]}).vehicle
    for n in np.linspace(0.0, 1.0, 21):
        assert normalise_thrust(v, thrust_newtons(v, n)) == pytest.approx(n)
    assert normalise_thrust(v, 0.25 * 1.37) == pytest.approx(0.5)
    assert normalise_thrust(v, 5.0) == 1.0 and normalise_thrust(v, -1.0) == 0.0


def test_rate_setpoints_are_clamped_to_the_vehicle_limits():
    v = config_from_dict({}).vehicle
    sp = rate_setpoint(v, 0.7, np.array([10.0, -10.0, 10.0]))
    np.testing.assert_allclose(np.degrees(sp.body_rates), [200.0, -200.0, 300.0])
    assert sp.thrust == pytest.approx(0.7 / 1.37)


def test_link_budget_against_a_57600_baud_radio():
    cfg = config_from_dict({}, {"link.url": "serial:/dev/ttyUSB0:57600"})
    budget = link_budget(cfg, downlink_Bps=1500.0)
    # 51 B x 50 Hz + 21 B x 1 Hz + 28 B x 5 Hz (TIMESYNC: pymavlink's 16-byte payload)
    assert budget.uplink_Bps == pytest.approx(51 * 50 + 21 + 28 * 5)
    assert budget.capacity_Bps == 5760.0
    assert budget.verdict == "warn"  # 73% of capacity, over the 50% margin
    assert link_budget(cfg.replace({"controller.rate_hz": 100.0}), 1500.0).verdict == "refuse"
    assert link_budget(cfg.replace({"link.url": "udpin:0.0.0.0:14540"}), 1500.0).verdict == "ok"


def test_signing_keys_are_32_bytes_or_64_hex(tmp_path):
    raw, hexed, bad = tmp_path / "raw", tmp_path / "hex", tmp_path / "bad"
    raw.write_bytes(bytes(range(32)))
    hexed.write_text(bytes(range(32)).hex() + "\n")
    bad.write_text("short")
    assert read_signing_key(raw) == read_signing_key(hexed) == bytes(range(32))
    with pytest.raises(SigningKeyError, match="expected 32 bytes or 64 hex"):
        read_signing_key(bad)
    with pytest.raises(SigningKeyError, match="cannot read"):
        read_signing_key(tmp_path / "none")


def test_the_flight_log_flushes_within_its_period(tmp_path):
    now = [0.0]
    log = FlightLog(tmp_path, config_from_dict({}), ("t", "x"), clock=lambda: now[0])
    log.row([0.0, 1.0])
    assert (tmp_path / "control.csv").read_text() == "t,x\n"  # buffered
    now[0] = 0.15
    log.row([0.15, 2.0])
    assert (tmp_path / "control.csv").read_text().splitlines()[-1] == "0.15,2"
    # A row, then silence: the flight loop's poll flushes it on the period.
    now[0] = 0.2
    log.row([0.2, 3.0])
    now[0] = 0.249
    log.poll()
    assert (tmp_path / "control.csv").read_text().splitlines()[-1] == "0.15,2"
    now[0] = 0.25
    log.poll()
    assert (tmp_path / "control.csv").read_text().splitlines()[-1] == "0.2,3"
    log.event(0.15, "phase", phase="track")
    assert json.loads((tmp_path / "events.jsonl").read_text()) == {
        "t": 0.15, "event": "phase", "phase": "track"}
    log.close({"ok": True})
    assert json.loads((tmp_path / "summary.json").read_text()) == {"ok": True}


class _Wire:
    """What VehicleTelemetry uses of the ground station's link: ``subscribe``, ``clock`` and
    ``cfg``."""

    def __init__(self) -> None:
        self.handlers: dict = {}
        self.cfg = LinkConfig()

    def subscribe(self, msg_type: str, handler) -> None:
        self.handlers[msg_type] = handler

    def clock(self) -> float:
        return 7.0


def test_mavlink_heartbeat_constants_match_what_the_plant_sends():
    """The plant's own HEARTBEAT, packed and parsed as on the wire, read by the ground station's
    telemetry: a PX4 quadrotor (not a GCS, which it ignores), armed and in the mode the plant's
    commander is in, for each mode the ground station asks for (OFFBOARD) or reacts to (LAND)."""
    cfg = config_from_dict({})
    px4 = Px4State(cfg.plant.offboard_loss_timeout_s, landed=True)
    plant = StreamEncoder(cfg, px4, 0.0, home=np.zeros(3))
    snap = Snapshot(make_plant(cfg.vehicle, cfg.plant).state, MOTORS_OFF)
    tx = mavlink.MAVLink(None, srcSystem=cfg.plant.system_id, srcComponent=1)
    rx = mavlink.MAVLink(None)
    wire, changes = _Wire(), []
    seen = VehicleTelemetry(wire, "px4", lambda kind, data: changes.append((kind, data)))

    def hear(t: float):
        [msg] = rx.parse_buffer(bytes(plant.message("HEARTBEAT", t, snap).pack(tx)))
        wire.handlers["HEARTBEAT"](msg)
        return msg, seen.state

    hb, st = hear(0.0)
    assert (hb.type, hb.autopilot) == (mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4)
    assert (st.heartbeat_t, st.autopilot_type) == (7.0, mavlink.MAV_AUTOPILOT_PX4)
    assert (st.armed, st.mode) == (False, "POSCTL")
    assert px4.request_arm(0.1, True, False).result == Result.ACCEPTED
    for t in np.arange(0.1, 1.3, 0.02):
        px4.on_setpoint(float(t))
    offboard = offboard_mode("px4")
    assert px4.request_mode(1.3, FlightMode(offboard.param2, offboard.param3)).result == (
        Result.ACCEPTED)
    _, st = hear(1.3)
    assert (st.armed, st.mode) == (True, offboard.name)
    # No setpoint for over 1 s: the vehicle's own LAND.
    px4.update(2.5, touching_floor=False, throttle=0.5)
    _, st = hear(2.5)
    assert (st.armed, st.mode) == (True, land_mode("px4").name)
    assert changes == [("mode", {"mode": "POSCTL", "previous": "UNKNOWN"}),
                       ("armed", {"armed": True}),
                       ("mode", {"mode": "OFFBOARD", "previous": "POSCTL"}),
                       ("mode", {"mode": "AUTO.LAND", "previous": "OFFBOARD"})]


def _from_vehicle(msg, component: int = 1):
    """``msg`` packed by system 1, ``component`` and parsed as on the wire."""
    tx = mavlink.MAVLink(None, srcSystem=1, srcComponent=component)
    [parsed] = mavlink.MAVLink(None).parse_buffer(bytes(msg.pack(tx)))
    return parsed


def test_telemetry_refuses_what_is_not_credible_and_keeps_what_it_knew():
    """Well-formed frames from the vehicle's system that the telemetry must not believe: each is
    refused with a reason (the link counts it) and the state stays as it was."""
    wire = _Wire()
    seen = VehicleTelemetry(wire, "px4")
    armed_offboard = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4,
        mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        6 << 16, mavlink.MAV_STATE_ACTIVE, 3)
    assert wire.handlers["HEARTBEAT"](_from_vehicle(armed_offboard)) is None
    assert wire.handlers["ATTITUDE"](_from_vehicle(
        mavlink.MAVLink_attitude_message(5, 0.0, 0.0, 0.0, 0.1, 0.2, 0.3))) is None
    gimbal = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GIMBAL,
                                               mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    refused = [
        wire.handlers["HEARTBEAT"](_from_vehicle(gimbal, mavlink.MAV_COMP_ID_GIMBAL)),
        wire.handlers["ATTITUDE"](_from_vehicle(
            mavlink.MAVLink_attitude_message(6, 0.0, math.nan, 0.0, 9.0, 9.0, 9.0))),
        wire.handlers["ATTITUDE"](_from_vehicle(
            mavlink.MAVLink_attitude_message(7, 0.0, 0.0, 0.0, math.inf, 0.0, 0.0))),
        wire.handlers["EXTENDED_SYS_STATE"](_from_vehicle(
            mavlink.MAVLink_extended_sys_state_message(0, 77))),
    ]
    assert refused == ["other_component", "non_finite", "non_finite", "out_of_range"]
    st = seen.state
    assert (st.armed, st.mode) == (True, "OFFBOARD")
    assert st.rates == pytest.approx([0.1, 0.2, 0.3]) and st.attitude_time_s == 0.005
    assert st.landed_state == mavlink.MAV_LANDED_STATE_UNDEFINED


class _LostAcks:
    """What the Commander uses of the link (``cfg``, ``mav``, ``send``, ``wait_for``), to an armed
    vehicle that carries out every command but whose COMMAND_ACKs are all lost. The HEARTBEAT
    that shows it disarmed arrives during wait number ``heartbeat_wait`` (0: the first)."""

    def __init__(self, telemetry: VehicleTelemetry, heartbeat_wait: float) -> None:
        self.cfg = config_from_dict({}, {"link.command_timeout_s": 0.01}).link
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.telemetry, self.heartbeat_wait = telemetry, heartbeat_wait
        self.sent: list = []
        self.waits = 0

    def send(self, msg) -> None:
        self.sent.append(msg.get_type())

    async def wait_for(self, msg_type: str, predicate, timeout: float):
        await asyncio.sleep(0)
        self.waits += 1
        if self.waits > self.heartbeat_wait:
            self.telemetry.state.armed = False  # the HEARTBEAT came (the ACK did not)
            if msg_type == "HEARTBEAT" and predicate(None):
                return msg_type
        return None


_RETRIES = config_from_dict({}).link.command_retries


def _disarm_with_lost_acks(heartbeat_wait: float) -> _LostAcks:
    telemetry = VehicleTelemetry(_Wire(), "px4")
    telemetry.state.armed = True
    link = _LostAcks(telemetry, heartbeat_wait)
    asyncio.run(Commander(link, telemetry).disarm())
    return link


def test_a_command_whose_ack_is_lost_is_not_resent_once_its_effect_shows():
    """D7: the vehicle disarmed but the ACK was lost; the retries went on without looking at
    the HEARTBEAT's 'disarmed', failed, and the flight ended with no summary."""
    link = _disarm_with_lost_acks(heartbeat_wait=0)
    assert not link.telemetry.state.armed
    assert link.sent == ["COMMAND_LONG"]


def test_after_the_last_lost_ack_the_heartbeat_is_awaited_before_failing():
    link = _disarm_with_lost_acks(heartbeat_wait=_RETRIES)
    assert not link.telemetry.state.armed
    assert link.sent == ["COMMAND_LONG"] * _RETRIES


def test_a_command_without_ack_and_without_effect_fails_naming_it():
    no_confirmation = f"disarm: no confirmation after {_RETRIES} tries"
    with pytest.raises(CommandError, match=no_confirmation) as info:
        _disarm_with_lost_acks(heartbeat_wait=math.inf)
    assert (info.value.command, info.value.result) == (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, None)


class _Refuses(_LostAcks):
    """A vehicle that answers every command with COMMAND_ACK ``result``."""

    def __init__(self, telemetry: VehicleTelemetry, result: int) -> None:
        super().__init__(telemetry, math.inf)
        self.result = result

    async def wait_for(self, msg_type: str, predicate, timeout: float):
        await asyncio.sleep(0)
        return mavlink.MAVLink_command_ack_message(mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
                                                   self.result, 0, 0, 255, 190)


def test_a_refused_command_is_a_command_error_carrying_its_mav_result():
    telemetry = VehicleTelemetry(_Wire(), "px4")
    with pytest.raises(CommandError, match="^arm: MAV_RESULT_DENIED$") as info:
        asyncio.run(Commander(_Refuses(telemetry, mavlink.MAV_RESULT_DENIED), telemetry).arm())
    assert info.value.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM
    assert info.value.result == mavlink.MAV_RESULT_DENIED
    assert isinstance(info.value, LinkError)  # the flight's handlers of link errors catch it


def test_a_flight_ends_with_an_exit_status_and_a_line_naming_its_failsafes():
    assert flight_ending([], "disarmed") == Ending(0, None)
    geofence = Failsafe("geofence", "controlled landing", 12.0)
    assert flight_ending([geofence], "disarmed") == Ending(
        EXIT_FAILSAFE, "flight ended by failsafe geofence (controlled landing), disarmed")
    mocap = Failsafe("mocap_timeout", "vehicle LAND mode", 5.0)
    lost = Failsafe("link_lost", "the vehicle's own failsafe", 5.5)
    assert flight_ending([mocap, lost], "the vehicle not heard for 5.0 s").text == (
        "flight ended by failsafe mocap_timeout (vehicle LAND mode), then link_lost (the "
        "vehicle's own failsafe), the vehicle not heard for 5.0 s")
    # The operator's landing: the shell's status of a process stopped by that signal.
    landing = Failsafe(OPERATOR, "controlled landing", 9.0)
    assert flight_ending([landing], "disarmed", "SIGINT") == Ending(
        130, "flight ended by the operator (SIGINT: controlled landing), disarmed")
    assert flight_ending([landing, Failsafe(OPERATOR, "disarm now", 9.5)], "disarmed",
                         "SIGTERM").exit_status == 143
    # A failsafe during the operator's landing is a failsafe.
    assert flight_ending([landing, geofence], "disarmed", "SIGINT").exit_status == EXIT_FAILSAFE
    assert flight_ending([], "still armed", error="disarm: no confirmation").text == (
        "flight ended by an error after takeoff: disarm: no confirmation; still armed")


class _Stats(SimpleNamespace):
    """Counters of a fake mocap source and link, as the flight's summary reads them."""


def _flight_with_fakes(tmp_path, commander=None) -> Flight:
    """A Flight after its loop (nothing opened): fake mocap, link, time sync and telemetry."""
    flight = Flight(load_config("config/scenarios/sitl_paper.yaml"), tmp_path, io.StringIO())
    link = SimpleNamespace(
        stats=_Stats(bad=0, foreign=0, received={}, rejected={}), last_heard=flight.clock(),
        mav=mavlink.MAVLink(None), send=lambda msg: None)
    flight.attach(Connections(
        link, SimpleNamespace(state=SimpleNamespace(armed=True)), commander,
        SimpleNamespace(rtt_s=None), SimpleNamespace(stats=_Stats(rejected={}, accepted=100,
                                                                   dropped=0))), task=None)
    return flight


def test_rejections_counted_after_the_loops_last_check_reach_the_events(tmp_path):
    """D11: 196 mocap rejections in events.jsonl, 199 in summary.json: those counted during the
    final disarm's wait were never logged."""
    flight = _flight_with_fakes(tmp_path)
    rejected = flight.conn.mocap.stats.rejected
    rejected["jump"] = 196
    flight.intake.log_rejections(rejected)  # the loop's last check
    rejected["jump"] = 199  # while the disarm was awaited
    summary = flight.report.summary()
    flight.log.close(summary)
    events = [json.loads(line) for line in (tmp_path / "events.jsonl").read_text().splitlines()]
    logged = sum(e["count"] for e in events if e["event"] == "rejected" and e["reason"] == "jump")
    assert logged == summary["mocap_rejected"]["jump"] == 199


class _RefusingCommander:
    """A vehicle that never confirms a disarm, forced or not."""

    async def disarm(self, force: bool = False) -> None:
        raise LinkError("disarm: no confirmation after 3 tries")


def test_a_disarm_never_confirmed_ends_the_flight_with_its_summary(tmp_path):
    """D7: the final disarm's failure raised out of the flight: exit 2 and no summary.json; it
    ends the flight as an error with the summary of what was flown."""
    flight = _flight_with_fakes(tmp_path, _RefusingCommander())
    asyncio.run(flight.response.disarm(force=False))
    assert flight.response.done.is_set()
    summary = flight.report.summary()
    assert summary["ending"] == {"exit_status": EXIT_FAILSAFE, "text": (
        "flight ended by an error after takeoff: disarm: no confirmation after 3 tries; "
        "still armed")}
    events = [json.loads(line) for line in (tmp_path / "events.jsonl").read_text().splitlines()
              if line]
    assert [e["event"] for e in events if e["event"] in ("warning", "error")] == [
        "warning", "error"]


# -- the flight's parts ----------------------------------------------------------------------
_CFG = flight_config(load_config("config/scenarios/sitl_paper.yaml"))


def test_phases_are_logged_by_their_names_and_follow_only_the_table():
    assert [p.value for p in Phase] == ["preflight", "arming", "takeoff", "track", "land",
                                        "touchdown", "vehicle-land", "disarmed"]
    entered: list[str] = []
    phases = Phases(lambda phase: entered.append(json.dumps(phase)))
    phases.start()
    for phase in (Phase.ARMING, Phase.TAKEOFF, Phase.TRACK, Phase.LAND, Phase.TOUCHDOWN,
                  Phase.DISARMED):
        phases.enter(phase)
    assert entered == ['"preflight"', '"arming"', '"takeoff"', '"track"', '"land"',
                       '"touchdown"', '"disarmed"']
    for before in Phase:
        for after in Phase:
            phases.phase = before
            if after in TRANSITIONS[before]:
                phases.enter(after)
                assert phases.phase is after
            else:
                with pytest.raises(PhaseError, match=f"{before} cannot be followed by {after}"):
                    phases.enter(after)
                assert phases.phase is before


@given(phase=hst.sampled_from(Phase), t_ref=hst.floats(-10.0, 100.0))
def test_takeoff_gives_way_to_track_and_track_to_land_at_their_times(phase, t_ref):
    tr = _CFG.trajectory
    expected = {Phase.TAKEOFF: Phase.TRACK if t_ref >= tr.takeoff_s else None,
                Phase.TRACK: Phase.LAND if t_ref >= tr.land_at_s else None}.get(phase)
    assert advance(phase, t_ref, tr) is expected


@pytest.mark.parametrize("floor", [0.0, -0.08])  # the mocap's point on the vehicle 8 cm up
@pytest.mark.parametrize(("t_ref", "above", "due"), [
    (9.9, 0.0, False),  # before the landing's reference reaches the floor: never
    (10.0, -LANDED_Z_M - 0.01, True),  # the pose near the floor
    (10.0, -LANDED_Z_M + 0.01, False),  # still in the air: the landing goes on
    (10.0, None, False),  # no pose (the vehicle's ON_GROUND, maybe stale, does not count)
])
def test_the_touchdown_starts_once_the_landing_and_the_vehicle_are_on_the_floor(
        floor, t_ref, above, due):
    z_m = None if above is None else floor - above  # NED: up is negative
    assert touchdown_due(t_ref, 10.0, z_m, floor) is due


def test_a_landing_not_near_the_floor_after_its_overtime_goes_to_the_vehicles_land():
    assert landing_overtime(10.0 + LANDING_OVERTIME_S - 0.01, 10.0, -0.08, 0.0) is None
    trigger = landing_overtime(10.0 + LANDING_OVERTIME_S, 10.0, -0.08, 0.0)
    assert trigger.kind == "landing_unfinished" and trigger.action is Action.VEHICLE_LAND_MODE
    assert "z -0.080 m" in trigger.reason and "floor_z_m +0.000 m" in trigger.reason
    assert "no pose" in landing_overtime(20.0, 10.0, None, 0.0).reason


@given(hst.floats(0.0, 1.5), hst.floats(-1.0, 10.0), hst.floats(0.0, 10.0))
def test_the_touchdown_ramps_the_thrust_down_to_idle_and_never_up(thrust0, t, dt):
    assert touchdown_thrust(-1.0, thrust0) == thrust0 == touchdown_thrust(0.0, thrust0)
    assert 0.0 <= touchdown_thrust(t + dt, thrust0) <= touchdown_thrust(t, thrust0) <= thrust0
    assert touchdown_thrust(TOUCHDOWN_RAMP_S, thrust0) == 0.0
    assert touchdown_thrust(0.5 * TOUCHDOWN_RAMP_S, thrust0) == pytest.approx(0.5 * thrust0)


@pytest.mark.parametrize(("elapsed", "on_ground", "over"), [
    (0.0, True, True),  # the vehicle's ON_GROUND ends it at once
    (TOUCHDOWN_RAMP_S + LANDED_WAIT_S - 0.01, False, False),  # waiting for the ON_GROUND
    (TOUCHDOWN_RAMP_S + LANDED_WAIT_S, False, True),  # none came: disarm anyway
])
def test_the_touchdown_disarms_on_the_ground_or_after_its_wait(elapsed, on_ground, over):
    assert touchdown_over(elapsed, on_ground) is over


_IN_BOX = np.array([0.0, 0.0, -1.0])
_OUT_OF_BOX = np.array([0.0, 0.0, -3.5])  # above the geofence's ceiling (NED z > -3 m)


@settings(max_examples=400)
@given(phase=hst.sampled_from(Phase), silent_s=hst.floats(0.0, 3.0),
       age_s=hst.floats(0.0, 2.0) | hst.just(math.inf), disagreeing=hst.integers(0, 50),
       position=hst.sampled_from([_IN_BOX, _OUT_OF_BOX, None]),
       battery_low_s=hst.just(0.0) | hst.floats(0.0, 2 * LOW_BATTERY_S))
def test_each_failsafe_fires_when_and_only_when_its_condition_holds(
        phase, silent_s, age_s, disagreeing, position, battery_low_s):
    """In the flying phases, in this order: the link's silence, the mocap's (a disagreement if
    DISAGREEING_FRAMES frames or more that arrived in time disagreed since the newest valid one),
    the geofence, the low battery (these two in takeoff and track only)."""
    now, limits = 100.0, _CFG.flight
    seen = Verdicts(disagreeing, 0, {"position_jump": disagreeing} if disagreeing else {}, now)
    trigger = check(_CFG, phase, now, silent_s, MocapHealth(age_s, seen, 0.0), position,
                    3.1, battery_low_s)
    flying = phase in (Phase.TAKEOFF, Phase.TRACK, Phase.LAND, Phase.TOUCHDOWN)
    link_lost = flying and silent_s > _CFG.link.link_timeout_s
    mocap_lost = flying and not link_lost and age_s > limits.mocap_timeout_s
    outside = (phase in (Phase.TAKEOFF, Phase.TRACK) and not link_lost and not mocap_lost
               and position is _OUT_OF_BOX)
    low_battery = (phase in (Phase.TAKEOFF, Phase.TRACK) and not (link_lost or mocap_lost
                   or outside) and battery_low_s >= LOW_BATTERY_S)
    kind = None if trigger is None else trigger.kind
    assert (kind == "link_lost") is link_lost
    assert (kind in ("mocap_timeout", "mocap_disagreement")) is mocap_lost
    assert (kind == "geofence") is outside
    assert (kind == "low_battery") is low_battery
    if mocap_lost:
        disagreed = disagreeing >= DISAGREEING_FRAMES
        assert kind == ("mocap_disagreement" if disagreed else "mocap_timeout")
    actions = {"link_lost": Action.VEHICLE_FAILSAFE, "mocap_timeout": Action.VEHICLE_LAND_MODE,
               "mocap_disagreement": Action.VEHICLE_LAND_MODE,
               "geofence": Action.CONTROLLED_LANDING, "low_battery": Action.CONTROLLED_LANDING}
    if trigger is not None:
        assert trigger.action is actions[kind] and "\n" not in trigger.reason


@pytest.mark.parametrize(("armed", "silent_s", "since_land_s", "lost_at", "heartbeat_t", "seen"), [
    (False, 9.0, 99.0, None, None, VehicleLand.DISARMED),  # its disarm ends it, first
    (True, VEHICLE_GONE_S + 0.1, 0.0, 1.0, None, VehicleLand.SILENT),
    (True, 0.0, VEHICLE_LAND_WAIT_S + 0.1, None, 50.0, VehicleLand.TIMED_OUT),
    (True, 1.1, 1.0, None, 48.0, VehicleLand.LINK_LOST),  # over link.link_timeout_s: once
    (True, 1.1, 1.0, 49.0, 48.0, None),  # already lost
    (True, 0.1, 1.0, 49.0, 49.9, VehicleLand.LINK_BACK),  # a HEARTBEAT since the loss
    (True, 0.1, 1.0, None, 49.9, None),
])
def test_the_vehicles_own_landing_is_watched(armed, silent_s, since_land_s, lost_at,
                                             heartbeat_t, seen):
    now = 50.0
    assert vehicle_land_check(_CFG, now, armed, silent_s, heartbeat_t, now - since_land_s,
                              lost_at) is seen


def _frame(t: float, x: float) -> PoseFrame:
    return PoseFrame(t, t + 0.02, np.array([x, 0.0, -1.0]), np.eye(3),
                     np.array([1.0, 0.0, 0.0, 0.0]))


def test_frames_that_wait_are_fused_in_order_and_counted_late():
    intake = MocapIntake(_CFG.estimator, lambda *a, **k: None, clock=lambda: 0.04)
    for k in range(3):
        intake.put(_frame(0.01 * k, 0.001 * k))
    fresh = asyncio.run(intake.receive(1.0))
    assert fresh is intake.frame and fresh.t_capture == 0.02
    assert intake.late == 2 and intake.kf.t == 0.02
    assert asyncio.run(intake.receive(1e-3)) is None  # none within the period


def test_a_control_step_logs_its_row_by_name():
    sent = []

    def send(thrust, rates):
        sent.append((thrust, rates))
        return rate_setpoint(_CFG.vehicle, thrust, rates)

    step = ControlStep(_CFG, send, clock=lambda: 10.004)
    step.hold(9.0)
    frame = _frame(9.98, 0.2)
    kf = kf_init(frame.t_capture, frame.position, _CFG.estimator)
    hover = Hover((0.2, 0.0, -1.0))
    result = step.step(5.0, 10.0, frame, kf, frame, None, None, hover)
    row = dict(zip(CONTROL.columns, result.row, strict=True))
    assert (row["t"], row["t_send_s"]) == (5.0, pytest.approx(5.004))
    assert (row["t_capture_s"], row["t_receive_s"]) == (pytest.approx(4.98), pytest.approx(5.0))
    assert [row[f"p_{a}"] for a in "xyz"] == [0.2, 0.0, -1.0]
    assert row["thrust_cmd_N"] == sent[0][0] and row["h"] in (-1.0, 1.0)
    assert step.latency.count == 1 and len(step.history) == 2


@pytest.mark.parametrize(("h", "shown"), [(1, "h=+1"), (-1.0, "h=-1"), (math.nan, "h= -")])
def test_the_status_line_shows_h_and_a_dash_for_a_law_without_one(h, shown):
    """The baselines (controller.kind geometric, cascade) log h as NaN."""
    line = status_line(Status("track", 12.0, 0.034, h, 100.0, 180.0, 0.45, "OFFBOARD"))
    assert line.split() == ["track", "t=", "12.0s", "|e|=", "3.4cm", *shown.split(), "mocap",
                            "100.0Hz", "link", "180.0msg/s", "loop", "0.45ms", "OFFBOARD"]


def test_no_class_of_the_flight_is_over_150_lines():
    """Issue 10: the flight split into parts that each fit on a page or two."""
    sizes = {f"{path.name}:{node.name}": node.end_lineno - node.lineno + 1
             for path in sorted(Path("gcs_hybrid/flight").glob("*.py"))
             for node in ast.walk(ast.parse(path.read_text()))
             if isinstance(node, ast.ClassDef)}
    assert {name: n for name, n in sizes.items() if n > 150} == {}



def test_the_loops_heap_is_frozen_for_the_block_and_given_back():
    """What exists when a loop starts is out of the collector's scans while it runs (its full
    collections scan only what it keeps), and back in them after."""
    kept = [[] for _ in range(1000)]  # lists: objects the collector tracks
    with frozen_heap():
        assert gc.get_freeze_count() >= len(kept)
        assert gc.get_count()[2] == 0  # collected just before the freeze
    assert gc.get_freeze_count() == 0
