"""The SITL vehicle's pure parts, without sockets or clocks: PX4 commander semantics (offboard
and data-link loss, position aiding), setpoint and forwarded-mocap validation, thrust map,
autoland (flown in-process against the plant model), mocap output frames, link faults, datagram
accounting, wind, tlog format, deadline statistics, config keys."""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import (
    Config,
    ConfigError,
    LinkFaultConfig,
    MocapConfig,
    PlantConfig,
    VehicleConfig,
    WindConfig,
    config_from_dict,
)
from gcs_hybrid.mavlink.frames import decode_datagram
from gcs_hybrid.mavlink.setpoints import thrust_newtons
from gcs_hybrid.mocap.forward import odometry, vision_position_estimate
from gcs_hybrid.mocap.frames import FRAMES, frame_conversion
from gcs_hybrid.rotations import euler_zyx_to_matrix, quat_from_matrix, quat_to_matrix
from gcs_hybrid.runlog.tlog import TlogWriter
from gcs_hybrid.sim.dynamics import PlantState, RateCommand, RatePlant, make_plant
from gcs_hybrid.sim.mocap import MocapFrame
from gcs_hybrid.sim.wind import Wind
from sitl_plant.commands import (
    MOTORS_OFF,
    RejectedInputError,
    land_command,
    setpoint_from_attitude_target,
    stopping_point,
)
from sitl_plant.input_handler import InputHandler
from sitl_plant.mavlink_io import DelayLine, InputCounts
from sitl_plant.mocap_stream import MocapStream, att_pos_mocap, to_output_frame
from sitl_plant.px4_state import (
    AUTO_LAND,
    LANDED_HOLD_S,
    LANDED_MAX_THROTTLE,
    OFFBOARD,
    POSCTL,
    FlightMode,
    LandedState,
    Motors,
    PositionAiding,
    Px4State,
    Result,
)
from sitl_plant.realtime import DeadlineStats
from sitl_plant.telemetry import Snapshot, StreamEncoder

VEHICLE = VehicleConfig()


def stream_setpoints(px4: Px4State, t0: float, t1: float, rate_hz: float) -> None:
    for t in np.arange(t0, t1, 1.0 / rate_hz):
        px4.on_setpoint(float(t))


# -- PX4 commander ---------------------------------------------------------------------------

def test_custom_mode_puts_the_main_mode_in_bits_16_to_23_and_the_sub_mode_above() -> None:
    assert OFFBOARD.custom_mode == 6 << 16
    assert AUTO_LAND.custom_mode == (4 << 16) | (6 << 24)
    assert FlightMode.from_custom_mode(AUTO_LAND.custom_mode) == AUTO_LAND
    assert AUTO_LAND.name == "AUTO.LAND" and POSCTL.name == "POSCTL"


def test_offboard_needs_a_stream_faster_than_2_hz_for_a_second() -> None:
    px4 = Px4State(1.0, landed=True)
    assert px4.request_mode(0.0, OFFBOARD).result == Result.DENIED
    stream_setpoints(px4, 0.0, 0.9, 10.0)
    assert px4.request_mode(0.9, OFFBOARD).result == Result.DENIED
    slow = Px4State(1.0, landed=True)
    stream_setpoints(slow, 0.0, 3.0, 1.9)  # gaps of 0.53 s: not > 2 Hz
    assert slow.request_mode(2.7, OFFBOARD).result == Result.DENIED
    stream_setpoints(px4, 0.9, 1.1, 10.0)
    decision = px4.request_mode(1.1, OFFBOARD)
    assert decision.result == Result.ACCEPTED and px4.mode == OFFBOARD


def test_a_denied_offboard_request_says_why() -> None:
    decision = Px4State(1.0, landed=True).request_mode(0.0, OFFBOARD)
    assert decision.text is not None and "Offboard" in decision.text


