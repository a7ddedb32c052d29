"""The vehicle's own failsafes, against a pymavlink ground station over loopback UDP, in
simulated time (in lockstep: every time here is the vehicle's, exact).

D8: a plant started by a ground station (``--exit-when-gcs-gone``) does not outlive it: disarmed
on the floor, it exits ``plant.gcs_timeout_s`` after the last GCS HEARTBEAT, or after its start
if none ever came. D12: cut off in flight while it was fed forwarded mocap (ODOMETRY), the vehicle
brakes and lands near where it could stop, slowly, instead of skidding on.

Each test runs one short plant process (vehicle time: ~3 s, ~1.5 s, ~10 s).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.mocap.forward import odometry
from gcs_hybrid.rotations import quat_to_matrix
from tests.sitl_support import (
    LOOPBACK,
    PX4_AUTO_LAND,
    PX4_OFFBOARD,
    STOP_TIMEOUT_S,
    AltitudeHold,
    GroundStation,
    Streamer,
    plant_process,
)

EXIT = ("--exit-when-gcs-gone",)
#: The data-link timeout these plants run with [s].
GCS_TIMEOUT_S = 1.5
#: From the moment it should stop to its exit: the 1 ms physics step that sees it, and the
#: counts' rounding to the ms [s].
EXIT_LATE_S = 0.0015
#: The flight of the D12 test: hover height [m] and the pitch manoeuvre that sets it moving:
#: (pitch rate [rad/s], duration [s]) steps, tilting nose down by 0.24 rad, holding it, levelling
#: (the last setpoint, level, is what the vehicle flies for COM_OF_LOSS_T after the cut).
HOVER_Z_M = -0.6
MANOEUVRE = ((-0.6, 0.4), (0.0, 0.6), (0.6, 0.4), (0.0, 0.2))
#: What the landing must do (see test_sitl_logic's in-process landings, measured there): brake
#: at least this hard on average from where LAND began [m/s^2] (the 25 deg tilt limit gives
#: 4.6) plus the 10 ms rows of state.csv and the plant's stopping-point estimate [m] ...
LAND_MIN_BRAKE_M_S2 = 2.0
LAND_MARGIN_M = 0.1
#: ... and touch down at most this fast, horizontally and vertically [m/s].
TOUCHDOWN_HORIZONTAL_M_S = 0.5
TOUCHDOWN_VERTICAL_M_S = 0.6
#: The land detector's height [m] (sitl_plant.vehicle_physics.TOUCH_HEIGHT_M).
TOUCH_HEIGHT_M = 0.005


def gcs_heartbeat() -> mavlink.MAVLink_heartbeat_message:
    return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                             0, 0, 0, 3)


def test_a_plant_whose_ground_station_went_silent_exits_by_itself(tmp_path: Path) -> None:
    """D8: heartbeats for a second, then silence (a ground station killed in preflight)."""
    gcs = GroundStation()
    try:
        with plant_process(tmp_path, f"udpout:{LOOPBACK}:{gcs.port}",
                           f"plant.gcs_timeout_s={GCS_TIMEOUT_S}", extra_args=EXIT,
                           lockstep=gcs) as plant:
            gcs.wait_heartbeat()
            for _ in range(5):
                gcs.send(gcs_heartbeat())
                last = gcs.now()
                gcs.wait_for(lambda _m: False, 0.2)
            exited = gcs.wait_vehicle_gone(2 * GCS_TIMEOUT_S)
            assert exited is not None, "the plant still runs with its ground station silent"
            rc = plant.proc.wait(STOP_TIMEOUT_S)
    finally:
        gcs.close()
    gone = exited - last
    print(f"exited {gone:.4f} s after the last GCS HEARTBEAT (timeout {GCS_TIMEOUT_S} s)")
    assert rc == 0 and GCS_TIMEOUT_S <= gone <= GCS_TIMEOUT_S + EXIT_LATE_S
    assert plant.counts["vehicle_time_s"] == round(exited, 3)
    assert "stopped (no ground station: no GCS HEARTBEAT for 1.5 s" in plant.output
    assert len(plant.counts["gcs_losses_s"]) == 1


def test_a_plant_whose_ground_station_never_came_exits_by_itself(tmp_path: Path) -> None:
    """No GCS HEARTBEAT ever: the ground station only keeps the time, and listens."""
    gcs = GroundStation()
    try:
        with plant_process(tmp_path, f"udpout:{LOOPBACK}:{gcs.port}",
                           f"plant.gcs_timeout_s={GCS_TIMEOUT_S}", extra_args=EXIT,
                           lockstep=gcs) as plant:
            exited = gcs.wait_vehicle_gone(2 * GCS_TIMEOUT_S)
            assert exited is not None, "the plant still runs with no ground station"
            rc = plant.proc.wait(STOP_TIMEOUT_S)
    finally:
        gcs.close()
    print(f"exited at t = {exited:.4f} s (timeout {GCS_TIMEOUT_S} s)")
    assert rc == 0 and GCS_TIMEOUT_S <= exited <= GCS_TIMEOUT_S + EXIT_LATE_S
    assert gcs.bytes_sent == 0
    assert "stopped (no ground station" in plant.output


def _forward(gcs: GroundStation) -> None:
    """ODOMETRY from the vehicle's own LOCAL_POSITION_NED and ATTITUDE_QUATERNION (standing in
    for mocap), as the ground station forwards it."""
    pos, att = gcs.latest.get("LOCAL_POSITION_NED"), gcs.latest.get("ATTITUDE_QUATERNION")
    if pos is None or att is None:
        return
    p, v = np.array([pos.x, pos.y, pos.z]), np.array([pos.vx, pos.vy, pos.vz])
    r = quat_to_matrix(np.array([att.q1, att.q2, att.q3, att.q4]))
    w = np.array([att.rollspeed, att.pitchspeed, att.yawspeed])
    gcs.send(odometry(gcs.mav, round(pos.time_boot_ms * 1e3), p, r, v, w))


def test_cut_off_in_flight_with_forwarded_mocap_it_brakes_and_lands_near_its_stopping_point(
        tmp_path: Path) -> None:
    """D12: hover, tilt to move off at ~2 m/s, level, then cut setpoints, ODOMETRY and
    HEARTBEATs at once; the offboard-loss failsafe lands it with the position it still has."""
    gcs = GroundStation()
    try:
        with plant_process(tmp_path, f"udpout:{LOOPBACK}:{gcs.port}", extra_args=EXIT,
                           lockstep=gcs) as plant:
            gcs.wait_heartbeat()
            for msg_id in (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                           mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION):
                assert gcs.set_rate(msg_id, 50.0) == mavlink.MAV_RESULT_ACCEPTED
            hold = AltitudeHold(gcs)
            beat = [0.0]

            def source() -> tuple[tuple, float]:
                _forward(gcs)
                if gcs.now() - beat[0] >= 1.0:
                    gcs.send(gcs_heartbeat())
                    beat[0] = gcs.now()
                return hold.rates, hold.thrust()

            stream = Streamer(gcs, source)
            assert gcs.arm(tick=stream.tick) == mavlink.MAV_RESULT_ACCEPTED
            stream.run_for(1.2)
            assert gcs.set_mode(PX4_OFFBOARD, tick=stream.tick)[0] == mavlink.MAV_RESULT_ACCEPTED
            hold.z_ref = HOVER_Z_M
            stream.run_for(2.0)
            for rate, duration in MANOEUVRE:
                hold.rates = (0.0, rate, 0.0)
                stream.run_for(duration)
            # Landed and disarmed after the offboard loss, it exits.
            assert gcs.wait_vehicle_gone(15.0) is not None, (
                "not landed and disarmed within 15 s of the cut")
            plant.proc.wait(STOP_TIMEOUT_S)
    finally:
        gcs.close()
    assert "stopped (landed and disarmed after offboard loss)" in plant.output
    rows = np.genfromtxt(tmp_path / "state.csv", delimiter=",", names=True)
    landing = np.flatnonzero((rows["main_mode"] == PX4_AUTO_LAND[0])
                             & (rows["sub_mode"] == PX4_AUTO_LAND[1]))
    begin = landing[0]
    down = begin + np.flatnonzero(rows["z_m"][begin:] >= -TOUCH_HEIGHT_M)[0]
    before = down - 1
    p0 = np.array([rows["x_m"][begin], rows["y_m"][begin]])
    v0 = math.hypot(rows["vx_m_s"][begin], rows["vy_m_s"][begin])
    travelled = math.hypot(rows["x_m"][down] - p0[0], rows["y_m"][down] - p0[1])
    v_h = math.hypot(rows["vx_m_s"][before], rows["vy_m_s"][before])
    v_z = rows["vz_m_s"][before]
    skid = v0 * (rows["t_s"][down] - rows["t_s"][begin])
    print(f"LAND at {v0:.2f} m/s, {-rows['z_m'][begin]:.2f} m up; travelled {travelled:.3f} m "
          f"(level, it would have skidded {skid:.2f} m); touchdown {v_h:.3f} m/s horizontal, "
          f"{v_z:.3f} m/s down")
    assert v0 >= 0.7, "the manoeuvre did not set the vehicle moving: nothing to brake"
    assert travelled <= v0 * v0 / (2.0 * LAND_MIN_BRAKE_M_S2) + LAND_MARGIN_M
    assert v_h <= TOUCHDOWN_HORIZONTAL_M_S and 0.0 < v_z <= TOUCHDOWN_VERTICAL_M_S
    assert plant.counts["input"]["rejected"].get("unsupported_message", 0) == 0
