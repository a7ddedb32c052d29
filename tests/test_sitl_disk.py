"""A SITL flight outlives its disk, and the station's cleanup never stops the vehicle flying.
Both flights in simulated time (``gcs-hybrid sitl``'s default), shortened (3 s of circle, a
2.5 s landing).

- ``gcs-hybrid sitl`` under a file size limit (RLIMIT_FSIZE, SIGXFSZ ignored, as ``ulimit -f``
  does; the plant, its child, inherits it) that its logs pass mid-flight: each log that hits it
  is warned of once and written no more, the flight flies on, lands and disarms, the summary is
  printed, and the exit status is 4 (flown, the log lost), its line naming the files.
- A flight that ends with an error while the vehicle is in the air: the vehicle lands itself (its
  offboard-loss failsafe) and the plant exits by itself before the station stops it.
"""

from __future__ import annotations

import io
import json
import resource
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gcs_hybrid.config import load_config
from gcs_hybrid.control.kernel import load_kernel
from gcs_hybrid.control.params import ControlParams
from gcs_hybrid.flight.ending import EXIT_LOG_LOST
from gcs_hybrid.flight.sitl import run_sitl
from gcs_hybrid.runlog.flight_log import FlightLog

SCENARIO = "config/scenarios/sitl_paper.yaml"
SHORT = {"flight.duration_s": 3.0, "trajectory.landing_s": 2.5, "flight.status_hz": 0.5}
GCS = [sys.executable, "-m", "gcs_hybrid.cli"]
#: The file size limit [bytes]: control.csv (some 26 kB/s in flight) passes it in the circle,
#: link.tlog, the plant's state.csv and its link.tlog in the takeoff; events.jsonl and
#: summary.json (a few kB) stay under it.
FILE_LIMIT_B = 150_000
EFBIG = "[Errno 27] File too large"


def _events(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "events.jsonl").read_text().splitlines()]


def _limit_file_size() -> None:
    """In the child, before it runs: what ``ulimit -f`` does (writes past the limit fail with
    EFBIG instead of the process being killed by SIGXFSZ)."""
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE,
                       (FILE_LIMIT_B, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))


def test_a_flight_whose_log_passes_the_file_size_limit_flies_on_lands_and_exits_4(tmp_path):
    cfg = load_config(SCENARIO)
    params = ControlParams.from_config(cfg)
    load_kernel(params.level, params.pos.sat.name)  # compiled here, not under the limit
    run = tmp_path / "run"
    sets = [arg for key, value in SHORT.items() for arg in ("--set", f"{key}={value}")]
    done = subprocess.run([*GCS, "sitl", SCENARIO, "--out", str(run), *sets],
                          capture_output=True, text=True, timeout=120,
                          preexec_fn=_limit_file_size)
    # One warning per file that hit the limit, naming it, then the ending's line; no traceback.
    *warnings, ending = done.stderr.splitlines()
    assert done.returncode == EXIT_LOG_LOST, done.stdout + done.stderr
    assert sorted(Path(w.split(": ")[1]).name for w in warnings) == ["control.csv", "link.tlog"]
    assert all(w.startswith(f"warning: {run}/") and EFBIG in w for w in warnings), warnings
    head, files = ending.split(": the run log was lost: ")
    assert head == "gcs-hybrid"  # the files in the order they were lost
    assert sorted(files.split(", ")) == [f"control.csv ({EFBIG})", f"link.tlog ({EFBIG})"]
    # The flight flew on: its landing, the vehicle's land detector (the disarm is accepted, not
    # refused as "not landed"), the vehicle's disarm.
    events = _events(run)
    phases = [e["phase"] for e in events if e["event"] == "phase"]
    assert phases[-4:] == ["track", "land", "touchdown", "disarmed"], done.stdout
    texts = [e.get("text", "") for e in events if e["event"] == "statustext"]
    assert "Disarmed by external command" in texts
    assert not any("not landed" in text for text in texts), texts
    assert [e["armed"] for e in events if e["event"] == "armed"] == [True, False]
    # control.csv stops at the limit, in the circle; the summary is made from memory.
    table = (run / "control.csv").read_text()
    assert len(table) <= FILE_LIMIT_B
    t_cut = float(table[:table.rfind("\n")].rsplit("\n", 1)[1].split(",", 1)[0])
    t_track = next(e["t"] for e in events if e.get("phase") == "track")
    t_land = next(e["t"] for e in events if e.get("phase") == "land")
    assert t_track < t_cut < t_land
    summary = json.loads((run / "summary.json").read_text())
    assert summary["ending"]["exit_status"] == EXIT_LOG_LOST
    assert summary["log_lost"] == {"control.csv": EFBIG, "link.tlog": EFBIG}
    # The trajectory's figures span it to the landing, beyond the cut: the rows after it too.
    assert summary["duration_s"] == pytest.approx(t_land - t_track, abs=0.05)
    assert summary["duration_s"] > t_cut - t_track + 1.0
    assert summary["failsafes"] == [] and "converged" in done.stdout
    # The vehicle lost its logs too, and flew on (stopped after the station saw it disarmed).
    plant_out = (run / "plant" / "stdout.log").read_text()
    assert f"plant/state.csv: {EFBIG}" in plant_out and "stopped (SIGTERM)" in plant_out


def test_a_flight_that_ends_with_an_error_in_the_air_lets_the_vehicle_land_first(
        tmp_path, monkeypatch):
    """A bug raised in the circle (the 300th control row, ~6 s after the takeoff's start): the
    error reaches the caller, after the vehicle landed itself and its plant exited by itself."""
    row = FlightLog.row

    def failing(self: FlightLog, values) -> None:  # type: ignore[no-untyped-def]
        if self.rows == 300:
            raise RuntimeError("a bug in the flight")
        row(self, values)

    monkeypatch.setattr(FlightLog, "row", failing)
    run = tmp_path / "run"
    run.mkdir()
    out = io.StringIO()
    with pytest.raises(RuntimeError, match="a bug in the flight"):
        run_sitl(load_config(SCENARIO, SHORT), run, out)
    assert ("sitl: the flight ended in its track phase, the vehicle last heard armed: it lands "
            "itself") in out.getvalue()
    assert "sitl: the plant exited by itself (status 0)" in out.getvalue()
    plant_out = (run / "plant" / "stdout.log").read_text()
    assert "stopped (landed and disarmed after offboard loss)" in plant_out, plant_out
    state = np.genfromtxt(run / "plant" / "state.csv", delimiter=",", names=True)
    t_error = float((run / "control.csv").read_text().splitlines()[-1].split(",", 1)[0])
    flying = state["t_s"] <= t_error
    assert state["z_m"][flying][-1] < -0.3  # it was in the air at the error
    assert state["z_m"][-1] > -0.05 and state["armed"][-1] == 0 and state["landed"][-1] == 1
