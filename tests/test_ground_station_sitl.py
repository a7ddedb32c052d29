"""The ground station flies the SITL vehicle (a real process) over real UDP MAVLink.

Each flight is the paper's experiment in simulated time (one smoke test on the wall clock:
``--realtime``), shortened where the check allows: takeoff blend, the circle of eq. (57),
landing, disarm.
"""

from __future__ import annotations

import io
import json
import os
import re
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

from gcs_hybrid.config import Config, load_config
from gcs_hybrid.errors import NoGoError
from gcs_hybrid.flight.flight import flight_config
from gcs_hybrid.flight.sitl import run_sitl
from gcs_hybrid.runlog.schema import CONTROL
from gcs_hybrid.runlog.summary import table_summary
from gcs_hybrid.sim.lockstep import simulate

SCENARIO = "config/scenarios/sitl_paper.yaml"
GCS = [sys.executable, "-m", "gcs_hybrid.cli"]
#: RMS of the tracking-error norm after 10 s that the SITL flight must reach [m]: the paper's
#: experiment flown in lockstep reaches 2.3 mm; 1 cm is a physical bound, not a ratio.
RMS_ERR_AFTER_10S_M = 0.01
#: The controlled landing of the flights whose landing is not under test: 1 m in 2.5 s (the
#: scenario's is 5 s), a C4 descent that touches the floor at rest as the longer one does [s].
LANDING_S = 2.5


def _cfg(**overrides) -> Config:
    return load_config(SCENARIO, {"flight.status_hz": 0.5, **overrides})


def _fly(cfg: Config, run_dir: Path) -> tuple[dict, str]:
    run_dir.mkdir()
    out = io.StringIO()
    summary = run_sitl(cfg, run_dir, out)
    return summary, out.getvalue()


def _events(run_dir: Path) -> list[dict]:
    """The events written so far: complete lines only (a running flight may be mid-line)."""
    text = (run_dir / "events.jsonl").read_text()
    return [json.loads(line) for line in text[:text.rfind("\n") + 1].splitlines()]


def _phases(run_dir: Path) -> list[str]:
    return [e["phase"] for e in _events(run_dir) if e["event"] == "phase"]


def test_it_flies_the_papers_experiment_as_the_lockstep_simulation_does(tmp_path):
    cfg = _cfg(**{"flight.duration_s": 20.0, "trajectory.landing_s": LANDING_S})
    summary, out = _fly(cfg, tmp_path / "run")
    run = tmp_path / "run"
    assert _phases(run) == ["preflight", "arming", "takeoff", "track", "land", "touchdown",
                            "disarmed"]
    # The touchdown idles the motors on the floor: the vehicle's land detector says ON_GROUND,
    # and the disarm is accepted (not refused as "not landed" and forced).
    texts = [e.get("text", "") for e in _events(run) if e["event"] in ("statustext", "warning")]
    assert "Disarmed by external command" in texts
    assert not any("not landed" in text for text in texts), texts
    assert summary["converged"], out
    # h0 = -1 from 175 deg of yaw: the long way round, +185 deg, as in the lockstep run.
    assert summary["yaw_travel_deg"] == pytest.approx(185.0, abs=5.0)
    # The tracking error: the RMS of the error norm after 10 s against an absolute bound; the
    # in-process simulation's figure is printed beside it (their agreement flown noise-free is
    # tests/test_sitl_lockstep.py's).
    sitl_err = summary["rms_err_after_10s_m"]
    lock_cfg = flight_config(cfg).replace({"sim.duration_s": cfg.trajectory.takeoff_s + 20.0})
    res = simulate(lock_cfg)
    lock = table_summary(CONTROL, res.table, res.jumps, cfg.trajectory.takeoff_s)
    lock_err = lock["rms_err_after_10s_m"]
    print(f"RMS tracking error after 10 s: SITL {1e3 * sitl_err:.2f} mm, "
          f"lockstep {1e3 * lock_err:.2f} mm; latency p99 {summary['latency_p99_ms']:.2f} ms, "
          f"mocap {summary['mocap_rate_hz']:.2f} Hz")
    assert sitl_err <= RMS_ERR_AFTER_10S_M, (sitl_err, lock_err)
    for name in ("config.yaml", "control.csv", "events.jsonl", "link.tlog", "summary.json"):
        assert (run / name).stat().st_size > 0
    assert (run / "plant" / "link.tlog").stat().st_size > 0
    assert summary["simulated_time"] and summary["mocap_rate_hz"] == pytest.approx(100.0, abs=1.0)


