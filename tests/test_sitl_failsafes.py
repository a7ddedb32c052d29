"""The real-time vehicle's own failsafes, against a pymavlink ground station over loopback UDP.

D8: a plant started by a ground station (``--exit-when-gcs-gone``) does not outlive it: disarmed
on the floor, it exits ``plant.gcs_timeout_s`` after the last GCS HEARTBEAT, or after its start
if none ever came. D12: cut off in flight while it was fed forwarded mocap (ODOMETRY), the vehicle
brakes and lands near where it could stop, slowly, instead of skidding on.

Each test runs one short plant process (wall time: ~3 s, ~2 s, ~10 s).
"""

from __future__ import annotations

import math
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.mocap.forward import odometry
from gcs_hybrid.rotations import quat_to_matrix
from tests.sitl_support import (
    LOOPBACK,
    PX4_AUTO_LAND,
    PX4_OFFBOARD,
    AltitudeHold,
    GroundStation,
    Streamer,
    free_udp_port,
    plant_process,
)

#: Real-time flights run one at a time in each of two lanes (see pyproject.toml, [tool.pytest]).
pytestmark = pytest.mark.xdist_group("realtime-b")

EXIT = ("--exit-when-gcs-gone",)
#: The data-link timeout these plants run with [s].
GCS_TIMEOUT_S = 1.5
#: From the moment it should stop to the process's exit: the physics step that sees it, closing
#: the logs, the interpreter's teardown, on a loaded 2-core machine [s].
EXIT_LATE_S = 2.0
#: From Popen to the plant's physics loop running: the interpreter, numpy, pymavlink [s].
STARTUP_S = 5.0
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
                           f"plant.gcs_timeout_s={GCS_TIMEOUT_S}", extra_args=EXIT) as plant:
            gcs.wait_heartbeat()
            for _ in range(5):
                gcs.send(gcs_heartbeat())
                last = time.monotonic()
                gcs.wait_for(lambda _m: False, 0.2)
            try:
                rc = plant.proc.wait(GCS_TIMEOUT_S + EXIT_LATE_S)
            except subprocess.TimeoutExpired:
                pytest.fail("the plant still runs with its ground station silent")
            gone = time.monotonic() - last
    finally:
        gcs.close()
    print(f"exited {gone:.2f} s after the last GCS HEARTBEAT (timeout {GCS_TIMEOUT_S} s)")
    assert rc == 0 and GCS_TIMEOUT_S <= gone <= GCS_TIMEOUT_S + EXIT_LATE_S
    assert "stopped (no ground station: no GCS HEARTBEAT for 1.5 s" in plant.output
    assert len(plant.counts["gcs_losses_s"]) == 1


def test_a_plant_whose_ground_station_never_came_exits_by_itself(tmp_path: Path) -> None:
    start = time.monotonic()
    with plant_process(tmp_path, f"udpout:{LOOPBACK}:{free_udp_port()}",
                       f"plant.gcs_timeout_s={GCS_TIMEOUT_S}", extra_args=EXIT) as plant:
        try:
            rc = plant.proc.wait(GCS_TIMEOUT_S + STARTUP_S + EXIT_LATE_S)
        except subprocess.TimeoutExpired:
            pytest.fail("the plant still runs with no ground station")
        ran = time.monotonic() - start
    print(f"exited {ran:.2f} s after it was started (timeout {GCS_TIMEOUT_S} s)")
    assert rc == 0 and ran >= GCS_TIMEOUT_S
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
        with plant_process(tmp_path, f"udpout:{LOOPBACK}:{gcs.port}", extra_args=EXIT) as plant:
            gcs.wait_heartbeat()
            for msg_id in (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                           mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION):
                assert gcs.set_rate(msg_id, 50.0) == mavlink.MAV_RESULT_ACCEPTED
            hold = AltitudeHold(gcs)
            beat = [0.0]

            def source() -> tuple[tuple, float]:
                _forward(gcs)
                if time.monotonic() - beat[0] >= 1.0:
                    gcs.send(gcs_heartbeat())
                    beat[0] = time.monotonic()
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
            try:
                plant.proc.wait(15.0)  # landed and disarmed after the offboard loss: it exits
            except subprocess.TimeoutExpired:
                pytest.fail("not landed and disarmed within 15 s of the cut")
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
