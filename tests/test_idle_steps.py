"""A SITL flight in simulated time is deterministic, and passing idle physics steps
(:mod:`sitl_plant.idle_steps`) changes nothing: one scenario and seed flown twice, with
``plant.pass_idle_steps`` and without, logs the same on both sides (control.csv, events.jsonl,
summary.json, the vehicle's state.csv), value for value: only the wall-time figures and the
loopback ports (chosen free each run, named in a pre-flight check's text) differ. The scenario
goes through what sets the vehicle's timers and queues: uplink and downlink latency and loss, a
mocap dropout, an uplink outage long enough for PX4's offboard-loss failsafe (AUTO.LAND then
steps every step), the landing and the touchdown."""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

from gcs_hybrid.config import load_config
from gcs_hybrid.flight.sitl import run_sitl

FAULTS = {"flight.duration_s": 6.0, "trajectory.landing_s": 2.5, "flight.status_hz": 0.5,
          "plant.link.uplink_latency_s": 0.013, "plant.link.downlink_latency_s": 0.007,
          "plant.link.uplink_loss": 0.05, "plant.link.downlink_loss": 0.05,
          "mocap.dropouts_s": [[6.0, 6.15]]}
_PORT = re.compile(r"127\.0\.0\.1:\d+")
#: The summary's wall-clock figures (how long the run took on this machine).
WALL_KEYS = {"wall_s", "realtime_factor"}


def _fly(tmp_path: Path, name: str, pass_idle: bool, extra: dict) -> Path:
    run = tmp_path / name
    run.mkdir()
    cfg = load_config("config/scenarios/sitl_paper.yaml",
                      {**FAULTS, **extra, "plant.pass_idle_steps": pass_idle})
    run_sitl(cfg, run, io.StringIO())
    return run


def _vehicle_log(run: Path, t_end: float) -> list[str]:
    """The vehicle's state rows to the flight's end (after it, the vehicle runs on alone until
    the station's SIGTERM reaches it, a moment of wall time later)."""
    return [line for line in (run / "plant" / "state.csv").read_text().splitlines()
            if line[0].isalpha() or float(line.split(",", 1)[0]) <= t_end]


def _same_flight(tmp_path: Path, extra: dict) -> dict:
    """Fly with idle steps passed and with every step run; the vehicle's counts."""
    passed = _fly(tmp_path, "passed", True, extra)
    every = _fly(tmp_path, "every", False, extra)
    assert (passed / "control.csv").read_bytes() == (every / "control.csv").read_bytes()
    events = [_PORT.sub("PORT", (run / "events.jsonl").read_text()) for run in (passed, every)]
    assert events[0] == events[1]
    summaries = [{k: v for k, v in json.loads(_PORT.sub("PORT", (run / "summary.json")
                                                        .read_text())).items()
                  if k not in WALL_KEYS} for run in (passed, every)]
    assert summaries[0] == summaries[1]
    counts = [json.loads((run / "plant" / "counts.json").read_text()) for run in (passed, every)]
    # To the end of the flight or of the vehicle, whichever came first.
    t_end = min(json.loads(events[0].splitlines()[-1])["t"], counts[0]["vehicle_time_s"])
    rows = [_vehicle_log(run, t_end) for run in (passed, every)]
    assert len(rows[0]) > 100 * t_end and rows[0] == rows[1]
    loops = [c["realtime"] for c in counts]
    assert loops[1]["steps_passed"] == 0
    # Most steps before the autoland are passed; the autoland steps every step. Measured: 49 %
    # while the station ignored the vehicle's AUTO.LAND (the flight ended 10.7 s in), 35 % since
    # it hands the vehicle over at once and waits for its landing (14.4 s, 5.4 s of AUTO.LAND).
    assert loops[0]["steps_passed"] > 0.3 * (loops[0]["steps"] + loops[0]["steps_passed"])
    return counts[0]


def test_a_faulty_flight_flown_twice_logs_the_same_with_idle_steps_passed_or_not(
        tmp_path: Path) -> None:
    counts = _same_flight(tmp_path, {"plant.link.uplink_outages_s": [[8.0, 9.5]]})
    assert counts["uplink_lost"] > 0 and counts["downlink_lost"] > 0
    assert counts["mocap"]["dropped_scheduled"] > 0
    assert counts["offboard_losses_s"]  # AUTO.LAND flew it down