@pytest.mark.xdist_group("wallclock")
def test_the_realtime_flight_flies_on_the_wall_clock(tmp_path):
    """A smoke test on the wall clock (``--realtime``, as a real flight runs): it flies the
    whole flight and lands. Outcomes only: its timing is the bench's (python -m bench)."""
    run = tmp_path / "run"
    done = subprocess.run([*GCS, "sitl", SCENARIO, "--realtime", "--out", str(run),
                           "--set", "flight.duration_s=3", "--set", "trajectory.takeoff_s=3",
                           "--set",
                           f"trajectory.landing_s={LANDING_S}", "--set", "flight.status_hz=0.5"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    summary = json.loads((run / "summary.json").read_text())
    assert not summary["simulated_time"] and summary["failsafes"] == []
    assert _phases(run)[-1] == "disarmed"


def test_a_short_mocap_dropout_is_flown_through_on_prediction(tmp_path):
    cfg = _cfg(**{"flight.duration_s": 6.0, "mocap.dropouts_s": [[10.0, 10.3]],
                  "trajectory.landing_s": LANDING_S})
    summary, out = _fly(cfg, tmp_path / "run")
    assert _phases(tmp_path / "run")[-1] == "disarmed", out
    assert summary["failsafes"] == []
    print(f"max |e| over the last 10 s: {1e3 * max(summary['max_abs_err_last_10s_m']):.1f} mm")
    assert max(summary["max_abs_err_last_10s_m"]) < 0.10


def test_a_dropout_longer_than_the_timeout_lands_the_vehicle(tmp_path):
    cfg = _cfg(**{"flight.duration_s": 20.0, "mocap.dropouts_s": [[9.0, 30.0]]})
    summary, out = _fly(cfg, tmp_path / "run")
    events = _events(tmp_path / "run")
    fs = [e for e in events if e["event"] == "failsafe"]
    assert fs and fs[0]["kind"] == "mocap_timeout" and fs[0]["action"] == "vehicle LAND mode"
    assert any(e["event"] == "mode" and e["mode"] == "AUTO.LAND" for e in events)
    assert any(e["event"] == "armed" and not e["armed"] for e in events), out
    assert summary["failsafes"] == ["mocap_timeout"]


def _wait_for(predicate, timeout: float, poll_s: float = 0.1) -> bool:
    """Whether ``predicate()`` came true within ``timeout`` [s] (polled every ``poll_s``)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(poll_s)
    return predicate()


def _failsafes(run: Path) -> list[dict]:
    return [e for e in _events(run) if e["event"] == "failsafe"]


def test_after_a_sigkill_of_the_ground_station_the_vehicle_lands_and_disarms(tmp_path):
    run = tmp_path / "run"
    gcs = subprocess.Popen([*GCS, "sitl", SCENARIO, "--out", str(run)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        assert _wait_for(lambda: (run / "events.jsonl").exists() and "track" in _phases(run), 30)
        time.sleep(1.0)
    finally:
        gcs.send_signal(signal.SIGKILL)
        gcs.wait(10)
    plant_out = run / "plant" / "stdout.log"
    assert _wait_for(lambda: "stopped" in plant_out.read_text(), 30), plant_out.read_text()
    assert "stopped (landed and disarmed after offboard loss)" in plant_out.read_text()
    counts = json.loads((run / "plant" / "counts.json").read_text())
    assert counts["offboard_losses_s"]
    state = np.genfromtxt(run / "plant" / "state.csv", delimiter=",", names=True)
    assert state["z_m"][-1] > -0.05  # on the floor
    rows = (run / "control.csv").read_text().splitlines()
    assert rows[0].startswith("t,p_x") and len(rows) > 10
    assert all(json.loads(line) for line in (run / "events.jsonl").read_text().splitlines())


@pytest.mark.parametrize(("args", "message"), [
    (["--set", "gains.kq=-1"], "gains.kq: expected a gain > 0"),
    (["--set", "vehicle.mass_kg=0.2"], "infeasible configuration"),
])
def test_bad_or_infeasible_configs_are_one_line_errors(tmp_path, args, message):
    done = subprocess.run([*GCS, "sitl", SCENARIO, "--out", str(tmp_path / "r"), *args],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and message in done.stderr and done.stderr.count("\n") == 1
    assert not (tmp_path / "r").exists()


def test_an_unreachable_vehicle_is_a_one_line_error(tmp_path):
    from gcs_hybrid.flight.sitl import free_udp_port

    done = subprocess.run([*GCS, "fly", SCENARIO, "--out", str(tmp_path / "r"),
                           "--set", f"link.url=udpin:127.0.0.1:{free_udp_port()}",
                           "--set", "link.connect_timeout_s=1.0"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "no HEARTBEAT from system 1" in done.stderr
    assert done.stderr.count("\n") == 1


def test_no_mocap_is_no_go_in_one_line_and_nothing_is_armed(tmp_path):
    from gcs_hybrid.flight.sitl import free_udp_port, start_plant, stop_plant

    cfg = _cfg(**{"flight.wait_mocap_s": 1.0})
    link_port = free_udp_port()
    plant = start_plant(cfg, tmp_path / "plant", link_port, free_udp_port())  # mocap elsewhere
    try:
        done = subprocess.run([*GCS, "fly", SCENARIO, "--out", str(tmp_path / "r"),
                               "--set", f"link.url=udpin:127.0.0.1:{link_port}",
                               "--set", f"mocap_input.url=udpin:127.0.0.1:{free_udp_port()}",
                               "--set", "flight.wait_mocap_s=1.0",
                               "--set", "flight.preflight_wait_s=1.0"],  # for frames: none come
                              capture_output=True, text=True, timeout=60)
    finally:
        stop_plant(plant)
    assert done.returncode == NoGoError.exit_status, done.stdout + done.stderr
    assert done.stderr.startswith("gcs-hybrid: NO-GO: mocap_rate, ") and "rigid_body" in done.stderr
    assert done.stderr.count("\n") == 1
    assert re.search(r"^rigid_body +NO-GO +not seen \(0 frames received\)", done.stdout, re.M)
    events = [json.loads(x) for x in (tmp_path / "r" / "events.jsonl").read_text().splitlines()]
    assert not any(e["event"] == "armed" for e in events)
    state = np.genfromtxt(tmp_path / "plant" / "state.csv", delimiter=",", names=True)
    assert np.all(state["armed"] == 0)


def test_the_console_script_is_installed():
    """Each of pyproject.toml's [project.scripts] is an executable next to this interpreter that
    runs this interpreter (this environment) on the entry point declared there."""
    scripts = tomllib.loads(Path("pyproject.toml").read_text())["project"]["scripts"]
    assert set(scripts) == {"gcs-hybrid", "sitl-plant"}
    bin_dir = Path(sys.executable).parent
    for name, entry in scripts.items():
        script = bin_dir / name
        assert script.is_file() and os.access(script, os.X_OK), script
        module, func = entry.split(":")
        head = script.read_text().splitlines()
        assert head[0].startswith("#!") and str(bin_dir) in "".join(head[:2]), head[:2]
        assert f"from {module} import {func}" in head, head


def test_leaving_the_geofence_lands_the_vehicle_where_it_is(tmp_path):
    """The reference leaves the geofence: NO-GO before arming, forced (the run log names the
    check overridden), and the failsafe lands the vehicle in flight."""
    cfg = _cfg(**{"flight.duration_s": 20.0, "flight.geofence_max_m": [0.5, 4.0, 0.5],
                  "trajectory.landing_s": LANDING_S})
    (tmp_path / "run").mkdir()
    out = io.StringIO()
    summary = run_sitl(cfg, tmp_path / "run", out, force=True)
    out = out.getvalue()
    events = _events(tmp_path / "run")
    names = [e["event"] for e in events]
    assert events[names.index("override")]["checks"] == ["reference_in_geofence"]
    assert names.index("override") < names.index("armed")
    assert summary["overridden"] == ["reference_in_geofence"]
    assert "--force: arming despite NO-GO: reference_in_geofence" in out
    fs = [e for e in events if e["event"] == "failsafe"]
    assert [f["kind"] for f in fs] == ["geofence"] and fs[0]["action"] == "controlled landing"
    assert _phases(tmp_path / "run")[-3:] == ["land", "touchdown", "disarmed"], out
    table = np.genfromtxt(tmp_path / "run" / "control.csv", delimiter=",", names=True)
    # Stopped within its stopping distance: v^2 / 2a = 0.5 m at 1 m/s with the position loop's
    # a = K = 1 m/s^2 per axis.
    print(f"geofence x_max 0.5 m: flown to x = {table['p_x'].max():.3f} m")
    assert table["p_x"].max() < 0.5 + 0.5
    track = next(e["t"] for e in events if e["event"] == "phase" and e["phase"] == "track")
    assert table["t"][-1] < track + 20.0  # long before the planned end of the trajectory


def _gcs_in_flight(run: Path) -> subprocess.Popen:
    gcs = subprocess.Popen([*GCS, "sitl", SCENARIO, "--out", str(run),
                            "--set", "flight.duration_s=30",
                            "--set", f"trajectory.landing_s={LANDING_S}"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert _wait_for(lambda: (run / "events.jsonl").exists() and "track" in _phases(run), 30)
    return gcs


def test_a_first_sigint_lands_and_disarms(tmp_path):
    run = tmp_path / "run"
    gcs = _gcs_in_flight(run)
    gcs.send_signal(signal.SIGINT)
    out, _ = gcs.communicate(timeout=30)
    # The operator's landing is not the planned flight: the status of a process stopped by
    # SIGINT (128 + 2), and one line saying so (gcs_hybrid.flight.ending).
    assert gcs.returncode == 130, out
    assert "gcs-hybrid: flight ended by the operator (SIGINT: controlled landing), disarmed" in out
    fs = _failsafes(run)
    assert [(f["kind"], f["action"]) for f in fs] == [("operator", "controlled landing")]
    assert _phases(run)[-3:] == ["land", "touchdown", "disarmed"]
    assert json.loads((run / "summary.json").read_text())["failsafes"] == ["operator"]


def test_a_second_sigint_disarms_at_once(tmp_path):
    run = tmp_path / "run"
    gcs = _gcs_in_flight(run)
    gcs.send_signal(signal.SIGINT)
    # The second once the first has been acted on (its landing begun), not after a guessed time.
    assert _wait_for(lambda: _failsafes(run), 30, poll_s=0.01), "the first SIGINT was not acted on"
    gcs.send_signal(signal.SIGINT)
    out, _ = gcs.communicate(timeout=30)
    assert gcs.returncode == 130, out
    actions = [e["action"] for e in _failsafes(run)]
    assert actions == ["controlled landing", "disarm now"]
    state = np.genfromtxt(run / "plant" / "state.csv", delimiter=",", names=True)
    assert state["armed"][-1] == 0


def _plant_pid(gcs: subprocess.Popen) -> int:
    """The plant's pid from the ground station's 'sitl: plant pid N' line."""
    for line in gcs.stdout:
        if line.startswith("sitl: plant pid "):
            return int(line.split()[3].rstrip(","))
    raise AssertionError("no plant pid printed")
