"""Link chaos: the ground station flies the SITL vehicle (a real process) through the plant's
injected link faults (``plant.link``): loss and latency each way, outages, and the plant killed.
Each flight ends with the vehicle on the floor and disarmed, and its logs readable by the review.

The flights are short (a hover at 0.5 m: 1.2 s takeoff, the shortest `gcs-hybrid check` passes,
2 s held, 1.2 s landing) and fly in simulated time, so each fault acts at its vehicle time the
same every run. Vehicle times of the outages are chosen from the schedule of a flight: armed at
~3 s, takeoff at ~4 s, hover ~5.2-7.2 s: an outage at 6 s is in flight.
"""

from __future__ import annotations

import io
import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gcs_hybrid.cli import main
from gcs_hybrid.config import load_config
from gcs_hybrid.flight.ending import EXIT_FAILSAFE, EXIT_VEHICLE_TAKEN
from gcs_hybrid.flight.sitl import run_sitl
from gcs_hybrid.review.metrics import run_metrics
from gcs_hybrid.review.run_reader import read_run
from sitl_plant.mavlink_io import DelayLine
from tests.test_ground_station_sitl import _events, _phases, _plant_pid, _wait_for

SCENARIO = "config/scenarios/sitl_paper.yaml"
GCS = [sys.executable, "-m", "gcs_hybrid.cli"]
#: The shortest flight that still takes off, holds and lands (`gcs-hybrid check` passes).
SHORT = {"trajectory.kind": "hover", "trajectory.center_m": [0.0, 1.0],
         "trajectory.altitude_m": 0.5, "trajectory.takeoff_s": 1.2, "trajectory.landing_s": 1.2,
         "flight.duration_s": 2.0, "plant.initial_yaw_deg": 0.0, "flight.status_hz": 0.5}
#: AUTO.LAND (PX4 main mode AUTO, sub mode LAND) in the plant's state.csv.
AUTO_LAND = (4, 6)
ON_FLOOR_Z_M = -0.05

# Physical bounds, measured on these flights (see each test) with margins.
#: Largest tracking error over the hover [m], per fault: measured 3.6 and 5.4 cm with 10 and
#: 30 % loss, 10 cm with 50 ms and 40 cm with 200 ms latency (the ground station compensates at
#: most 0.4 control periods, 8 ms, of link latency), 35 cm after a 0.5 s outage (the vehicle
#: holds the last rate command meanwhile). About twice each.
HOVER_ERR_LOSS_M = 0.12
HOVER_ERR_LATENCY_M = {0.2: 0.8}
HOVER_ERR_OUTAGE_M = 0.7
#: Back after the 0.5 s outage: the largest error over the last 0.5 s of the hover [m]
#: (1-3 cm in the flights without faults; measured 4.3-7.5 cm 3 s after the outage, from 30 cm).
CONVERGED_M = 0.12
#: The ground station's controlled landing: from where it began to the touchdown [m] (measured
#: 0.5-8.7 cm; with latency the vehicle lands as it oscillates: up to 10 cm at 50 ms, 27 cm
#: at 200 ms).
GS_LANDING_DRIFT_M = 0.2
GS_LANDING_DRIFT_LATENCY_M = {0.2: 0.6}
#: Vertical speed at touchdown [m/s]: the C4 landing touches at 0.02-0.17 m/s; with latency or
#: loss the vehicle hovers just above the floor and the touchdown's thrust ramp, begun within
#: 5 cm of it (flight/touchdown.py LANDED_Z_M), sets it down: a 5 cm free fall is 0.99 m/s
#: (measured 0.31-0.72 m/s).
TOUCHDOWN_SPEED_M_S = 1.2
#: The vehicle's own AUTO.LAND after the 3 s outage: it holds the last rate command for its
#: offboard-loss timeout (0.6 s, link.offboard_loss_timeout_s, set by the station), then brakes
#: to its stopping point and holds it (it has a position from the forwarded ODOMETRY for 5 s
#: after the last one) [m]: measured 17.7 cm (32 cm with PX4's default 1 s; a level descent
#: without braking skidded 3.6 m).
VEHICLE_LANDING_DRIFT_M = 0.6


def _cfg(**overrides):
    return load_config(SCENARIO, {**SHORT, **overrides})


def _fly(run: Path, force: bool = False, **overrides) -> tuple[dict, str, float]:
    """Fly the short flight with ``overrides``; ``force``: arm despite a NO-GO (--force)."""
    run.mkdir()
    out = io.StringIO()
    t0 = time.monotonic()
    summary = run_sitl(_cfg(**overrides), run, out, force=force)
    wall = time.monotonic() - t0
    print(f"{run.name}: {wall:.1f} s wall")
    return summary, out.getvalue(), wall


