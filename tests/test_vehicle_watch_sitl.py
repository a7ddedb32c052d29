"""Failsafes that watch the vehicle (issue 19, item 2), flown against the SITL vehicle in
simulated time: another system's traffic reaches the vehicle at vehicle times
(``plant.inject_file``, ``to: vehicle``: as if it had come on the vehicle's link), the tracker
freezes (``mocap.freezes_s``), the link goes down for 3 s (``plant.link.outages_s``). Each
flight must end in a failsafe that names what happened, with the exit status of its kind.

The flights are short. The hover (``HOVER``: test_link_chaos's) is armed at 4 s, in the air
from 4 s, on its hover at 0.5 m from 5.2 s to 7.2 s: the faults act at 6 s. The circle
(``CIRCLE``) is the paper's scenario shortened: armed at 4 s, a 5 s takeoff with the 175 deg
turn, the circle from 9 s.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import load_config
from gcs_hybrid.flight.ending import EXIT_FAILSAFE, EXIT_VEHICLE_TAKEN
from gcs_hybrid.flight.sitl import run_sitl
from gcs_hybrid.mavlink.commands import FORCE_DISARM
from gcs_hybrid.mavlink.setpoints import TYPE_MASK_RATES_THRUST
from sitl_plant.px4_state import OFFBOARD, POSCTL

SCENARIO = "config/scenarios/sitl_paper.yaml"
HOVER = {"trajectory.kind": "hover", "trajectory.center_m": [0.0, 1.0],
         "trajectory.altitude_m": 0.5, "trajectory.takeoff_s": 1.2, "trajectory.landing_s": 1.2,
         "flight.duration_s": 2.0, "plant.initial_yaw_deg": 0.0, "flight.status_hz": 0.5}
CIRCLE = {"flight.duration_s": 4.0, "trajectory.landing_s": 2.5, "flight.status_hz": 0.5}
#: When the faults act in the hover [s, vehicle time].
FAULT_T = 6.0
#: Another ground station on the network: its system and component ids.
OTHER = mavlink.MAVLink(None, srcSystem=254, srcComponent=190)
#: How soon the ground station must name what the vehicle did [s]: the vehicle's
#: ATTITUDE_TARGET comes at 10 Hz, a HEARTBEAT asked for then answers in a round trip.
NOTICE_S = 0.2
#: The bounds a landing of these flights keeps: touchdown speed [m/s] (test_link_chaos's).
TOUCHDOWN_SPEED_M_S = 1.2
#: Vehicle times of the 3 s outage of the circle: in its takeoff's turn, as the issue's
#: flight (56.6 deg of tilt, 7.8 m from the circle's centre, measured here before the fix).
OUTAGE_S = (8.0, 11.0)
MAX_TILT_RAD = math.radians(45.0)


def _fly(run: Path, base: dict, **overrides) -> tuple[dict, str]:
    run.mkdir()
    out = io.StringIO()
    summary = run_sitl(load_config(SCENARIO, {**base, **overrides}), run, out)
    return summary, out.getvalue()


def _inject(tmp_path: Path, items: list[tuple[float, mavlink.MAVLink_message]]) -> str:
    """A ``plant.inject_file`` of ``items`` (vehicle time, message), packed by OTHER, taken into
    the vehicle's input."""
    path = tmp_path / "inject.jsonl"
    lines = []
    for t, msg in items:
        lines.append(json.dumps({"t": t, "to": "vehicle", "hex": bytes(msg.pack(OTHER)).hex()}))
        OTHER.seq = (OTHER.seq + 1) % 256
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def _events(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "events.jsonl").read_text().splitlines()]


def _failsafes(run: Path) -> list[dict]:
    return [e for e in _events(run) if e["event"] == "failsafe"]


def _state(run: Path) -> np.ndarray:
    return np.genfromtxt(run / "plant" / "state.csv", delimiter=",", names=True)


def _tilt(state: np.ndarray) -> np.ndarray:
    """The angle [rad] between the body's thrust axis and the vertical, per row."""
    qx, qy = state["qx"], state["qy"]
    return np.arccos(np.clip(1.0 - 2.0 * (qx * qx + qy * qy), -1.0, 1.0))


