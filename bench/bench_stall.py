"""Stalls in real time (issue 19): short flights of the paper's circle (``gcs-hybrid sitl
--realtime``, both processes on the wall clock) beside a busy loop (a process spinning on a
core), the ground station or the SITL vehicle stopped (SIGSTOP, then SIGCONT) for a while.

The matrix: the station stopped 100, 300 and 450 ms mid-flight (``MID_FLIGHT_S`` into the
circle) and at the arm; the vehicle stopped 100, 200, 300 and 400 ms mid-flight; each case
flown ``FLIGHTS`` times. Per case: the failsafes (goal 0; their kinds in the row's name), the
largest position error |p - pd| from the stall to the end of the flight [mm] (at the arm it
holds the takeoff's transient too), and the flights that converged (the summary's
``converged``). A flight whose moment never came (a NO-GO under load, an early exit) is not
counted and the row's name says why.

``python -m bench.bench_stall [--quick] [--flights N] [--keep DIR]`` prints the table;
``--quick`` flies one case each of the station and the vehicle (300 ms mid-flight), once;
``--keep`` keeps the flights' run directories for review.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from enum import Enum
from pathlib import Path

import numpy as np

from bench.machine import load_average
from bench.table import Row, print_table
from gcs_hybrid.clock import wall
from gcs_hybrid.review.run_reader import read_control_csv, read_events

SCENARIO = "config/scenarios/sitl_paper.yaml"
#: The paper's scenario shortened: a 12 s circle (the summary's ``converged`` judges its last
#: 10 s, which hold the mid-flight stall), a 3 s takeoff, a 2.5 s landing; status lines at 4 Hz
#: (their run time finds the moment mid-flight).
SETTINGS = {"flight.duration_s": 12.0, "trajectory.takeoff_s": 3.0, "trajectory.landing_s": 2.5,
            "flight.status_hz": 4.0}
#: How far into the circle the mid-flight stall comes [s] (one status period later at most).
MID_FLIGHT_S = 2.0
#: Half the precision of a status line's printed run time [s].
STATUS_ROUNDING_S = 0.05
FLIGHTS = 2
#: Longest waits [s, wall]: for the moment to stop a process, and for the flight's end after it.
WAIT_S, FLIGHT_S = 90.0, 120.0
POLL_S = 0.005
GCS = [sys.executable, "-m", "gcs_hybrid.cli"]
_STATUS_TRACK = re.compile(r"^track\s+t=\s*(\d+(?:\.\d+)?)s", re.MULTILINE)
_PLANT_PID = re.compile(r"^sitl: plant pid (\d+),", re.MULTILINE)


class Moment(Enum):
    MID_FLIGHT = "mid-flight"
    AT_ARM = "at the arm"


@dataclass(frozen=True)
class Case:
    """Who is stopped (``"station"`` or ``"vehicle"``), for how long [s], and when."""

    who: str
    stop_s: float
    moment: Moment

    @property
    def tag(self) -> str:
        return f"{self.who} stopped {1e3 * self.stop_s:.0f} ms {self.moment.value}"


MATRIX = (*(Case("station", s, m) for m in Moment for s in (0.1, 0.3, 0.45)),
          *(Case("vehicle", s, Moment.MID_FLIGHT) for s in (0.1, 0.2, 0.3, 0.4)))
QUICK = (Case("station", 0.3, Moment.MID_FLIGHT), Case("vehicle", 0.3, Moment.MID_FLIGHT))


@dataclass(frozen=True)
class Stalled:
    """One flight: the stop as measured [s, wall], the failsafes (kinds, and their texts), the
    largest position error after the stall [m], whether it converged; ``why`` is "" for a
    flight counted, else why it is not (the moment never came, no summary)."""

    stopped_s: float
    failsafes: tuple[str, ...]
    texts: tuple[str, ...]
    max_error_m: float
    converged: bool
    why: str = ""


def _lines(path: Path) -> str:
    """The complete lines written to ``path`` so far ("" before it exists)."""
    text = path.read_text(errors="replace") if path.exists() else ""
    return text[:text.rfind("\n") + 1]


def mid_flight(run: Path, log: Path) -> float | None:
    """Run time [s] (at most) of the first status line ``MID_FLIGHT_S`` after the circle's
    first, None before it."""
    track = [float(t) for t in _STATUS_TRACK.findall(_lines(log))]
    later = [t for t in track if t >= track[0] + MID_FLIGHT_S]
    return later[0] - STATUS_ROUNDING_S if later else None


def at_arm(run: Path, log: Path) -> float | None:
    """Run time [s] of the vehicle's arm as heard, None before it."""
    return next((e["t"] for e in read_events(run / "events.jsonl", [])
                 if e["event"] == "armed" and e.get("armed")), None)


