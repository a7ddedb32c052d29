"""``--dry-run`` and the GO / NO-GO checks before arming, against the SITL vehicle (real
processes, real UDP): all GO on the default setup, as a new user runs it (the vehicle started on
its own, ``gcs-hybrid fly CONFIG --dry-run`` pointed at its ports); each NO-GO provoked with its
row and exit status 1 (``gcs-hybrid sitl --dry-run``). Elsewhere: the radio too slow for the
stream, refused before arming by ``gcs-hybrid sitl`` (tests/test_serial_flight.py); ``--force``
through the reference_in_geofence NO-GO, logged, to the geofence failsafe, and no mocap at all
refused (tests/test_ground_station_sitl.py). Each dry run is ~8 s of wall."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gcs_hybrid.config import load_config
from gcs_hybrid.errors import NoGoError
from tests.sitl_support import LOOPBACK, free_udp_port, plant_process

SCENARIO = "config/scenarios/sitl_paper.yaml"
GCS = [sys.executable, "-m", "gcs_hybrid.cli"]
#: Every row of the table, in its order.
ROWS = ["heartbeat", "signing", "timesync", "link_budget", "mocap_rate", "mocap_jitter",
        "mocap_latency", "mocap_rejected", "rigid_body", "mocap_attitude", "level_at_rest",
        "feasibility", "reference_in_geofence", "vehicle_in_geofence", "on_floor", "battery",
        "disarmed", "offboard_mode"]
CFG = load_config(SCENARIO)
#: The vehicle sits at 175 deg of yaw: a Z-up mocap read as NED puts it at -175, 10 deg off.
SWAPPED_HEADING_DEG = 2 * (180.0 - CFG.plant.initial_yaw_deg)
#: The window of these dry runs [s] (the default, 3 s, is for a person to watch).
DRY_RUN_S = 1.5


def _settings(settings: tuple[str, ...]) -> list[str]:
    return [arg for s in settings for arg in ("--set", s)]


def _dry_run(run: Path, *settings: str, config: str = SCENARIO
             ) -> tuple[subprocess.CompletedProcess, dict]:
    """``gcs-hybrid sitl CONFIG --dry-run`` over a window of DRY_RUN_S: the finished process
    and its summary."""
    done = subprocess.run([*GCS, "sitl", config, "--dry-run", "--out", str(run),
                           *_settings((f"flight.dry_run_s={DRY_RUN_S}", *settings))],
                          capture_output=True, text=True, timeout=120)
    return done, json.loads((run / "summary.json").read_text())


def _rows(summary: dict) -> dict[str, dict]:
    return {r["name"]: r for r in summary["checks"]}


def _no_go(summary: dict) -> list[str]:
    return [r["name"] for r in summary["checks"] if r["verdict"] == "NO-GO"]


def _assert_never_armed(run: Path, plant_dir: Path) -> None:
    events = [json.loads(x) for x in (run / "events.jsonl").read_text().splitlines()]
    assert not any(e["event"] == "armed" and e["armed"] for e in events)
    assert [e["phase"] for e in events if e["event"] == "phase"] == ["preflight"]
    state = np.genfromtxt(plant_dir / "state.csv", delimiter=",", names=True)
    assert np.all(state["armed"] == 0)


def _assert_refused(done: subprocess.CompletedProcess, names: list[str]) -> None:
    assert done.returncode == NoGoError.exit_status == 1, done.stdout + done.stderr
    assert done.stderr == f"gcs-hybrid: dry run: NO-GO: {', '.join(names)}\n"
    assert f"NO-GO: {', '.join(names)}" in done.stdout


@pytest.mark.xdist_group("wallclock")  # `gcs-hybrid fly`: a real flight's station, no lockstep
def test_a_dry_run_against_the_sitl_vehicle_started_on_its_own_is_all_go(tmp_path):
    link_port, mocap_port = free_udp_port(), free_udp_port()
    run, plant_dir = tmp_path / "run", tmp_path / "plant"
    with plant_process(plant_dir, f"udpout:{LOOPBACK}:{link_port}",
                       f"plant.mocap_url=udpout:{LOOPBACK}:{mocap_port}",
                       extra_args=("--config", SCENARIO)):
        done = subprocess.run(
            [*GCS, "fly", SCENARIO, "--dry-run", "--out", str(run),
             *_settings((f"link.url=udpin:{LOOPBACK}:{link_port}",
                         f"mocap_input.url=udpin:{LOOPBACK}:{mocap_port}",
                         f"flight.dry_run_s={DRY_RUN_S}"))],
            capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stderr == ""
    summary = json.loads((run / "summary.json").read_text())
    assert list(_rows(summary)) == ROWS and _no_go(summary) == []
    assert summary["ending"] == {"exit_status": 0, "text": None}
    out = done.stdout.splitlines()
    status = [line for line in out if line.startswith("dry-run ")]
    assert len(status) >= DRY_RUN_S * CFG.flight.status_hz, done.stdout
    assert f"GO: all {len(ROWS)} checks" in out
    rows = _rows(summary)
    print("\n".join(f"{n:<22} {r['measured']}" for n, r in rows.items()))
    assert rows["heartbeat"]["measured"].startswith("QUADROTOR PX4 ")
    assert re.fullmatch(r"\d+\.\d Hz \(\d+ frames\)", rows["mocap_rate"]["measured"])
    _assert_never_armed(run, plant_dir)


def test_a_z_up_mocap_read_as_ned_is_no_go_naming_mocap_input_frame(tmp_path):
    done, summary = _dry_run(tmp_path / "run", "mocap.output_frame=zup")
    _assert_refused(done, ["mocap_attitude"])
    row = _rows(summary)["mocap_attitude"]
    heading = float(re.search(r"heading (\d+\.\d) deg", row["measured"]).group(1))
    assert heading == pytest.approx(SWAPPED_HEADING_DEG, abs=1.0), row
    assert "mocap_input.frame" in row["hint"]
    _assert_never_armed(tmp_path / "run", tmp_path / "run" / "plant")


def test_a_rigid_body_absent_from_the_stream_is_no_go(tmp_path):
    """The mocap streams the vehicle (system 1) only; the config asks for the body of system 2
    (its frames never come: the window waits flight.preflight_wait_s for them, shortened)."""
    done, summary = _dry_run(tmp_path / "run", "mocap_input.system_id=2",
                             f"flight.preflight_wait_s={DRY_RUN_S}")
    rows = _rows(summary)
    assert rows["rigid_body"]["verdict"] == "NO-GO"
    received = int(re.fullmatch(r"not seen \((\d+) frames received\)",
                                rows["rigid_body"]["measured"]).group(1))
    assert received > DRY_RUN_S * CFG.mocap.rate_hz * 0.9
    assert rows["mocap_rejected"]["measured"] == f"{received} of {received}: other_system " \
                                                 f"{received}"
    # No pose: nothing of the mocap, nor where the vehicle is, can be judged.
    assert _no_go(summary) == ["mocap_rate", "mocap_jitter", "mocap_latency", "mocap_rejected",
                               "rigid_body", "mocap_attitude", "level_at_rest",
                               "vehicle_in_geofence", "on_floor"]
    _assert_refused(done, _no_go(summary))


def test_a_reference_outside_the_room_and_a_low_battery_are_each_their_no_go(tmp_path):
    """The room 0.5 m short of the circle's +x side; the battery at 5 % charge (at rest above
    flight.min_battery_v, but not by the drop under the hover load, flight.battery_sag_v): two
    rows, each NO-GO with its own numbers."""
    done, summary = _dry_run(tmp_path / "run", "flight.geofence_max_m=[0.5, 4.0, 0.5]",
                             "plant.battery.charge=0.05")
    _assert_refused(done, ["reference_in_geofence", "battery"])
    rows = _rows(summary)
    spans = re.fullmatch(r"spans \[.*\]\.\.\[(-?\d+\.\d+), .*", rows["reference_in_geofence"][
        "measured"])
    assert float(spans.group(1)) == pytest.approx(CFG.trajectory.radius_m, abs=0.01)
    assert "..[0.50, 4.00, 0.50] m NED" in rows["reference_in_geofence"]["limit"]
    volts = float(rows["battery"]["measured"].removesuffix(" V"))
    fl = CFG.flight
    assert fl.min_battery_v < volts < fl.min_battery_v + fl.battery_sag_v, rows["battery"]
    print(f"battery at 5 % charge, at rest: {volts:.2f} V")


def test_a_mocap_point_above_the_floor_unconfigured_is_no_go_naming_the_floor_z_to_set(tmp_path):
    """The rigid body's pivot 8 cm above the vehicle's centre, flight.floor_z_m left at 0: the
    landing would push the vehicle 8 cm into the floor and never touch down."""
    done, summary = _dry_run(tmp_path / "run", "mocap.pivot_height_m=0.08")
    _assert_refused(done, ["on_floor"])
    row = _rows(summary)["on_floor"]
    z = float(re.fullmatch(r"z ([-+]\d+\.\d+) m", row["measured"]).group(1))
    assert z == pytest.approx(-0.08, abs=0.002), row
    assert f"set flight.floor_z_m: {z:.3f}" in row["hint"]


def test_the_paper_setups_fly_config_dry_runs_all_go_against_the_sitl_vehicle_unchanged(tmp_path):
    """config/fly/mqx_vicon_px4.yaml as a new user copies it: its serial radio is the plant's
    emulated SiK pair at 57600 baud, its Vicon (Z-up, read with time_base receive) the plant's
    emulated mocap in that frame; OptiTrack's Y-up streamed instead is the frame NO-GO."""
    config = "config/fly/mqx_vicon_px4.yaml"
    done, summary = _dry_run(tmp_path / "run", config=config)
    assert done.returncode == 0, done.stdout + done.stderr
    assert [r["name"] for r in summary["checks"]] == ROWS and _no_go(summary) == []
    assert "standing in for vicon at 192.168.1.10, read as mocap_input.frame zup" in done.stdout
    assert "radio's 5760 B/s" in _rows(summary)["link_budget"]["limit"]
    done, summary = _dry_run(tmp_path / "yup", "mocap.output_frame=yup", config=config)
    _assert_refused(done, ["mocap_attitude", "level_at_rest", "on_floor"])
    rows = _rows(summary)
    assert all("mocap_input.frame" in rows[n]["hint"] for n in ("level_at_rest", "on_floor"))
    assert rows["on_floor"]["measured"] == "z -1.000 m"  # the plant's y read as up
