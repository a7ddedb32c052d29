"""The SITL vehicle's pure parts, without sockets or clocks: PX4 commander semantics, setpoint
validation and thrust map, autoland, mocap output frames, link faults, datagram accounting,
wind, tlog format, deadline statistics, config keys."""

from __future__ import annotations

import math
import struct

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
from gcs_hybrid.mavlink_frames import decode_datagram
from gcs_hybrid.rotations import euler_zyx_to_matrix, quat_from_matrix
from gcs_hybrid.setpoints import thrust_newtons
from gcs_hybrid.tlog import TlogWriter
from sitl_plant.commands import RejectedInputError, land_command, setpoint_from_attitude_target
from sitl_plant.dynamics import PlantState, RateCommand, RatePlant
from sitl_plant.mavlink_io import DelayLine, InputCounts
from sitl_plant.mocap import MocapFrame
from sitl_plant.mocap_stream import MocapStream, att_pos_mocap, to_output_frame
from sitl_plant.px4_state import (
    AUTO_LAND,
    OFFBOARD,
    POSCTL,
    FlightMode,
    LandedState,
    Motors,
    Px4State,
    Result,
)
from sitl_plant.realtime import DeadlineStats
from sitl_plant.wind import Wind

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
    px4.update(2.5, touching_floor=False)
    assert px4.motors() == Motors.OFFBOARD and px4.landed_state == LandedState.IN_AIR
    last = px4.setpoints.last
    px4.update(last + 0.99, touching_floor=False)
    assert px4.mode == OFFBOARD
    px4.update(last + 1.01, touching_floor=False)
    assert px4.mode == AUTO_LAND and px4.motors() == Motors.LAND
    assert px4.landed_state == LandedState.LANDING and px4.offboard_losses == [last + 1.01]
    px4.update(5.0, touching_floor=True)
    assert px4.armed  # the land detector waits before calling it landed
    px4.update(5.6, touching_floor=True)
    assert not px4.armed and px4.motors() == Motors.OFF
    assert any("no offboard" in t for t in px4.pop_texts())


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
        plant.advance(k * 0.01, land_command(VEHICLE, plant.state))
    st = plant.state
    r = st.R
    assert math.degrees(math.acos(r[2, 2])) < 0.5
    assert math.degrees(math.atan2(r[1, 0], r[0, 0])) == pytest.approx(50.0, abs=2.0)
    assert st.v[2] == pytest.approx(0.5, abs=0.02)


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
    assert all(t >= f.t_available and t - f.t_available < 0.003 for t, f in released)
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
    counts.record(1, None)
    counts.record(0, "bad_crc")
    counts.record(0, "bad_crc")
    assert counts.as_dict() == {"datagrams": 3, "datagrams_rejected": 2, "messages_accepted": 1,
                                "rejected": {"bad_crc": 2}}


def test_the_tlog_is_readable_by_pymavlink(tmp_path) -> None:
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    with TlogWriter(tmp_path / "link.tlog") as log:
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
    assert cfg.plant.link == LinkFaultConfig() and not cfg.plant.wind.enabled