def test_offboard_loss_switches_to_land_after_the_timeout_and_touchdown_disarms() -> None:
    px4 = Px4State(1.0, landed=True)
    px4.request_arm(0.0, True, False)
    stream_setpoints(px4, 0.0, 2.0, 50.0)
    px4.request_mode(2.0, OFFBOARD)
    px4.update(2.5, touching_floor=False, throttle=0.5)
    assert px4.motors() == Motors.OFFBOARD and px4.landed_state == LandedState.IN_AIR
    last = px4.setpoints.last
    px4.update(last + 0.99, touching_floor=False, throttle=0.5)
    assert px4.mode == OFFBOARD
    px4.update(last + 1.01, touching_floor=False, throttle=0.5)
    assert px4.mode == AUTO_LAND and px4.motors() == Motors.LAND
    assert px4.landed_state == LandedState.LANDING and px4.offboard_losses == [last + 1.01]
    px4.update(5.0, touching_floor=True, throttle=0.0)
    assert px4.armed  # the land detector waits before calling it landed
    px4.update(5.0 + LANDED_HOLD_S - 0.01, touching_floor=True, throttle=0.0)
    assert px4.armed
    px4.update(5.0 + LANDED_HOLD_S, touching_floor=True, throttle=0.0)
    assert not px4.armed and px4.motors() == Motors.OFF
    assert any("no offboard" in t for t in px4.pop_texts())


def test_a_vehicle_held_on_the_floor_at_hover_thrust_is_not_landed_until_the_throttle_is_low(
) -> None:
    """PX4's land detector without climb-rate control (OFFBOARD rates): on the floor is not
    landed while the throttle is above its minimum, and a disarm is DENIED unless forced."""
    px4 = Px4State(1.0, landed=True)
    px4.request_arm(0.0, True, False)
    stream_setpoints(px4, 0.0, 20.0, 50.0)
    px4.request_mode(2.0, OFFBOARD)
    px4.update(2.5, touching_floor=False, throttle=0.5)  # took off
    for t in np.arange(5.0, 15.0, 0.01):  # back on the floor at hover thrust for 10 s
        px4.update(float(t), touching_floor=True, throttle=0.5)
    assert px4.landed_state == LandedState.IN_AIR
    assert px4.request_arm(15.0, False, False).result == Result.DENIED
    for t in np.arange(15.0, 15.0 + LANDED_HOLD_S, 0.01):  # the throttle at its limit
        px4.update(float(t), touching_floor=True, throttle=LANDED_MAX_THROTTLE)
    assert px4.landed_state == LandedState.IN_AIR  # not yet LANDED_HOLD_S
    px4.update(15.0 + LANDED_HOLD_S, touching_floor=True, throttle=LANDED_MAX_THROTTLE)
    assert px4.landed_state == LandedState.ON_GROUND
    assert px4.request_arm(15.0 + LANDED_HOLD_S, False, False).result == Result.ACCEPTED


def heartbeats(px4: Px4State, t0: float, t1: float) -> None:
    """A ground station's 1 Hz HEARTBEAT from t0 to t1 (inclusive)."""
    for t in np.arange(t0, t1 + 1e-9, 1.0):
        px4.on_gcs_heartbeat(float(t))


def test_no_gcs_heartbeat_for_the_timeout_lands_a_vehicle_in_the_air() -> None:
    """COM_DL_LOSS_T: even with setpoints still streaming (a companion computer), a ground
    station silent for gcs_timeout_s switches to AUTO.LAND; its return is reported."""
    px4 = Px4State(1.0, landed=True, gcs_timeout_s=2.0)
    heartbeats(px4, 0.0, 3.0)
    px4.request_arm(0.0, True, False)
    stream_setpoints(px4, 0.0, 10.0, 50.0)
    px4.request_mode(2.0, OFFBOARD)
    px4.update(2.5, touching_floor=False, throttle=0.5)
    px4.update(4.99, touching_floor=False, throttle=0.5)
    assert px4.mode == OFFBOARD and px4.gcs_losses == []
    px4.update(5.01, touching_floor=False, throttle=0.5)
    assert px4.mode == AUTO_LAND and px4.motors() == Motors.LAND and px4.gcs_losses == [5.01]
    assert px4.offboard_losses == []
    assert any("ground station lost" in t for t in px4.pop_texts())
    px4.update(5.5, touching_floor=False, throttle=0.5)
    assert px4.gcs_losses == [5.01] and px4.pop_texts() == []  # once per loss
    px4.on_gcs_heartbeat(6.0)
    assert px4.pop_texts() == ["Data link regained"]