def _touchdown_speed(state: np.ndarray) -> float:
    """Speed [m/s] at the last sample above the floor."""
    last = np.flatnonzero(state["z_m"] < -0.01)[-1]
    return float(math.sqrt(sum(state[f"v{a}_m_s"][last] ** 2 for a in "xyz")))


def _inside_geofence(state: np.ndarray, cfg_overrides: dict) -> bool:
    fence = load_config(SCENARIO, cfg_overrides).flight
    p = np.stack([state["x_m"], state["y_m"], state["z_m"]], axis=1)
    return bool(np.all(p >= fence.geofence_min_m) and np.all(p <= fence.geofence_max_m))


def _command(command: int, *params: float) -> mavlink.MAVLink_message:
    p = [*params, *([0.0] * (7 - len(params)))]
    return mavlink.MAVLink_command_long_message(1, 1, command, 0, *p)


def test_a_mode_change_by_another_system_hands_the_vehicle_over_and_ends_the_flight(tmp_path):
    """The issue's finding: another (unsigned) system switched the vehicle to POSCTL; the
    ground station went on streaming setpoints at a vehicle that no longer took them, and
    exited 0. Now it stops its setpoints, leaves the vehicle to whoever took it (no mode
    asked back), and ends once the vehicle is on the ground."""
    inject = _inject(tmp_path, [(FAULT_T, _command(
        mavlink.MAV_CMD_DO_SET_MODE, float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
        float(POSCTL.main)))])
    run = tmp_path / "run"
    summary, out = _fly(run, HOVER, **{"plant.inject_file": inject})
    [failsafe] = _failsafes(run)
    assert failsafe["kind"] == "mode_change", out
    assert "POSCTL" in failsafe["text"] and "OFFBOARD" in failsafe["text"]
    assert FAULT_T <= failsafe["t"] <= FAULT_T + NOTICE_S, failsafe
    assert summary["ending"]["exit_status"] == EXIT_VEHICLE_TAKEN
    assert "mode_change" in summary["ending"]["text"]
    state = _state(run)
    after = state["t_s"] > FAULT_T + 0.01
    assert not np.any(state["main_mode"][after] == OFFBOARD.main)  # never asked back


def test_a_forced_disarm_in_flight_is_named_as_such(tmp_path):
    """The issue's finding: a forced disarm by another system (the vehicle falls) ended the
    flight as "mocap_disagreement" (the falling vehicle's true poses rejected)."""
    inject = _inject(tmp_path, [(FAULT_T, _command(
        mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, float(FORCE_DISARM)))])
    run = tmp_path / "run"
    summary, out = _fly(run, HOVER, **{"plant.inject_file": inject})
    [failsafe] = _failsafes(run)
    assert failsafe["kind"] == "vehicle_disarmed", out
    assert FAULT_T <= failsafe["t"] <= FAULT_T + NOTICE_S, failsafe
    assert summary["ending"]["exit_status"] == EXIT_VEHICLE_TAKEN
    assert summary["failsafes"] == ["vehicle_disarmed"]


def test_a_second_ground_stations_setpoints_are_seen_in_the_vehicles_echo(tmp_path):
    """The issue's finding: another ground station's 0.4 s of thrust-0 setpoints (here at
    100 Hz, each 5 ms after a control step of ours, so that the vehicle flies theirs most of
    the time) hit the floor at 1.5 m/s, and the flight exited 0, "converged", without a
    warning. The vehicle's ATTITUDE_TARGET shows a setpoint the ground station did not send:
    the vehicle's LAND takes the setpoints from everyone."""
    setpoint = mavlink.MAVLink_set_attitude_target_message(
        0, 1, 1, TYPE_MASK_RATES_THRUST, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.0)
    inject = _inject(tmp_path, [(FAULT_T + 0.005 + 0.01 * k, setpoint) for k in range(40)])
    run = tmp_path / "run"
    summary, out = _fly(run, HOVER, **{"plant.inject_file": inject})
    [failsafe] = _failsafes(run)
    assert failsafe["kind"] == "second_sender", out
    assert failsafe["action"] == "vehicle LAND mode"
    assert FAULT_T <= failsafe["t"] <= FAULT_T + NOTICE_S, failsafe
    assert summary["ending"]["exit_status"] == EXIT_VEHICLE_TAKEN
    state = _state(run)
    assert state["armed"][-1] == 0 and state["z_m"][-1] > -0.05
    assert _touchdown_speed(state) < TOUCHDOWN_SPEED_M_S


