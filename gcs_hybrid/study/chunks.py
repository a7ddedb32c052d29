"""A sweep directory: ``sweep.json`` (what is swept), ``chunks/NNNNN.csv`` (each chunk's rows,
written atomically as it finishes), ``results.csv`` (every flight's row, in flight order) and
``summary.json``.

A chunk file is written to a temporary file and renamed into place, so it is complete or
absent: a sweep killed mid-way leaves only whole chunks, and a chunk is done when its file holds
the rows of exactly its flights (a shorter one, from a run with ``--limit``, is flown again).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from gcs_hybrid.errors import RunDirError

SWEEP_FILE = "sweep.json"
RESULTS_FILE = "results.csv"
SUMMARY_FILE = "summary.json"
CHUNKS_DIR = "chunks"


def chunk_ranges(flights: int, size: int) -> list[range]:
    """The flights of each chunk: consecutive runs of ``size`` (the last one shorter)."""
    return [range(start, min(start + size, flights)) for start in range(0, flights, size)]


def chunk_path(out: Path, k: int) -> Path:
    return out / CHUNKS_DIR / f"{k:05d}.csv"


def cell(value: Any) -> str:
    """A value as written in a results cell: true/false, integers, floats as repr (read back
    exactly; NaN as ``nan``), text as it is."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    return str(value)


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def csv_text(rows: Sequence[Mapping[str, Any]]) -> str:
    """Rows as CSV: a header of every column in order of first appearance, then one line per
    row (an absent column is empty)."""
    columns = list(dict.fromkeys(k for row in rows for k in row))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, columns, restval="", lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: cell(v) for k, v in row.items()} for row in rows)
    return buf.getvalue()


def read_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def write_chunk(out: Path, k: int, rows: Sequence[Mapping[str, Any]]) -> list[dict[str, str]]:
    """Write chunk ``k``'s rows, atomically; return them as their cells (as read back)."""
    _write_atomic(chunk_path(out, k), csv_text(rows))
    return [{key: cell(v) for key, v in row.items()} for row in rows]


def done_chunk(out: Path, k: int, flights: range) -> list[dict[str, str]] | None:
    """Chunk ``k``'s rows if its file holds exactly ``flights``, else None."""
    path = chunk_path(out, k)
    if not path.is_file():
        return None
    rows = read_rows(path)
    return rows if [r.get("flight") for r in rows] == [str(i) for i in flights] else None


def open_sweep_dir(out: Path, identity: Mapping[str, Any]) -> None:
    """Create ``out`` for the sweep ``identity`` (JSON-able) or take it up again: a directory
    holding another sweep's ``sweep.json``, or files but none, is refused."""
    try:
        (out / CHUNKS_DIR).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunDirError(f"--out {out}: cannot create ({exc.strerror})") from None
    marker = out / SWEEP_FILE
    plain = json.loads(json.dumps(identity))
    if marker.is_file():
        if json.loads(marker.read_text(encoding="utf-8")) != plain:
            raise RunDirError(f"--out {out}: expected this sweep's directory or a new one, got "
                              f"another sweep's ({SWEEP_FILE} differs)")
        return
    if any(p.name != CHUNKS_DIR for p in out.iterdir()) or any((out / CHUNKS_DIR).iterdir()):
        raise RunDirError(f"--out {out}: expected an empty or new directory, or a sweep's")
    _write_atomic(marker, json.dumps(plain, indent=1) + "\n")


def write_results(out: Path, rows: Sequence[Mapping[str, Any]],
                  summary: Mapping[str, Any]) -> None:
    """results.csv and summary.json, each atomically."""
    _write_atomic(out / RESULTS_FILE, csv_text(rows))
    _write_atomic(out / SUMMARY_FILE, json.dumps(summary, indent=2) + "\n")