def test_no_gcs_heartbeat_on_the_ground_leaves_a_disarmed_vehicle_as_it_is() -> None:
    px4 = Px4State(1.0, landed=True, gcs_timeout_s=2.0)
    heartbeats(px4, 0.0, 1.0)
    px4.update(10.0, touching_floor=True, throttle=0.0)
    assert px4.mode == POSCTL and not px4.armed and px4.motors() == Motors.OFF
    assert not any("Failsafe" in t for t in px4.pop_texts())


def test_no_gcs_heartbeat_disarms_a_vehicle_armed_on_the_ground() -> None:
    """The landing failsafe on the floor: the land detector disarms at once."""
    px4 = Px4State(1.0, landed=True, gcs_timeout_s=2.0)
    heartbeats(px4, 0.0, 1.0)
    px4.request_arm(1.0, True, False)
    px4.update(3.01, touching_floor=True, throttle=0.0)
    assert px4.mode == AUTO_LAND and not px4.armed


def test_without_a_gcs_heartbeat_nothing_is_lost_in_the_air() -> None:
    """PX4 counts data-link loss only once a ground station was heard."""
    px4 = Px4State(1.0, landed=False, gcs_timeout_s=2.0)
    px4.request_arm(0.0, True, False)
    px4.request_mode(0.0, AUTO_LAND)
    px4.update(30.0, touching_floor=False, throttle=0.5)
    assert px4.gcs_losses == [] and px4.armed


def test_the_plant_is_to_exit_once_its_ground_station_is_gone_and_it_is_disarmed_on_the_floor(
) -> None:
    never_came = Px4State(1.0, landed=True, t0=100.0, gcs_timeout_s=2.0)
    never_came.update(101.99, touching_floor=True, throttle=0.0)
    assert never_came.exit_reason(101.99) is None  # measured from the start
    never_came.update(102.01, touching_floor=True, throttle=0.0)
    assert "no GCS HEARTBEAT for 2 s" in never_came.exit_reason(102.01)
    went = Px4State(1.0, landed=True, t0=100.0, gcs_timeout_s=2.0)
    heartbeats(went, 100.0, 105.0)
    went.update(106.99, touching_floor=True, throttle=0.0)
    assert went.exit_reason(106.99) is None  # measured from the last HEARTBEAT
    went.update(107.01, touching_floor=True, throttle=0.0)
    assert went.exit_reason(107.01) is not None
    armed = Px4State(1.0, landed=False, gcs_timeout_s=2.0)
    armed.request_arm(0.0, True, False)
    armed.request_mode(0.0, AUTO_LAND)
    armed.update(10.0, touching_floor=False, throttle=0.5)
    assert armed.exit_reason(10.0) is None  # still flying: the vehicle lands first
    lost = Px4State(1.0, landed=True, gcs_timeout_s=math.inf)
    lost.request_arm(0.0, True, False)
    stream_setpoints(lost, 0.0, 2.0, 50.0)
    lost.request_mode(2.0, OFFBOARD)
    lost.update(2.5, touching_floor=False, throttle=0.5)
    lost.update(3.5, touching_floor=False, throttle=0.5)
    assert lost.exit_reason(3.5) is None
    lost.update(5.0, touching_floor=True, throttle=0.0)
    lost.update(5.0 + LANDED_HOLD_S, touching_floor=True, throttle=0.0)
    assert lost.exit_reason(5.0 + LANDED_HOLD_S) == "landed and disarmed after offboard loss"


