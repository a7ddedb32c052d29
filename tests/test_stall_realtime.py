"""A real-time smoke test of a stalled ground station (issue 19): ``gcs-hybrid sitl --realtime``
(both processes on the wall clock, as a real flight runs) on a busy machine, the ground station
SIGSTOPped for 300 ms at the arm and again mid-flight (one flight: the wall-clock tests run one at
a time): no failsafe, the flight converged, on the floor, disarmed. The load is the suite's own
(its workers keep both cores busy) and, in the README's fresh-clone runs, a busy loop beside the
whole suite; a busy loop of the test's own spun a core for its 30 s, a sixth of the suite's CPU
headroom, so it is the bench's (``python -m bench --only stall``: the whole matrix, each flight
beside a busy loop). (Before the kernel's arrival stamps such a stall read
as every frame stale, and landed the vehicle; the deterministic matrix is
tests/test_mocap_stall.py, the real-time one the bench's.)"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

SCENARIO = "config/scenarios/sitl_paper.yaml"
GCS = [sys.executable, "-m", "gcs_hybrid.cli"]
#: The real-flight gains (kw 10, jerk_psd 10, as config/scenarios/sitl_radio.yaml flies): a
#: stopped station leaves the vehicle holding its last rate command, and the paper's kw 40 makes
#: those noisy (std about 0.5 rad/s step to step in the circle). Measured (12-22), 300 ms stops 2 s
#: into the circle, three flights each: kw 40 left 2 of 3 unconverged, the largest error 10-62 cm
#: (the bench's stall matrix: 0.5-2.1 m); kw 10 converged 3 of 3, at most 4.8 cm. No failsafe in
#: either.
SETTINGS = {"flight.duration_s": 12.0, "trajectory.takeoff_s": 3.0, "trajectory.landing_s": 2.5,
            "flight.status_hz": 0.5, "gains.kw": 10.0, "estimator.jerk_psd": 10.0}
#: How long the ground station is stopped [s], and when mid-flight [s into the circle].
STOP_S, IN_TRACK_S = 0.3, 2.0
#: Longest waits of the test [s, wall]: for the moment to stop it, and for the flight's end.
WAIT_S, FLIGHT_S = 60.0, 120.0


def _events(run: Path) -> list[dict]:
    """The events written so far: complete lines only (a running flight may be mid-line)."""
    path = run / "events.jsonl"
    text = path.read_text() if path.exists() else ""
    return [json.loads(line) for line in text[:text.rfind("\n") + 1].splitlines()]


def _in_track(run: Path) -> bool:
    return any(e.get("phase") == "track" for e in _events(run))


def _armed(run: Path) -> bool:
    return any(e["event"] == "armed" and e["armed"] for e in _events(run))


def _fly_stopped_when(run: Path, moments: list[tuple[Callable[[Path], bool], float]]) -> dict:
    """Fly; SIGSTOP the ground station for STOP_S ``after_s`` [s] after each ``moment(run)`` of
    ``moments`` (moment, after_s) holds, in turn."""
    sets = [arg for key, value in SETTINGS.items() for arg in ("--set", f"{key}={value}")]
    gcs = subprocess.Popen([*GCS, "sitl", SCENARIO, "--realtime", "--out", str(run), *sets],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        for moment, after_s in moments:
            waited = time.monotonic()
            while not moment(run):
                assert gcs.poll() is None and time.monotonic() - waited < WAIT_S, (
                    f"no moment {moment.__name__}")
                time.sleep(0.005)
            time.sleep(after_s)  # a real-time flight: wall time is flight time
            gcs.send_signal(signal.SIGSTOP)
            time.sleep(STOP_S)
            gcs.send_signal(signal.SIGCONT)
        out, _ = gcs.communicate(timeout=FLIGHT_S)
    finally:
        if gcs.poll() is None:
            gcs.kill()
            gcs.wait()
    assert gcs.returncode == 0, out
    return json.loads((run / "summary.json").read_text())


@pytest.mark.xdist_group("wallclock")
def test_300_ms_stops_of_the_ground_station_at_the_arm_and_mid_flight_are_flown_through(
        tmp_path):
    run = tmp_path / "run"
    summary = _fly_stopped_when(run, [(_armed, 0.0), (_in_track, IN_TRACK_S)])
    print(f"failsafes {summary['failsafes']}, converged {summary['converged']}, "
          f"mocap rejected {summary['mocap_rejected']}, max |e| last 10 s "
          f"{[round(1e3 * e, 1) for e in summary['max_abs_err_last_10s_m']]} mm")
    assert summary["failsafes"] == [] and summary["converged"]
    assert [e["phase"] for e in _events(run) if e["event"] == "phase"][-1] == "disarmed"