def test_a_frozen_tracker_is_a_mocap_fault_within_0_2_s_and_the_vehicle_stays_in_the_fence(
        tmp_path):
    """The issue's finding: a tracker that froze on the circle (its last pose repeated, stamps
    advancing) was fused; the controller chased the reference until the prediction gate
    caught on, the vehicle left the +-4 m geofence and landed 7.8-8 m away. Now the repeated
    pose is ``mocap_frozen`` within 0.2 s of the freeze and the vehicle's own LAND lands it
    where it is."""
    freeze = 10.0  # on the circle
    overrides = {**CIRCLE, "mocap.freezes_s": [[freeze, 40.0]]}
    run = tmp_path / "run"
    summary, out = _fly(run, overrides)
    failsafe = _failsafes(run)[0]
    assert failsafe["kind"] == "mocap_frozen", out
    assert failsafe["action"] == "vehicle LAND mode"
    assert freeze <= failsafe["t"] <= freeze + 0.2, failsafe
    # What reached the ground station until then: the frames of the freeze, each stamped anew
    # (control steps at 50 Hz on 100 Hz frames: three at least before the failsafe), none of
    # them moving.
    rows = np.genfromtxt(run / "control.csv", delimiter=",", names=True)
    frozen = rows["t_capture_s"] >= freeze
    assert len(np.unique(rows["t_capture_s"][frozen])) >= 3
    for axis in "xyz":
        assert np.ptp(rows[f"p_{axis}"][frozen]) == 0.0
    assert summary["ending"]["exit_status"] == EXIT_FAILSAFE
    state = _state(run)
    assert _inside_geofence(state, overrides)
    assert state["armed"][-1] == 0 and state["z_m"][-1] > -0.05
    assert _touchdown_speed(state) < TOUCHDOWN_SPEED_M_S


def test_a_3_s_outage_in_the_takeoffs_turn_does_not_hold_the_last_rate_command_for_long(
        tmp_path):
    """The issue's finding: in a 3 s outage the vehicle held the last rate setpoint for its
    COM_OF_LOSS_T (1 s, PX4's default): 56.6 deg of tilt, 7.8 m from the centre. The ground
    station sets the vehicle's offboard-loss timeout before arming
    (``link.offboard_loss_timeout_s``): the vehicle's own landing takes over sooner."""
    overrides = {**CIRCLE, "plant.link.outages_s": [list(OUTAGE_S)]}
    run = tmp_path / "run"
    summary, out = _fly(run, overrides)
    state = _state(run)
    counts = json.loads((run / "plant" / "counts.json").read_text())
    [loss] = counts["offboard_losses_s"]
    timeout = load_config(SCENARIO).link.offboard_loss_timeout_s
    period = 1.0 / load_config(SCENARIO).controller.rate_hz
    assert OUTAGE_S[0] - period + timeout < loss <= OUTAGE_S[0] + timeout + 0.002, counts
    tilt = _tilt(state)
    print(f"largest tilt {math.degrees(tilt.max()):.1f} deg, touchdown "
          f"{_touchdown_speed(state):.2f} m/s")
    assert tilt.max() < MAX_TILT_RAD
    assert _inside_geofence(state, overrides)
    assert state["armed"][-1] == 0 and state["z_m"][-1] > -0.05
    assert _touchdown_speed(state) < TOUCHDOWN_SPEED_M_S
    assert summary["failsafes"][0] == "link_lost", out