def test_a_forwarded_position_is_valid_for_position_valid_s_after_the_last_one() -> None:
    aiding = PositionAiding(5.0)
    assert not aiding.valid(0.0)
    aiding.on_position(1.0)
    assert aiding.valid(1.0) and aiding.valid(6.0) and not aiding.valid(6.01)


def _telemetry() -> InputHandler:
    cfg = Config()
    px4 = Px4State(1.0, landed=True, gcs_timeout_s=cfg.plant.gcs_timeout_s,
                   position_valid_s=cfg.plant.position_valid_s)
    return InputHandler(cfg, px4, StreamEncoder(cfg, px4, 0.0, home=np.zeros(3)))


def test_forwarded_odometry_and_vision_position_give_a_position_non_finite_ones_do_not() -> None:
    """As the ground station forwards them (mocap_forward); non-finite poses and ODOMETRY in a
    frame EKF2 does not fuse are rejected, counted by reason."""
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    p, r = np.array([1.0, 2.0, -1.0]), euler_zyx_to_matrix(0.3, 0.1, 0.0)
    v = w = np.zeros(3)
    snap = Snapshot(make_plant(VEHICLE, PlantConfig()).state, MOTORS_OFF)
    tel = _telemetry()
    bad = odometry(mav, 0, np.array([math.nan, 2.0, -1.0]), r, v, w)
    assert tel.handle(1.0, bad, snap).reason == "non_finite"
    body = odometry(mav, 0, p, r, v, w)
    body.frame_id = mavlink.MAV_FRAME_BODY_FRD
    assert tel.handle(1.0, body, snap).reason == "unsupported_frame"
    bad_yaw = vision_position_estimate(mav, 0, p, r)
    bad_yaw.yaw = math.inf
    assert tel.handle(1.0, bad_yaw, snap).reason == "non_finite"
    assert not tel.px4.position.valid(1.0)
    assert tel.handle(1.0, odometry(mav, 0, p, r, v, w), snap).reason is None
    assert tel.px4.position.valid(1.0)
    assert tel.handle(9.0, vision_position_estimate(mav, 0, p, r), snap).reason is None
    assert tel.px4.position.valid(14.0) and not tel.px4.position.valid(14.1)


def test_only_a_ground_station_s_heartbeat_keeps_the_data_link() -> None:
    snap = Snapshot(make_plant(VEHICLE, PlantConfig()).state, MOTORS_OFF)
    tel = _telemetry()
    companion = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                                                  mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    assert tel.handle(1.0, companion, snap).reason is None and tel.px4.gcs_last is None
    gcs = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                            0, 0, 0, 3)
    assert tel.handle(2.0, gcs, snap).reason is None and tel.px4.gcs_last == 2.0


def test_disarming_in_the_air_is_denied_unless_forced() -> None:
    px4 = Px4State(1.0, landed=False)
    px4.request_arm(0.0, True, False)
    assert px4.request_arm(0.1, False, False).result == Result.DENIED and px4.armed
    assert px4.request_arm(0.2, False, True).result == Result.ACCEPTED and not px4.armed


def test_unknown_modes_are_unsupported() -> None:
    assert Px4State(1.0, True).request_mode(0.0, FlightMode(9)).result == Result.UNSUPPORTED


# -- setpoints, thrust map, autoland ------------------------------------------------------------

def test_the_thrust_map_takes_normalised_thrust_to_newtons() -> None:
    v = VehicleConfig(thrust_map_normalized=(0.0, 0.5, 1.0), thrust_map_fraction=(0.0, 0.3, 1.0))
    assert thrust_newtons(v, 0.5) == pytest.approx(0.3 * 1.37)
    assert thrust_newtons(v, 0.75) == pytest.approx(0.65 * 1.37)
    assert thrust_newtons(v, 1.5) == pytest.approx(1.37) and thrust_newtons(v, -1.0) == 0.0


