"""Failsafes that watch the vehicle (issue 19, item 2), their pure parts: the frozen tracker's two
signs, the vehicle taken from the station (disarm, mode, reboot, a second sender seen in the
setpoint echo), the geofence on the predicted position, the exit status that names them, the
offboard-loss timeout set on the vehicle (and the SITL vehicle's parameter). The flights that
show each against the SITL vehicle are tests/test_vehicle_watch_sitl.py's."""

from __future__ import annotations

import asyncio
import io
import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hst
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import LinkConfig, config_from_dict, load_config
from gcs_hybrid.errors import LinkError
from gcs_hybrid.estimation.actuator_model import ActuatorState
from gcs_hybrid.estimation.command_history import CommandHistory
from gcs_hybrid.estimation.kalman import kf_init
from gcs_hybrid.flight.context import Connections
from gcs_hybrid.flight.ending import EXIT_FAILSAFE, EXIT_VEHICLE_TAKEN, Failsafe, flight_ending
from gcs_hybrid.flight.failsafes import Action, VehicleLand, check, vehicle_land_check
from gcs_hybrid.flight.flight import Flight, flight_config
from gcs_hybrid.flight.mocap_health import MocapHealth
from gcs_hybrid.flight.phases import FLYING, Phase
from gcs_hybrid.flight.taken import TAKEN, Reported, taken
from gcs_hybrid.flight.watch import VehicleWatch
from gcs_hybrid.mavlink.autopilot import offboard_loss_param
from gcs_hybrid.mavlink.commands import Commander
from gcs_hybrid.mavlink.echo import ECHO_WINDOW_S, SetpointEcho, echoes
from gcs_hybrid.mavlink.vehicle_state import BOOT_CONFIRM, BOOT_SLACK_S, VehicleTelemetry
from gcs_hybrid.mocap.frozen import FrozenParams, FrozenWatch, Sample
from gcs_hybrid.mocap.mavlink_source import PoseFrame
from gcs_hybrid.mocap.verdicts import Verdicts
from sitl_plant.params import COM_OF_LOSS_T, handle_param
from sitl_plant.px4_state import Px4State

#: A mocap stream in good health: the newest valid frame 10 ms old, nothing rejected.
_FRESH = MocapHealth(0.01, Verdicts(), 0.01)
_CFG = flight_config(load_config("config/scenarios/sitl_paper.yaml"))
RATE_HZ = 100.0
NOISE_M = 0.0005
#: The thresholds under test (those of a flight: frozen_params(0.5 mm, floor at 0)).
PARAMS = FrozenParams(hold_s=0.1, still_m=6.0 * math.sqrt(3.0) * NOISE_M, move_m=0.03,
                      floor_z_m=0.0, floor_band_m=0.05)
Q = np.array([1.0, 0.0, 0.0, 0.0])


def _sample(t: float, p, v=(0.0, 0.0, 0.0), q=Q) -> Sample:
    return Sample(t, np.array(p, dtype=float), np.array(q, dtype=float), np.eye(3),
                  np.array(v, dtype=float))


def _kinematic(sample: Sample, t: float) -> np.ndarray:
    """The prediction of a vehicle that keeps its velocity (the oracle's, not the flight's)."""
    return sample.position + sample.velocity * (t - sample.t)


def _first_frozen(samples, predict=_kinematic) -> float | None:
    watch = FrozenWatch(PARAMS)
    for s in samples:
        if watch.see(s, predict) is not None:
            return s.t
    return None


_POSITIONS = hst.tuples(hst.floats(-3.0, 3.0), hst.floats(-3.0, 3.0), hst.floats(-2.5, -0.2))


@settings(max_examples=60)
@given(p=_POSITIONS, live=hst.integers(1, 30), seed=hst.integers(0, 2**16))
def test_a_pose_repeated_bit_for_bit_is_frozen_once_it_has_lasted_hold_s(p, live, seed):
    """A tracker whose solution froze: its last live pose repeated with advancing stamps."""
    rng = np.random.default_rng(seed)
    frames = [_sample(k / RATE_HZ, np.array(p) + NOISE_M * rng.standard_normal(3))
              for k in range(live)]
    last = frames[-1]
    frames += [_sample((live + k) / RATE_HZ, last.position) for k in range(30)]
    flagged = _first_frozen(frames)
    # The frame captured hold_s after the last live one.
    assert flagged == pytest.approx(last.t + PARAMS.hold_s)


