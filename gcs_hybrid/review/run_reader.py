"""Reading a run for review: a run directory (README "Run directories") or a tlog alone.

Only a missing or unreadable path, or a control.csv without a header, is fatal
(:class:`ReviewError`). Everything else that is missing, malformed or cut short becomes a
:class:`Note` and the run is reviewed with what it holds: control.csv up to its last complete row,
events.jsonl without an unfinished last line, link.tlog up to its last complete frame.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from gcs_hybrid.errors import ReviewError
from gcs_hybrid.review.tlog import Tlog, TlogError, read_tlog
from gcs_hybrid.runlog.schema import CONTROL

#: The files of a run directory, in the order they are read.
RUN_FILES = ("config.yaml", "control.csv", "events.jsonl", "summary.json", "link.tlog")


@dataclass(frozen=True)
class Note:
    """Something the review found about a file: ``kind`` is ``missing`` (file or columns absent),
    ``cut`` (ends mid-row, mid-line or mid-frame) or ``bad`` (malformed content skipped)."""

    file: str
    kind: str
    message: str

    def __str__(self) -> str:
        return f"{self.file}: {self.message}"


@dataclass
class Run:
    """One run as read: ``table`` maps control.csv's column names to arrays (rows up to the last
    complete one; empty if there is no control.csv), ``events`` the events.jsonl objects,
    ``summary`` and ``config`` the parsed files (empty if absent), ``tlog`` the link log."""

    path: Path
    name: str
    table: dict[str, np.ndarray]
    events: list[dict]
    summary: dict
    config: dict
    tlog: Tlog | None
    notes: list[Note]

    def has(self, *columns: str) -> bool:
        """True if control.csv has every one of ``columns`` and at least one row."""
        return all(c in self.table for c in columns) and len(self.table.get("t", ())) > 0

    def xyz(self, prefix: str) -> np.ndarray:
        """Columns ``prefix_x``, ``prefix_y``, ``prefix_z`` as an (n, 3) array."""
        return np.stack([self.table[f"{prefix}_{a}"] for a in "xyz"], axis=1)

    @property
    def h0(self) -> int | None:
        h0 = self.config.get("controller", {}).get("h0", self.summary.get("h0"))
        return None if h0 is None else int(h0)

    @property
    def label(self) -> str:
        """The legend entry: the run's name and, if known, h0 (as Figs. 2 and 3)."""
        return self.name if self.h0 is None else f"{self.name} (h0 = {self.h0:+d})"

    @property
    def max_thrust_N(self) -> float | None:
        """vehicle.max_thrust_N [N] from config.yaml, if given."""
        value = self.config.get("vehicle", {}).get("max_thrust_N")
        return None if value is None else float(value)

    @property
    def max_rate_rad_s(self) -> np.ndarray | None:
        """vehicle.max_rate_deg_s from config.yaml, in rad/s (roll, pitch, yaw), if given."""
        value = self.config.get("vehicle", {}).get("max_rate_deg_s")
        return None if value is None else np.radians(np.asarray(value, dtype=float))

    @property
    def cuts(self) -> list[Note]:
        return [n for n in self.notes if n.kind == "cut"]


def read_run(path: str | Path) -> Run:
    """A run directory, a directory holding only a tlog, or a tlog file."""
    path = Path(path)
    if not path.exists():
        raise ReviewError(f"{path}: no such file or directory; expected a run directory "
                          "(control.csv, events.jsonl, ...) or a .tlog file")
    if path.is_file():
        return _tlog_only(path)
    if not (path / "control.csv").exists():
        tlogs = sorted(path.glob("*.tlog"))
        if len(tlogs) == 1:
            return _tlog_only(tlogs[0], name=path.name)
        raise ReviewError(f"{path}: expected a run directory with control.csv, or a single "
                          f".tlog (found {len(tlogs)})")
    notes: list[Note] = []
    config = _read_mapping(path / "config.yaml", yaml.safe_load, notes)
    table = read_control_csv(path / "control.csv", notes)
    events = read_events(path / "events.jsonl", notes)
    summary = _read_mapping(path / "summary.json", json.loads, notes)
    tlog = _read_tlog(path / "link.tlog", notes) if (path / "link.tlog").exists() else None
    if tlog is None:
        notes.append(Note("link.tlog", "missing", "not present (a simulated run has none): "
                          "no link rates or losses"))
    return Run(path, path.name, table, events, summary, config, tlog, notes)


def _tlog_only(path: Path, name: str | None = None) -> Run:
    notes: list[Note] = []
    tlog = _read_tlog(path, notes)
    notes.append(Note(path.name, "missing", "a tlog alone: no control.csv (no reference, "
                      "controller states or timing), no config.yaml (no limits)"))
    return Run(path, name or path.stem, {}, [], {}, {}, tlog, notes)