WHEN: dict[Moment, Callable[[Path, Path], float | None]] = {
    Moment.MID_FLIGHT: mid_flight, Moment.AT_ARM: at_arm}


@contextmanager
def busy_loop() -> Iterator[None]:
    """A process spinning on a core while the block runs."""
    proc = subprocess.Popen([sys.executable, "-c", "while 1: pass"])
    try:
        yield
    finally:
        proc.kill()
        proc.wait()


def stop(pid: int, seconds: float) -> float:
    """Stop process ``pid`` for ``seconds`` [s, wall]; how long it was stopped [s]."""
    watch = wall.Stopwatch()
    os.kill(pid, signal.SIGSTOP)
    try:
        wall.blocking_sleep(seconds)
    finally:
        os.kill(pid, signal.SIGCONT)
    return watch.elapsed()


def _wait_for(case: Case, run: Path, log: Path, gcs: subprocess.Popen) -> float | None:
    """Run time [s] of the case's moment once it comes; None if the station exits first or
    it does not come within WAIT_S."""
    waited = wall.Stopwatch()
    while (t := WHEN[case.moment](run, log)) is None:
        if gcs.poll() is not None or waited.elapsed() > WAIT_S:
            return None
        wall.blocking_sleep(POLL_S)
    return t


def _last_line(log: Path) -> str:
    lines = [line for line in _lines(log).splitlines() if line.strip()]
    return lines[-1].strip() if lines else "no output"


def _outcome(run: Path, t_stall: float, stopped_s: float, returncode: int) -> Stalled:
    """What the flight in ``run`` did from the stall at run time ``t_stall`` [s] on."""
    if not (run / "summary.json").exists():
        return Stalled(stopped_s, (), (), float("nan"), False, f"exit {returncode}, no summary")
    summary = json.loads((run / "summary.json").read_text())
    texts = tuple(f"{e['kind']}: {e.get('text', '')}" for e in read_events(run / "events.jsonl", [])
                  if e["event"] == "failsafe")
    return Stalled(stopped_s, tuple(summary["failsafes"]), texts, _largest_error(run, t_stall),
                   bool(summary.get("converged", False)))


def _largest_error(run: Path, t_stall: float) -> float:
    """The largest |p - pd| [m] in ``run``'s control.csv from run time ``t_stall`` [s] on
    (NaN without a control row then: a flight that ended before its takeoff)."""
    path = run / "control.csv"
    table = read_control_csv(path, []) if path.exists() else {}
    if len(table.get("t", ())) == 0:
        return float("nan")
    err = np.stack([table[f"p_{a}"] - table[f"pd_{a}"] for a in "xyz"], axis=1)
    after = err[table["t"] >= t_stall]
    return float(np.max(np.linalg.norm(after, axis=1))) if len(after) else float("nan")