@settings(max_examples=60)
@given(p=_POSITIONS, v=hst.tuples(*[hst.floats(-2.0, 2.0)] * 3), seed=hst.integers(0, 2**16))
def test_a_live_stream_moving_as_predicted_is_never_frozen(p, v, seed):
    """Noise on every frame, the vehicle where the prediction says (at rest, or moving)."""
    rng = np.random.default_rng(seed)
    frames = [_sample(t, np.array(p) + np.array(v) * t + NOISE_M * rng.standard_normal(3), v)
              for t in np.arange(100) / RATE_HZ]
    assert _first_frozen(frames) is None


@given(seed=hst.integers(0, 2**16), speed=hst.floats(0.4, 3.0),
       axis=hst.sampled_from([(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0)]))
def test_a_still_pose_is_frozen_while_the_commands_say_move(seed, speed, axis):
    """A tracker that goes on adding noise to a frozen pose: only the prediction tells."""
    rng = np.random.default_rng(seed)
    v = speed * np.array(axis)
    frames = [_sample(t, np.array([0.0, 1.0, -1.0]) + NOISE_M * rng.standard_normal(3), v)
              for t in np.arange(40) / RATE_HZ]
    flagged = _first_frozen(frames)
    # Predicted to move more than move_m over hold_s: flagged as soon as hold_s has passed.
    assert flagged == pytest.approx(PARAMS.hold_s)


def test_a_still_pose_is_not_frozen_against_a_predicted_descent_or_a_small_motion():
    rng = np.random.default_rng(3)

    def still(v) -> list[Sample]:
        return [_sample(t, np.array([0.0, 1.0, -1.0]) + NOISE_M * rng.standard_normal(3), v)
                for t in np.arange(40) / RATE_HZ]

    assert _first_frozen(still((0.0, 0.0, 3.0))) is None  # NED: falling (something below)
    assert _first_frozen(still((0.25, 0.0, 0.0))) is None  # 2.5 cm in 0.1 s: not move_m


def test_on_the_floor_a_body_at_rest_is_not_frozen_but_a_commanded_climb_still_counts():
    """Within floor_band_m of the floor a noise-free tracker repeats a resting body's pose, and
    the velocity of a vehicle that has just hit the floor is taken as zero."""
    on_floor = [_sample(t, (0.0, 1.0, -0.01), v=(0.0, 0.0, -0.9))
                for t in np.arange(40) / RATE_HZ]
    assert _first_frozen(on_floor) is None  # repeated, and an impact's velocity: not frozen

    def climbing(sample: Sample, t: float) -> np.ndarray:  # the commands lift it, from rest
        return sample.position + np.array([0.0, 0.0, -0.5]) * (t - sample.t)

    assert _first_frozen(on_floor, climbing) == pytest.approx(PARAMS.hold_s)


# -- the vehicle taken from the station ---------------------------------------------------------

_ARMED_OFFBOARD = Reported(True, "OFFBOARD")