def _phase_t(run: Path, phase: str) -> float:
    return next(e["t"] for e in _events(run) if e["event"] == "phase" and e["phase"] == phase)


def _plant_state(run: Path) -> np.ndarray:
    return np.genfromtxt(run / "plant" / "state.csv", delimiter=",", names=True)


def _assert_on_the_floor_disarmed_and_readable(run: Path) -> np.ndarray:
    """The vehicle's true state at the end (the plant's log): on the floor, disarmed (its last
    row, or the plant's own stop after it disarmed itself: that step is not always a logged
    row); the run directory reads without a note and gives its metrics. Returns the state log."""
    state = _plant_state(run)
    assert state["z_m"][-1] > ON_FLOOR_Z_M, state[-1]
    plant_out = (run / "plant" / "stdout.log").read_text()
    assert state["armed"][-1] == 0 or (
        "stopped (landed and disarmed after offboard loss)" in plant_out), plant_out
    review = read_run(run)
    assert review.notes == [], review.notes
    assert run_metrics(review)
    return state


def _touchdown_speed(state: np.ndarray) -> float:
    """Vertical speed [m/s, down] at the last sample above the floor."""
    airborne = np.flatnonzero(state["z_m"] < -0.01)
    return float(state["vz_m_s"][airborne[-1]])


def _hover_error(run: Path, last_s: float = np.inf) -> float:
    """Largest tracking error [m] from the end of the takeoff (or ``last_s`` before the landing)
    to the start of the landing."""
    table = np.genfromtxt(run / "control.csv", delimiter=",", names=True)
    land = _phase_t(run, "land")
    start = max(_phase_t(run, "track"), land - last_s)
    track = (table["t"] >= start) & (table["t"] < land)
    p = np.stack([table[f"p_{a}"] for a in "xyz"], axis=1)[track]
    pd = np.stack([table[f"pd_{a}"] for a in "xyz"], axis=1)[track]
    return float(np.linalg.norm(p - pd, axis=1).max())


def _gs_landing_drift(run: Path) -> float:
    """Horizontal distance [m] from where the ground station's landing began to the touchdown."""
    table = np.genfromtxt(run / "control.csv", delimiter=",", names=True)
    start = np.flatnonzero(table["t"] >= _phase_t(run, "land"))[0]
    xy = np.stack([table["p_x"], table["p_y"]], axis=1)
    return float(np.linalg.norm(xy[-1] - xy[start]))


def _vehicle_landing_drift(state: np.ndarray) -> float:
    """Horizontal distance [m] from where the vehicle's own AUTO.LAND began to where it ended."""
    in_land = np.flatnonzero((state["main_mode"] == AUTO_LAND[0])
                             & (state["sub_mode"] == AUTO_LAND[1]))
    xy = np.stack([state["x_m"], state["y_m"]], axis=1)
    return float(np.linalg.norm(xy[-1] - xy[in_land[0]]))


def _assert_flown_as_planned(summary: dict, out: str, run: Path, hover_err_m: float,
                             drift_m: float = GS_LANDING_DRIFT_M) -> None:
    assert summary["failsafes"] == [] and summary["ending"] == {"exit_status": 0, "text": None}
    assert _phases(run) == ["preflight", "arming", "takeoff", "track", "land", "touchdown",
                            "disarmed"], out
    state = _assert_on_the_floor_disarmed_and_readable(run)
    err, drift, speed = _hover_error(run), _gs_landing_drift(run), _touchdown_speed(state)
    print(f"{run.name}: hover error max {100 * err:.1f} cm, landing drift {100 * drift:.1f} cm, "
          f"touchdown {speed:.2f} m/s")
    assert err < hover_err_m
    assert drift < drift_m
    assert speed < TOUCHDOWN_SPEED_M_S


# -- the outage window (pure) -------------------------------------------------------------------

def test_an_outage_loses_both_what_is_offered_and_what_would_arrive_inside_it():
    line = DelayLine(0.0, 0.1, np.random.default_rng(0), outages_s=((1.0, 2.0),))
    for t, data in ((0.85, b"before"), (0.95, b"in the air at 1"), (1.5, b"inside"),
                    (1.95, b"sent inside"), (2.0, b"after")):
        line.offer(t, data)
    assert line.due(3.0) == [b"before", b"after"]
    assert (line.offered, line.lost, line.lost_in_outages) == (5, 3, 3)