def fly(case: Case, run: Path) -> Stalled:
    """Fly ``case`` once in ``run`` (the station's output beside it, ``run``.log)."""
    log = run.with_suffix(".log")
    sets = [arg for key, value in SETTINGS.items() for arg in ("--set", f"{key}={value}")]
    with busy_loop(), log.open("w") as out:
        gcs = subprocess.Popen([*GCS, "sitl", SCENARIO, "--realtime", "--out", str(run), *sets],
                               stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        try:
            t_stall = _wait_for(case, run, log, gcs)
            if t_stall is None:
                gcs.kill()
                gcs.wait()
                return Stalled(float("nan"), (), (), float("nan"), False,
                               f"{case.moment.value} never came: {_last_line(log)}")
            pid = gcs.pid if case.who == "station" else int(_PLANT_PID.findall(_lines(log))[0])
            stopped_s = stop(pid, case.stop_s)
            returncode = gcs.wait(FLIGHT_S)
        finally:
            if gcs.poll() is None:
                gcs.kill()
                gcs.wait()
    return _outcome(run, t_stall, stopped_s, returncode)


def _stopped(flights: list[Stalled]) -> str:
    """The stops as measured: "301 ms", or their range "301-321 ms"."""
    ms = sorted(round(1e3 * f.stopped_s) for f in flights)
    return "-" if not ms else f"{ms[0]} ms" if ms[0] == ms[-1] else f"{ms[0]}-{ms[-1]} ms"


def rows(case: Case, flights: list[Stalled]) -> list[Row]:
    """The case's rows: failsafes (goal 0), the largest error after the stall, flights
    converged (all of them)."""
    counted = [f for f in flights if not f.why]
    kinds = Counter(k for f in counted for k in f.failsafes)
    named = ": " + ", ".join(f"{k} x{n}" for k, n in kinds.items()) if kinds else ""
    left = [f.why for f in flights if f.why]
    tag = f"{case.tag}, {len(flights)} flight" + ("s" if len(flights) > 1 else "")
    uncounted = f" ({len(left)} not counted: {left[0]})" if left else ""
    none = not counted
    return [(f"{tag}{uncounted}: failsafes{named}",
             float("nan") if none else float(sum(kinds.values())), "", "<= 0"),
            (f"{tag}: largest |error| after the stall (stopped {_stopped(counted)})",
             float("nan") if none else 1e3 * max(f.max_error_m for f in counted), "mm"),
            (f"{tag}: flights converged", float(sum(f.converged for f in counted)), "",
             f">= {len(flights)}")]


def _quiet(text: str) -> None:
    """No progress notes."""


@contextmanager
def _run_dir(keep: Path | None, name: str) -> Iterator[Path]:
    """Where a flight's run directory goes: ``keep``/``name`` (kept), else a temporary one."""
    if keep is not None:
        keep.mkdir(parents=True, exist_ok=True)
        yield keep / name
        return
    with tempfile.TemporaryDirectory() as tmp:
        yield Path(tmp) / "run"


def run(quick: bool = False, note: Callable[[str], None] = _quiet, flights: int | None = None,
        keep: Path | None = None) -> Iterator[Row]:
    """Each case's rows as its flights land: the MATRIX flown FLIGHTS times, or (``quick``)
    QUICK once; ``flights`` overrides the count; ``keep``: the flights' run directories (and
    the station's output beside each) are kept there."""
    cases, n = (QUICK, 1) if quick else (MATRIX, FLIGHTS)
    n = flights or n
    for case in cases:
        flown = []
        for i in range(n):
            note(f"{case.tag}: flight {i + 1} of {n}")
            with _run_dir(keep, f"{case.tag.replace(' ', '-')}-{i + 1}") as run_dir:
                flown.append(fly(case, run_dir))
            f = flown[-1]
            note(f"{case.tag}: flight {i + 1} of {n}: " + (f.why or (
                f"stopped {1e3 * f.stopped_s:.0f} ms, failsafes {list(f.texts) or 'none'}, "
                f"largest error {1e3 * f.max_error_m:.1f} mm, converged {f.converged}")))
        yield from rows(case, flown)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m bench.bench_stall",
                                 description="stalls in real time beside a busy loop (issue 19)")
    ap.add_argument("--quick", action="store_true",
                    help="one case each of the station and the vehicle, flown once")
    ap.add_argument("--flights", type=int, help="flights per case")
    ap.add_argument("--keep", type=Path, metavar="DIR",
                    help="keep each flight's run directory (and the station's output) in DIR")
    args = ap.parse_args(argv)
    print_table(run(args.quick, lambda text: print(f"bench_stall: {text}", file=sys.stderr,
                                                   flush=True), args.flights, args.keep),
                f"stalls in real time beside a busy loop (load average {load_average()})")


if __name__ == "__main__":
    main()