@pytest.mark.parametrize(("phase", "reported", "disarming", "kind"), [
    (Phase.TRACK, _ARMED_OFFBOARD, False, None),
    (Phase.TRACK, Reported(False, "OFFBOARD"), False, "vehicle_disarmed"),
    (Phase.TRACK, Reported(False, "OFFBOARD"), True, None),  # the station's own disarm
    (Phase.TOUCHDOWN, Reported(False, "OFFBOARD"), False, None),  # the touchdown's end
    (Phase.LAND, Reported(True, "POSCTL"), False, "mode_change"),
    (Phase.TOUCHDOWN, Reported(True, "AUTO.LAND"), False, "mode_change"),
    (Phase.TAKEOFF, Reported(False, "POSCTL", rebooted_t=12.0), False, "vehicle_rebooted"),
    (Phase.TAKEOFF, Reported(True, "OFFBOARD", rebooted_t=9.0), False, None),  # before takeoff
    (Phase.TRACK, Reported(True, "OFFBOARD", None, 12.0, "thrust 0", True), False,
     "second_sender"),
    (Phase.TRACK, Reported(True, "OFFBOARD", None, 12.0, "thrust 0", False), False, None),
    (Phase.TRACK, Reported(True, "OFFBOARD", None, 9.0, "thrust 0", True), False, None),
    (Phase.TRACK, Reported(False, "OFFBOARD", None, 12.0, "thrust 0", True), False,
     "vehicle_disarmed"),  # the echo differs because it is disarmed: named so
    (Phase.VEHICLE_LAND, Reported(False, "AUTO.LAND"), False, None),
    (Phase.ARMING, Reported(False, "POSCTL"), False, None),
])
def test_the_vehicle_taken_from_the_station_is_named_for_what_it_reports(
        phase, reported, disarming, kind):
    trigger = taken(phase, 10.0, "OFFBOARD", reported, disarming)
    assert (None if trigger is None else trigger.kind) == kind
    actions = {"vehicle_disarmed": Action.END, "vehicle_rebooted": Action.END,
               "mode_change": Action.HAND_OVER, "second_sender": Action.VEHICLE_LAND_MODE}
    if trigger is not None:
        assert trigger.action is actions[kind] and trigger.kind in TAKEN
    assert trigger is None or phase in FLYING


def test_a_restart_while_the_vehicle_lands_itself_is_named_and_ends_the_flight(tmp_path):
    """A restart is silence first (link_lost: the vehicle lands itself), then a vehicle heard
    again, disarmed, its boot time back: named vehicle_rebooted, not "disarmed after its
    landing"."""
    flight = Flight(load_config("config/scenarios/sitl_paper.yaml"), tmp_path, io.StringIO())
    state = SimpleNamespace(armed=False, mode="POSCTL", heartbeat_t=20.0, rebooted_t=20.0,
                            landed_state=mavlink.MAV_LANDED_STATE_ON_GROUND, battery_v=None,
                            battery_t=None)
    link = SimpleNamespace(last_heard=20.0, mav=mavlink.MAVLink(None), send=lambda msg: None)
    flight.attach(Connections(link, SimpleNamespace(state=state), None, None,
                              SimpleNamespace(stats=SimpleNamespace(rejected={}))), task=None)
    flight.course.t_takeoff = 5.0 - flight.ctx.t_start  # run time of a takeoff at clock 5 s
    flight.phases.phase = Phase.VEHICLE_LAND
    flight.response.failsafes.append(Failsafe("link_lost", Action.VEHICLE_FAILSAFE, 10.0))
    asyncio.run(flight.response.check(20.0))
    flight.log.close(None)
    assert [f.kind for f in flight.response.failsafes] == ["link_lost", "vehicle_rebooted"]
    assert flight.phases.phase is Phase.DISARMED and flight.response.done.is_set()
    assert flight_ending(flight.response.failsafes, "disarmed").exit_status == EXIT_VEHICLE_TAKEN


def test_a_vehicle_taken_from_the_station_ends_the_flight_with_its_own_exit_status():
    geofence = Failsafe("geofence", "controlled landing", 3.0)
    for kind in sorted(TAKEN):
        taken_from = Failsafe(kind, "x", 5.0)
        ending = flight_ending([taken_from], "disarmed")
        assert ending.exit_status == EXIT_VEHICLE_TAKEN and kind in ending.text
        assert flight_ending([geofence, taken_from], "disarmed").exit_status == EXIT_VEHICLE_TAKEN
    assert flight_ending([geofence], "disarmed").exit_status == EXIT_FAILSAFE
    assert EXIT_VEHICLE_TAKEN not in (0, 1, 2, EXIT_FAILSAFE)


@pytest.mark.parametrize(("handed_over", "on_ground", "seen"), [
    (True, True, VehicleLand.ON_GROUND),
    (True, False, None),
    (False, True, None),  # the vehicle's own landing: its disarm ends it
])
def test_a_vehicle_handed_over_is_no_longer_the_flights_once_on_the_ground(
        handed_over, on_ground, seen):
    assert vehicle_land_check(_CFG, 50.0, True, 0.1, 49.9, 45.0, None, handed_over,
                              on_ground) is seen