def test_an_outage_leaves_the_random_loss_outside_it_unchanged():
    def delivered(outages):
        line = DelayLine(0.3, 0.0, np.random.default_rng(7), outages_s=outages)
        for k in range(200):
            line.offer(k * 0.01, bytes([k]))
        return line.due(10.0), line
    plain, _ = delivered(())
    cut, line = delivered(((0.5, 1.0),))
    assert cut == [d for d in plain if not 50 <= d[0] < 100]
    assert line.lost_in_outages == 50


# -- flights --------------------------------------------------------------------------------------

def _retries_for(loss: float, failure: float = 1e-5) -> int:
    """Command tries that keep a command's failure below ``failure`` at ``loss`` on the uplink:
    a command fails only if every try is lost (the HEARTBEATs confirm one that took effect, over
    the whole wait), so ``loss ** n <= failure``. Three tries, the default, fail 2.7 % of the
    commands at 30 % loss: about one flight in 12 (OFFBOARD, arm, disarm)."""
    return math.ceil(math.log(failure) / math.log(loss) - 1e-9)  # 1e-5 at 0.1: 5, not 6


def test_loss_both_ways_is_flown_through(tmp_path):
    """D7: at 10 % the vehicle's disarm ACK was lost, the retries failed: exit 2, no summary.
    30 % loses ACKs, HEARTBEATs and setpoints more often than 10 % does, on the same paths (10 %
    was flown here too: 3.2-3.6 cm; dropped to keep the suite's lane under its time). The tries
    are sized to the loss (10), as a user of a lossy radio would set them."""
    loss = 0.3
    run = tmp_path / f"loss{int(100 * loss)}"
    summary, out, _ = _fly(run, **{"plant.link.uplink_loss": loss,
                                   "plant.link.downlink_loss": loss, "plant.link.seed": 3,
                                   "link.command_retries": _retries_for(loss)})
    _assert_flown_as_planned(summary, out, run, HOVER_ERR_LOSS_M)


#: The latency added: 200 ms each way. Tens of milliseconds (a Wi-Fi bridge, a relay) are flown
#: by tests/test_serial_flight.py, whose radio holds each setpoint 25-95 ms (the 50 ms case
#: flown here until 12-22 went for the suite's time).
@pytest.mark.parametrize("latency_s", [0.2])
def test_added_latency_both_ways_is_flown_through(tmp_path, latency_s):
    run = tmp_path / f"latency{int(1000 * latency_s)}ms"
    summary, out, _ = _fly(run, **{"plant.link.uplink_latency_s": latency_s,
                                   "plant.link.downlink_latency_s": latency_s})
    _assert_flown_as_planned(summary, out, run, HOVER_ERR_LATENCY_M[latency_s],
                             GS_LANDING_DRIFT_LATENCY_M[latency_s])


def test_an_outage_shorter_than_the_link_timeout_is_flown_through(tmp_path):
    """0.5 s without any message either way (link.link_timeout_s = 1 s): no failsafe, and the
    error is back to a fault-free flight's by the end of a hover 1 s longer (3 s after it)."""
    run = tmp_path / "outage0.5s"
    summary, out, _ = _fly(run, **{"plant.link.outages_s": [[6.0, 6.5]],
                                   "flight.duration_s": 4.0})
    counts = json.loads((run / "plant" / "counts.json").read_text())
    assert counts["uplink_lost"] > 0 and counts["downlink_lost"] > 0  # the outage happened
    _assert_flown_as_planned(summary, out, run, HOVER_ERR_OUTAGE_M)
    late = _hover_error(run, last_s=0.5)
    print(f"{run.name}: error over the last 0.5 s of the hover {100 * late:.1f} cm")
    assert late < CONVERGED_M