@pytest.mark.parametrize(("target", "mask", "values", "reason"), [
    (2, 128, (0.0, 0.0, 0.0, 0.5), "other_target"),
    (1, 0, (0.0, 0.0, 0.0, 0.5), "unsupported_type_mask"),
    (1, 128 | 64, (0.0, 0.0, 0.0, 0.5), "unsupported_type_mask"),
    (1, 128, (math.nan, 0.0, 0.0, 0.5), "non_finite"),
    (1, 128, (0.0, 0.0, 0.0, math.inf), "non_finite"),
])
def test_setpoints_the_vehicle_must_ignore_are_rejected_with_a_reason(target, mask, values,
                                                                      reason) -> None:
    with pytest.raises(RejectedInputError) as exc:
        setpoint_from_attitude_target(VEHICLE, 1, target, mask, values[:3], values[3])
    assert exc.value.reason == reason


def test_a_broadcast_type_mask_128_setpoint_is_accepted() -> None:
    sp = setpoint_from_attitude_target(VEHICLE, 1, 0, 128, (0.1, -0.2, 0.3), 0.5)
    assert sp.thrust_N == pytest.approx(0.5 * 1.37) and list(sp.body_rates) == [0.1, -0.2, 0.3]


def test_autoland_levels_the_vehicle_and_descends_at_half_a_metre_per_second() -> None:
    plant = RatePlant(VEHICLE, PlantConfig(initial_position_m=(0.0, 0.0, -3.0),
                                           initial_roll_deg=20.0, initial_yaw_deg=50.0))
    for k in range(1, 401):
        plant.advance(k * 0.01, land_command(VEHICLE, plant.state, None))
    st = plant.state
    r = st.R
    assert math.degrees(math.acos(r[2, 2])) < 0.5
    assert math.degrees(math.atan2(r[1, 0], r[0, 0])) == pytest.approx(50.0, abs=2.0)
    assert st.v[2] == pytest.approx(0.5, abs=0.02)


#: AUTO.LAND with a position, flown from 1 m up at 2 m/s: the deceleration [m/s^2] the
#: vehicle must at least reach on average (the 25 deg tilt limit gives g tan 25 deg = 4.6; less
#: than half of it, as the tilt builds through the 1.5 Hz lag) ...
LAND_MIN_BRAKE_M_S2 = 2.0
#: ... how close to its stopping point it touches down [m] (measured: <= 0.04), the horizontal
#: and vertical speed it touches down at [m/s] (0.5 m/s descent) and the tilt it keeps [deg].
LAND_NEAR_STOP_M = 0.15
TOUCHDOWN_HORIZONTAL_M_S = 0.5
TOUCHDOWN_VERTICAL_M_S = 0.6
LAND_MAX_TILT_DEG = 30.0


@dataclass
class Landing:
    start: PlantState
    touchdown: PlantState  #: the last state before the floor
    max_tilt_deg: float  #: after the first 0.3 s (the initial attitude's own tilt excluded)
    max_rate_ratio: float  #: largest commanded body rate over its limit


def land_in_process(hold: bool, velocity=(2.0, 0.0, 0.0), roll_deg=0.0, pitch_deg=0.0) -> Landing:
    """AUTO.LAND flown against the plant model at 1 kHz from 1 m up (no real time), holding the
    stopping point of the start if ``hold``; until the floor (at most 10 s)."""
    plant = make_plant(VEHICLE, PlantConfig(initial_position_m=(0.0, 0.0, -1.0),
                                            initial_velocity_m_s=velocity,
                                            initial_roll_deg=roll_deg,
                                            initial_pitch_deg=pitch_deg))
    start = st = plant.state
    target = stopping_point(start) if hold else None
    max_tilt, max_ratio = 0.0, 0.0
    for k in range(1, 10_001):
        cmd = land_command(VEHICLE, st, target)
        max_ratio = max(max_ratio, float(np.max(np.abs(cmd.body_rates) / MAX_RATES)))
        nxt = plant.advance(k * 1e-3, cmd)
        if nxt.p[2] >= 0.0:
            break
        st = nxt
        if st.t > 0.3:
            max_tilt = max(max_tilt, math.degrees(math.acos(min(1.0, st.R[2, 2]))))
    return Landing(start, st, max_tilt, max_ratio)