# -- the geofence, measured and predicted ---------------------------------------------------------

_LO, _HI = np.array(_CFG.flight.geofence_min_m), np.array(_CFG.flight.geofence_max_m)


@pytest.mark.parametrize("axis", range(3))
@pytest.mark.parametrize("face", ["min", "max"])
@pytest.mark.parametrize("which", ["position", "predicted"])
def test_the_geofence_judges_the_predicted_position_as_the_measured_one(axis, face, which):
    """Each face, 1 cm inside and 1 cm outside, on either point."""
    centre = 0.5 * (_LO + _HI)
    for offset, outside in ((-0.01, False), (0.01, True)):
        point = centre.copy()
        point[axis] = _LO[axis] - offset if face == "min" else _HI[axis] + offset
        position, predicted = (point, centre) if which == "position" else (centre, point)
        trigger = check(_CFG, Phase.TRACK, 100.0, 0.0, _FRESH, position, 3.9, 0.0,
                        predicted=predicted)
        assert (trigger is not None) is outside
        if outside:
            assert trigger.kind == "geofence" and trigger.reason.startswith(
                "predicted position" if which == "predicted" else "position")


def _watch_over(position, velocity, thrust_N: float) -> VehicleWatch:
    """A flight's watch whose newest frame (at clock time 10 s) is at ``position`` [m, NED]
    moving at ``velocity`` [m/s], level, under a steady ``thrust_N`` [N] and no rotation."""
    kf = kf_init(10.0, np.array(position, dtype=float), _CFG.estimator)
    kf.x[1] = velocity
    frame = PoseFrame(10.0, 10.02, kf.position.copy(), np.eye(3), Q)
    state = ActuatorState(9.0, thrust_N, np.zeros(3), thrust_N, np.zeros(3))
    ctx = SimpleNamespace(cfg=_CFG)
    conn = SimpleNamespace(echo=None, telemetry=SimpleNamespace(state=SimpleNamespace(
        armed=True, mode="OFFBOARD", rebooted_t=None, battery_v=3.9)))
    intake = SimpleNamespace(frame=frame, kf=kf)
    history = CommandHistory(1, _CFG.vehicle)
    history.append(state)
    return VehicleWatch(ctx, conn, intake, SimpleNamespace(history=history))


def test_the_geofence_sees_a_vehicle_flown_on_prediction_cross_it_before_its_last_frame():
    """Frames stopped 0.3 s ago (within flight.mocap_timeout_s: flown on prediction) 0.4 m
    inside the wall at x = 4 m, the vehicle going 2 m/s at it: it is 0.2 m beyond by now."""
    hover = _CFG.vehicle.mass_kg * _CFG.vehicle.gravity_m_s2
    watch = _watch_over((_HI[0] - 0.4, 0.0, -1.0), (2.0, 0.0, 0.0), hover)
    assert watch.predicted(10.3)[0] == pytest.approx(_HI[0] + 0.2)
    trigger = watch.trigger(Phase.TRACK, 10.3, 0.0, _FRESH, 5.0, False, 0.0)
    assert trigger.kind == "geofence" and trigger.reason.startswith("predicted position")