def test_a_long_outage_is_the_vehicles_failsafe_and_the_ground_station_sees_it_end(tmp_path):
    """3 s: the ground station notices within link.link_timeout_s, stops its setpoints; the
    vehicle's offboard-loss failsafe lands it; the link back, the ground station sees it in
    AUTO.LAND, waits for its disarm, and ends naming link_lost."""
    run = tmp_path / "outage3s"
    summary, out, _ = _fly(run, **{"plant.link.outages_s": [[6.0, 9.0]]})
    events = _events(run)
    fs = [e for e in events if e["event"] == "failsafe"]
    assert [(f["kind"], f["action"]) for f in fs] == [("link_lost", "the vehicle's own failsafe")]
    silent = float(fs[0]["text"].split("for ")[1].split(" s")[0])
    assert 1.0 <= silent < 1.1, fs  # noticed within link_timeout_s and a loop period
    back = [e for e in events if e["event"] == "link" and e["state"] == "back"]
    assert back and back[0]["mode"] == "AUTO.LAND", out
    assert any(e["event"] == "armed" and not e["armed"] for e in events), out
    assert summary["ending"] == {"exit_status": EXIT_FAILSAFE, "text": (
        "flight ended by failsafe link_lost (the vehicle's own failsafe), disarmed")}
    state = _assert_on_the_floor_disarmed_and_readable(run)
    drift, speed = _vehicle_landing_drift(state), _touchdown_speed(state)
    print(f"{run.name}: the vehicle's landing drifted {100 * drift:.1f} cm, "
          f"touchdown {speed:.2f} m/s")
    assert speed < TOUCHDOWN_SPEED_M_S
    assert drift < VEHICLE_LANDING_DRIFT_M


def test_a_station_gone_silent_is_the_vehicles_offboard_loss_at_its_timeout_exactly(tmp_path):
    """2 s in which the vehicle hears nothing from its ground station (``uplink_outages_s``: a
    stalled station; the vehicle is still heard): the vehicle's offboard-loss failsafe switches to
    AUTO.LAND COM_OF_LOSS_T (set by the station before arming: link.offboard_loss_timeout_s)
    after the last setpoint it received, to the physics step, in vehicle time; the station sees
    the mode it did not ask for (mode_change), and the flight ends on the floor, disarmed."""
    run = tmp_path / "silent"
    summary, out, _ = _fly(run, **{"plant.link.uplink_outages_s": [[10.0, 12.0]],
                                   "flight.duration_s": 8.0})
    counts = json.loads((run / "plant" / "counts.json").read_text())
    timeout = load_config(SCENARIO).link.offboard_loss_timeout_s
    period = 1.0 / load_config(SCENARIO).controller.rate_hz
    assert counts["downlink_lost"] == 0 and counts["uplink_lost"] > 0
    [loss] = counts["offboard_losses_s"]
    # The last setpoint came at most a control period before the silence; the loss is seen at
    # the physics step after its timeout ran out.
    assert 10.0 - period + timeout < loss <= 10.0 + timeout + 0.002, counts
    events = _events(run)
    # The station sees the mode in the vehicle's next HEARTBEAT (1 Hz) at the latest.
    assert any(e["event"] == "mode" and e["mode"] == "AUTO.LAND" and
               loss <= e["t"] <= loss + 1.0 + period for e in events), out
    assert any(e["event"] == "armed" and not e["armed"] for e in events), out
    assert summary["failsafes"] == ["mode_change"], out
    assert summary["ending"]["exit_status"] == EXIT_VEHICLE_TAKEN


def test_the_plant_killed_in_flight_is_link_lost_with_one_line_and_a_reviewable_run(tmp_path):
    run = tmp_path / "killed"
    t0 = time.monotonic()
    gcs = subprocess.Popen([*GCS, "sitl", SCENARIO, "--out", str(run),
                            *(a for k, v in SHORT.items() for a in ("--set", f"{k}={v}"))],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        plant_pid = _plant_pid(gcs)
        assert _wait_for(lambda: (run / "events.jsonl").exists() and "track" in _phases(run), 30)
        subprocess.run(["kill", "-KILL", str(plant_pid)], check=True)
        out, err = gcs.communicate(timeout=60)
    finally:
        if gcs.poll() is None:
            gcs.send_signal(signal.SIGKILL)
            gcs.wait(10)
    print(f"{run.name}: {time.monotonic() - t0:.1f} s wall")
    assert gcs.returncode == EXIT_FAILSAFE, (out, err)
    assert err.count("\n") == 1 and err.startswith("gcs-hybrid: flight ended by failsafe "), err
    assert "link_lost (the vehicle's own failsafe)" in err and "not heard for" in err, err
    fs = {e["kind"]: e for e in _events(run) if e["event"] == "failsafe"}
    assert "link_lost" in fs, fs
    silent = float(fs["link_lost"]["text"].split("for ")[1].split(" s")[0])
    assert silent < 1.1, fs  # noticed within link_timeout_s (1 s) and a loop period
    summary = json.loads((run / "summary.json").read_text())
    assert "link_lost" in summary["failsafes"] and summary["ending"]["exit_status"] == 3
    review = read_run(run)
    assert review.notes == [], review.notes
    assert main(["review", str(run), "--json"]) == 0