MAX_RATES = np.asarray(VEHICLE.max_rate_rad_s)


@pytest.mark.parametrize(("velocity", "roll_deg", "pitch_deg"), [
    ((2.0, 0.0, 0.0), 0.0, 0.0),
    ((0.0, 2.0, 0.0), 25.0, 0.0),   # tilted so that it first speeds up
    ((1.4, 1.4, 0.5), 10.0, -20.0),  # descending, tilted across its path
])
def test_autoland_with_a_position_brakes_and_touches_down_at_its_stopping_point_slowly(
        velocity, roll_deg, pitch_deg) -> None:
    """D12: with a position, AUTO.LAND brakes (tilt limited) and holds its stopping point."""
    land = land_in_process(True, velocity, roll_deg, pitch_deg)
    v0 = float(np.linalg.norm(land.start.v[:2]))
    travelled = float(np.linalg.norm((land.touchdown.p - land.start.p)[:2]))
    off = float(np.linalg.norm((land.touchdown.p - stopping_point(land.start))[:2]))
    v_h = float(np.linalg.norm(land.touchdown.v[:2]))
    print(f"travelled {travelled:.3f} m, {off:.3f} m from the stopping point, touchdown "
          f"{v_h:.3f} m/s horizontal, {land.touchdown.v[2]:.3f} m/s down at "
          f"{land.touchdown.t:.2f} s, tilt <= {land.max_tilt_deg:.1f} deg")
    assert travelled <= v0 * v0 / (2.0 * LAND_MIN_BRAKE_M_S2)
    assert off <= LAND_NEAR_STOP_M
    assert v_h <= TOUCHDOWN_HORIZONTAL_M_S
    assert 0.0 < land.touchdown.v[2] <= TOUCHDOWN_VERTICAL_M_S
    assert land.max_tilt_deg <= LAND_MAX_TILT_DEG and land.max_rate_ratio <= 1.0 + 1e-12


def test_autoland_without_a_position_descends_level_and_skids_as_px4_does() -> None:
    land = land_in_process(False)
    assert land.max_tilt_deg < 0.1
    assert float(np.linalg.norm(land.touchdown.v[:2])) == pytest.approx(2.0, abs=0.01)
    assert land.touchdown.v[2] == pytest.approx(0.5, abs=0.02)


def test_the_stopping_point_lies_along_the_horizontal_velocity() -> None:
    state = PlantState(0.0, np.array([1.0, 2.0, -1.0]), np.array([3.0, -4.0, 0.5]),
                       np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3), 0.0)
    offset = stopping_point(state) - state.p
    assert offset[2] == 0.0 and offset[0] * state.v[1] == pytest.approx(offset[1] * state.v[0])
    assert np.linalg.norm(offset) == pytest.approx(25.0 / (2.0 * 2.5))


# -- mocap stream -------------------------------------------------------------------------------

def test_z_up_output_is_the_ned_pose_turned_by_pi_about_north() -> None:
    r = euler_zyx_to_matrix(0.3, 0.1, -0.2)
    frame = MocapFrame(1.0, 1.02, np.array([1.0, 2.0, -3.0]), r)
    p, q = to_output_frame(frame, "zup")
    assert list(p) == [1.0, -2.0, 3.0]
    t = np.diag([1.0, -1.0, -1.0])
    assert q == pytest.approx(quat_from_matrix(t @ r @ t))
    msg = att_pos_mocap(frame, "ned")
    assert msg.time_usec == 1_000_000 and msg.z == -3.0
    assert math.isnan(msg.covariance[0])