def test_the_predicted_position_stops_at_the_floor():
    """At rest on the floor, motors idle: the model alone would drop it 0.44 m below in 0.3 s
    (past the fence's 0.5 m under the floor by 0.6 s), the floor holds it."""
    watch = _watch_over((0.0, 1.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    assert watch.predicted(10.6)[2] == _CFG.flight.floor_z_m
    assert watch.trigger(Phase.TAKEOFF, 10.3, 0.0, _FRESH, 5.0, False, 0.0) is None


def test_a_frozen_sign_is_the_mocap_frozen_failsafe_the_vehicles_land():
    trigger = check(_CFG, Phase.TRACK, 100.0, 0.0, _FRESH, _LO + 1.0, 3.9, 0.0,
                    frozen="the same pose repeated")
    assert (trigger.kind, trigger.action) == ("mocap_frozen", Action.VEHICLE_LAND_MODE)
    assert "the same pose repeated" in trigger.reason


# -- the vehicle's reports: its echo, its restarts ------------------------------------------------

class _Link:
    """What the plugins use of the ground station's link: ``subscribe``, ``clock``, ``cfg``,
    ``mav`` and ``send`` (recorded)."""

    def __init__(self) -> None:
        self.handlers: dict = {}
        self.cfg = LinkConfig()
        self.now = 0.0
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.sent: list = []

    def subscribe(self, msg_type: str, handler) -> None:
        self.handlers.setdefault(msg_type, []).append(handler)

    def clock(self) -> float:
        return self.now

    def send(self, msg) -> None:
        self.sent.append(msg)

    def hear(self, msg) -> list:
        tx = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        [parsed] = mavlink.MAVLink(None).parse_buffer(bytes(msg.pack(tx)))
        return [handler(parsed) for handler in self.handlers[msg.get_type()]]


def _echo(thrust: float, rates=(0.0, 0.0, 0.0)) -> mavlink.MAVLink_attitude_target_message:
    return mavlink.MAVLink_attitude_target_message(
        0, mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE, [1.0, 0.0, 0.0, 0.0], *rates, thrust)


_HEARTBEAT = mavlink.MAVLink_heartbeat_message(
    mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4,
    mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6 << 16,
    mavlink.MAV_STATE_ACTIVE, 3)


def test_an_echo_of_rates_sent_matches_and_another_is_foreign_and_asks_a_heartbeat():
    link = _Link()
    foreign: list[str] = []
    echo = SetpointEcho(link, foreign.append)
    echo.sent(np.array([0.1, -0.2, 0.3]))
    link.hear(_echo(0.0))
    assert echo.foreign_t is None  # not watching: before the takeoff
    echo.watching = True
    link.now = 0.3
    echo.sent(np.array([0.1, -0.2, 0.31]))
    link.hear(_echo(0.57, (0.1, -0.2, 0.3)))  # the older one, still held by the vehicle
    link.hear(_echo(0.0, (0.1, -0.2, 0.31)))  # PX4's thrust (a stale attitude setpoint's)
    assert echo.foreign_t is None and link.sent == []
    link.hear(_echo(0.57, (0.1, -0.2, 0.302)))  # no setpoint sent had this yaw rate
    assert echo.foreign_t == 0.3 and not echo.answered and len(foreign) == 1
    [request] = link.sent
    assert (request.command, request.param1) == (mavlink.MAV_CMD_REQUEST_MESSAGE,
                                                 mavlink.MAVLINK_MSG_ID_HEARTBEAT)
    link.hear(_HEARTBEAT)
    assert echo.answered
    link.now = 0.3 + ECHO_WINDOW_S + 0.01  # the setpoints sent are too old to be held now
    link.hear(_echo(0.58, (0.1, -0.2, 0.31)))
    assert echo.foreign_t == link.now and not echo.answered
    assert echo.echoes == 4


def test_only_an_autopilot_whose_attitude_target_echoes_the_rates_is_compared():
    assert echoes("px4")
    assert not echoes("ardupilot")  # its attitude controller's shaped target


@settings(max_examples=50)
@given(uptime_s=hst.floats(5.0, 1e5), spurious_ms=hst.integers(0, 2**32 - 1),
       jitter_s=hst.floats(0.0, 0.9 * BOOT_SLACK_S))
def test_a_boot_time_that_goes_back_for_good_is_a_restart_and_one_stray_stamp_is_not(
        uptime_s, spurious_ms, jitter_s):
    """The vehicle at 50 Hz on its boot timeline, received late by up to ``jitter_s``; one
    ATTITUDE with any time stamp (garbled, forged) among them; then a restart: its boot time
    back to 0 while the ground station's clock runs on."""
    link = _Link()
    changes: list = []
    telemetry = VehicleTelemetry(link, "px4", lambda kind, data: changes.append(kind))

    def attitude(boot_s: float, now: float) -> None:
        link.now = now
        link.hear(mavlink.MAVLink_attitude_message(round(1e3 * boot_s) % 2**32, 0.0, 0.0, 0.0,
                                                   0.0, 0.0, 0.0))

    rng = np.random.default_rng(spurious_ms)
    t0 = 100.0  # the ground station's clock at the vehicle's time uptime_s
    for k in range(100):
        attitude(uptime_s + 0.02 * k, t0 + 0.02 * k + jitter_s * rng.random())
        if k == 50:
            attitude(spurious_ms * 1e-3, t0 + 0.02 * k)
    assert telemetry.state.rebooted_t is None and changes == []
    restart = t0 + 10.0  # back after 8 s of silence, booted 3 s ago
    for k in range(BOOT_CONFIRM):
        attitude(3.0 + 0.02 * k, restart + 0.02 * k)
    assert telemetry.state.rebooted_t == restart + 0.02 * (BOOT_CONFIRM - 1)
    assert changes == ["reboot"]


def test_an_outage_is_not_a_restart():
    link = _Link()
    telemetry = VehicleTelemetry(link, "px4")
    for now, boot_s in ((1.0, 61.0), (1.02, 61.02), (4.5, 64.5), (4.52, 64.52), (4.54, 64.54)):
        link.now = now
        link.hear(mavlink.MAVLink_attitude_message(round(1e3 * boot_s), 0.0, 0.0, 0.0, 0.0, 0.0,
                                                   0.0))
    assert telemetry.state.rebooted_t is None


# -- the offboard-loss timeout set on the vehicle -------------------------------------------------

class _Params:
    """A link to a vehicle whose parameters answer PARAM_SET with PARAM_VALUE (the SITL
    vehicle's :func:`sitl_plant.params.handle_param`), or never (``answers`` False)."""

    def __init__(self, answers: bool) -> None:
        self.cfg = config_from_dict({}, {"link.command_timeout_s": 0.01}).link
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.px4 = Px4State(1.0, landed=True)
        self.answers, self.replies, self.tries = answers, [], 0

    def send(self, msg) -> None:
        self.tries += 1
        [parsed] = mavlink.MAVLink(None).parse_buffer(bytes(msg.pack(self.mav)))
        if self.answers:
            self.replies = handle_param(self.px4, parsed)[1]

    async def wait_for(self, msg_type: str, predicate, timeout: float):
        await asyncio.sleep(0)
        tx = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        for reply in self.replies:
            [parsed] = mavlink.MAVLink(None).parse_buffer(bytes(reply.pack(tx)))
            if predicate(parsed):
                return parsed
        return None


def test_the_offboard_loss_timeout_is_set_on_the_vehicle_and_confirmed():
    assert offboard_loss_param("px4") == COM_OF_LOSS_T
    assert offboard_loss_param("ardupilot") == "GUID_TIMEOUT"
    link = _Params(answers=True)
    asyncio.run(Commander(link, None).set_param(COM_OF_LOSS_T, 0.6))
    assert link.px4.offboard_loss_timeout_s == pytest.approx(0.6) and link.tries == 1
    silent = _Params(answers=False)
    with pytest.raises(LinkError, match="COM_OF_LOSS_T: not set to 0.6 after 3 tries"):
        asyncio.run(Commander(silent, None).set_param(COM_OF_LOSS_T, 0.6))
    assert silent.tries == 3


def _param_set(name: str, value: float, kind: int = mavlink.MAV_PARAM_TYPE_REAL32):
    return mavlink.MAVLink_param_set_message(1, 1, name.encode(), value, kind)


def test_the_sitl_vehicle_sets_and_reports_its_offboard_loss_timeout_and_nothing_else():
    px4 = Px4State(1.0, landed=True)
    assert handle_param(px4, _param_set("COM_OF_LOSS_T", 0.25))[0] is None
    assert px4.offboard_loss_timeout_s == 0.25
    reason, [value] = handle_param(px4, mavlink.MAVLink_param_request_read_message(
        1, 1, b"COM_OF_LOSS_T", -1))
    assert reason is None and value.param_value == 0.25
    for bad in (-1.0, 61.0, math.nan):
        assert handle_param(px4, _param_set("COM_OF_LOSS_T", bad))[0] == "out_of_range"
    assert handle_param(px4, _param_set("COM_OF_LOSS_T", 2.0, mavlink.MAV_PARAM_TYPE_INT32))[
        0] == "out_of_range"
    assert handle_param(px4, _param_set("MPC_XY_P", 1.0)) == ("unknown_param", [])
    assert px4.offboard_loss_timeout_s == 0.25