def _read_tlog(path: Path, notes: list[Note]) -> Tlog:
    try:
        tlog = read_tlog(path)
    except OSError as exc:
        raise ReviewError(f"{path}: cannot read ({exc.strerror})") from exc
    except TlogError as exc:
        raise ReviewError(f"{path}: cannot read: {exc}; expected a MAVLink tlog") from exc
    if tlog.cut:
        notes.append(Note(path.name, "cut", f"cut mid-frame: the last "
                          f"{tlog.size_bytes - tlog.complete_bytes} bytes are not a complete "
                          f"record; reviewed up to byte {tlog.complete_bytes}"))
    if tlog.bad_frames:
        notes.append(Note(path.name, "bad", f"{tlog.bad_frames} undecodable frames skipped"))
    return tlog


def _read_mapping(path: Path, parse, notes: list[Note]) -> dict:
    if not path.exists():
        notes.append(Note(path.name, "missing", "not present"))
        return {}
    try:
        data = parse(path.read_text())
    except (ValueError, yaml.YAMLError) as exc:
        notes.append(Note(path.name, "bad", f"not readable ({type(exc).__name__}); ignored"))
        return {}
    if not isinstance(data, dict):
        notes.append(Note(path.name, "bad", "expected a mapping at the top level; ignored"))
        return {}
    return data


def read_control_csv(path: Path, notes: list[Note]) -> dict[str, np.ndarray]:
    """control.csv as columns, up to its last complete row.

    A row is complete if it ends with a line end (the writer ends every row with one) and holds
    one number per column; reading stops at the first row that is not, with a ``cut`` note if it
    is the unfinished last line and a ``bad`` note otherwise.
    """
    try:
        text = path.read_text(errors="replace")
    except OSError as exc:
        raise ReviewError(f"{path}: cannot read ({exc.strerror})") from exc
    lines = text.split("\n")
    names = [n.strip() for n in lines[0].strip().split(",")]
    if "t" not in names or not all(n and not _is_number(n) for n in names):
        raise ReviewError(f"{path}: expected a header row of column names (t, p_x, ...)")
    unfinished = lines[-1] if len(lines) > 1 and lines[-1].strip() else None
    body = [ln.rstrip("\r") for ln in lines[1:-1]]
    rows: list[list[float]] = []
    for i, line in enumerate(body):
        if not line.strip():
            continue
        row = _parse_row(line, len(names))
        if row is None:
            notes.append(Note(path.name, "bad", f"row {i + 1} is malformed; reviewed the "
                              f"{len(rows)} rows before it, {len(body) - i} lines ignored"))
            unfinished = None
            break
        rows.append(row)
    if unfinished is not None:
        n_fields = len(unfinished.split(","))
        t_last = f", t = {rows[-1][names.index('t')]:.3f} s" if rows else ""
        notes.append(Note(path.name, "cut", f"cut mid-row (last line: {n_fields} of "
                          f"{len(names)} fields, no line end); reviewed up to row {len(rows)}"
                          f"{t_last}"))
    absent = [c for c in CONTROL.columns if c not in names]
    if absent:
        notes.append(Note(path.name, "missing", f"no column(s) {', '.join(absent)}: "
                          "what needs them is left out"))
    data = np.array(rows, dtype=float).reshape(len(rows), len(names))
    return {name: data[:, j] for j, name in enumerate(names)}


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _parse_row(line: str, n: int) -> list[float] | None:
    fields = line.split(",")
    if len(fields) != n:
        return None
    try:
        return [float(f) for f in fields]
    except ValueError:
        return None


def read_events(path: Path, notes: list[Note]) -> list[dict]:
    """events.jsonl's objects; an unfinished last line is a ``cut`` note, any other line that is
    not an object with ``t`` [s] and ``event`` a ``bad`` note; both are skipped."""
    if not path.exists():
        notes.append(Note(path.name, "missing", "not present: no phases, jumps or failsafes"))
        return []
    text = path.read_text(errors="replace")
    lines = text.split("\n")
    events: list[dict] = []
    bad: list[int] = []
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
        except ValueError:
            obj = None
        if (isinstance(obj, dict) and "event" in obj and isinstance(obj.get("t"), (int, float))
                and math.isfinite(obj["t"])):
            events.append(obj)
        elif i == len(lines) - 1:
            notes.append(Note(path.name, "cut", f"cut mid-line (line {i + 1} unfinished); "
                              f"reviewed the {len(events)} events before it"))
        else:
            bad.append(i + 1)
    if bad:
        notes.append(Note(path.name, "bad", f"line(s) {', '.join(map(str, bad))} are not "
                          "objects with 't' and 'event'; skipped"))
    return events