@pytest.mark.parametrize("output_frame", FRAMES)
def test_the_ground_stations_input_conversion_reads_each_output_frame_back_to_ned(output_frame):
    r = euler_zyx_to_matrix(0.3, 0.1, -0.2)
    frame = MocapFrame(1.0, 1.02, np.array([1.0, 2.0, -3.0]), r)
    p, q = to_output_frame(frame, output_frame)
    read = frame_conversion(output_frame)
    assert read.position(p) == pytest.approx(frame.position)
    assert quat_to_matrix(read.attitude(q)) == pytest.approx(r)


def test_mocap_frames_are_captured_on_the_grid_and_released_after_the_latency() -> None:
    stream = MocapStream(MocapConfig(rate_hz=100.0, latency_s=0.02, position_noise_m=0.0,
                                     attitude_noise_deg=0.0))
    released = []
    for k in range(1, 101):
        t = k * 0.001 * 3  # 3 ms physics steps: captures fall between them
        state = PlantState(t, np.array([t, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]),
                           np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3), 0.0)
        stream.on_step(state)
        released += [(t, f) for f in stream.due(t)]
    captures = [f.t_capture for _, f in released]
    assert captures == pytest.approx([k / 100 for k in range(1, len(captures) + 1)])
    # Released at the first step at or after t_available (to the grid's round-off, 1e-9 s).
    assert all(t >= f.t_available - 1e-9 and t - f.t_available < 0.003 for t, f in released)
    assert all(f.position[0] == pytest.approx(f.t_capture) for _, f in released)


# -- link ---------------------------------------------------------------------------------------

def test_a_delay_line_loses_the_configured_fraction_and_delays_the_rest() -> None:
    line = DelayLine(0.25, 0.05, np.random.default_rng(1))
    for k in range(4000):
        line.offer(k * 0.001, struct.pack("<H", k))
    assert line.lost / line.offered == pytest.approx(0.25, abs=0.03)
    released = [struct.unpack("<H", d)[0] for d in line.due(3.0)]
    assert released == sorted(released) and 2940 <= released[-1] <= 2950
    assert len(released) + len(line.due(10.0)) == line.offered - line.lost


def test_every_datagram_is_accounted_for_once() -> None:
    mav = mavlink.MAVLink(None, srcSystem=255)
    good = bytes(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav))
    assert decode_datagram(good).bad_reason is None
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    assert decode_datagram(bytes(bad_crc)).bad_reason == "bad_crc"
    assert decode_datagram(good[:5]).bad_reason == "truncated"
    assert decode_datagram(b"\x00\x01\x02").bad_reason == "bad_bytes"
    counts = InputCounts()
    counts.record(1, None, frames=1)
    counts.record(0, "bad_crc", frames=1)
    counts.record(0, "bad_crc", frames=3)
    counts.record(2, "frame_cap", frames=8, cut=True)  # acted on: not rejected, but cut
    assert counts.as_dict() == {"datagrams": 4, "datagrams_rejected": 2, "messages_accepted": 3,
                                "frames_read": 13, "datagrams_cut": 1,
                                "rejected": {"bad_crc": 2}}


def test_the_tlog_is_readable_by_pymavlink(tmp_path) -> None:
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    with TlogWriter(tmp_path / "link.tlog", lambda: 0.0) as log:
        for k in range(3):
            log.write(1.7e9 + k, bytes(mavlink.MAVLink_heartbeat_message(
                2, 12, 0, k, 3, 3).pack(mav)))
    raw = (tmp_path / "link.tlog").read_bytes()
    assert struct.unpack(">Q", raw[:8])[0] == 1_700_000_000_000_000
    reader = mavutil.mavlink_connection(str(tmp_path / "link.tlog"), dialect="common")
    msgs = [reader.recv_match(type="HEARTBEAT") for _ in range(3)]
    assert [m.custom_mode for m in msgs] == [0, 1, 2]
    assert msgs[2]._timestamp == pytest.approx(1.7e9 + 2)


# -- wind, real time, config ----------------------------------------------------------------------

def test_gusts_have_the_configured_spread_around_the_constant_wind() -> None:
    wind = Wind(WindConfig(velocity_m_s=(2.0, 0.0, 0.0), gust_m_s=0.5, gust_time_constant_s=0.2))
    samples = np.array([wind.velocity(k * 0.01) for k in range(1, 20001)])
    assert samples.mean(axis=0) == pytest.approx([2.0, 0.0, 0.0], abs=0.05)
    assert samples.std(axis=0) == pytest.approx([0.5] * 3, rel=0.1)
    assert wind.acceleration(200.01) == pytest.approx(0.3 * wind.velocity(200.01))


def test_an_external_acceleration_pushes_the_plant_and_none_is_the_old_behaviour() -> None:
    cfg = PlantConfig(initial_position_m=(0.0, 0.0, -5.0))
    plain, pushed = RatePlant(VEHICLE, cfg), RatePlant(VEHICLE, cfg)
    pushed.set_external_acceleration(np.array([1.0, 0.0, 0.0]))
    hover = RateCommand(VEHICLE.mass_kg * VEHICLE.gravity_m_s2, np.zeros(3))
    a, b = plain.advance(1.0, hover), pushed.advance(1.0, hover)
    assert b.p[0] - a.p[0] == pytest.approx(0.5, rel=1e-6)
    pushed.set_external_acceleration(None)
    with pytest.raises(ValueError, match="accel_m_s2"):
        pushed.set_external_acceleration(np.array([math.nan, 0.0, 0.0]))


def test_deadline_stats_count_steps_later_than_one_period_as_misses() -> None:
    stats = DeadlineStats(0.001)
    for lateness in (0.0001, 0.0009, 0.0011, 0.005):
        stats.record(lateness)
    assert stats.misses == 2 and stats.worst_lateness_s == 0.005 and stats.steps == 4


@pytest.mark.parametrize(("key", "value", "message"), [
    ("plant.mavlink_url", "tcp:127.0.0.1:5760", "plant.mavlink_url"),
    ("plant.mocap_url", "udpout:127.0.0.1:0", "plant.mocap_url"),
    ("plant.offboard_loss_timeout_s", 0.0, "plant.offboard_loss_timeout_s"),
    ("plant.gcs_timeout_s", 0.0, "plant.gcs_timeout_s"),
    ("plant.position_valid_s", -1.0, "plant.position_valid_s"),
    ("plant.telemetry.attitude_hz", 1000.0, "plant.telemetry.attitude_hz"),
    ("plant.link.downlink_loss", 1.0, "plant.link.downlink_loss"),
    ("plant.link.uplink_latency_s", -0.1, "plant.link.uplink_latency_s"),
    ("plant.wind.gust_time_constant_s", 0.0, "plant.wind.gust_time_constant_s"),
    ("mocap.output_frame", "enu", "mocap.output_frame"),
])
def test_sitl_config_keys_are_validated_naming_the_key(key, value, message) -> None:
    with pytest.raises(ConfigError, match=message.replace(".", r"\.")):
        config_from_dict({}, {key: value})


def test_sitl_defaults_are_px4_sitl_s_offboard_link() -> None:
    cfg = Config()
    assert cfg.plant.mavlink_url == "udpout:127.0.0.1:14540"
    assert cfg.plant.offboard_loss_timeout_s == 1.0
    assert cfg.plant.gcs_timeout_s == 10.0 and cfg.plant.position_valid_s == 5.0
    assert cfg.plant.link == LinkFaultConfig() and not cfg.plant.wind.enabled
