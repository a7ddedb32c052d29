"""Run directories under ``logs/``: config.yaml, control.csv, events.jsonl, summary.json.

A directory that cannot be a run directory (a file, under a file, a parent that cannot be
created, not writable, not empty) and a write that fails before anything is flown are a
:class:`~gcs_hybrid.errors.RunDirError`: one line naming the directory and why."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import yaml

from gcs_hybrid.clock import wall
from gcs_hybrid.config import Config
from gcs_hybrid.errors import RunDirError


def new_run_dir(cfg: Config, out: str | Path | None = None) -> Path:
    """``out`` if given, else ``<sim.logs_dir>/<sim.name>-<UTC time>``; created, must be an
    empty directory this process can write into."""
    named = "--out" if out is not None else "sim.logs_dir"
    if out is None:
        stamp = wall.utc_stamp()
        out = Path(cfg.sim.logs_dir) / f"{cfg.sim.name}-{stamp}"
    path = Path(out)
    try:
        path.mkdir(parents=True, exist_ok=True)
        empty = not any(path.iterdir())
    except OSError as exc:
        raise RunDirError(f"{named} {path}: cannot be the run directory: "
                          f"{_why(path, exc)}") from None
    if not empty:
        raise RunDirError(f"{named} {path}: expected an empty or new directory")
    try:
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise RunDirError(f"{named} {path}: cannot be the run directory: not writable "
                          f"({exc.strerror})") from None
    return path


def _why(path: Path, error: OSError) -> str:
    """Why ``path`` could not be made a directory (``error``, met making or listing it)."""
    for where in (path, *path.parents):
        if os.path.exists(where):  # False, not an error, where it cannot be looked at
            if not os.path.isdir(where):
                return "it is a file" if where == path else f"{where} is a file"
            break
    return f"{error.strerror}: {error.filename}"


@contextmanager
def writing(path: Path, what: str) -> Iterator[None]:
    """The writes of ``what`` into run directory ``path``, where a failure ends the run (a
    flight's start, a simulation's results): an ``OSError`` is a RunDirError naming them and
    the error."""
    try:
        yield
    except OSError as exc:
        raise RunDirError(f"run directory {path}: cannot write {what}: {exc.strerror}") from None


def write_config(path: Path, cfg: Config) -> None:
    """config.yaml (RunDirError if it cannot be written)."""
    with writing(path, "config.yaml"):
        (path / "config.yaml").write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))


def write_table(path: Path, columns: Sequence[str], table: np.ndarray) -> None:
    """control.csv: a header row, then one row per control step (``%.9g``)."""
    np.savetxt(path / "control.csv", table, delimiter=",", header=",".join(columns),
               comments="", fmt="%.9g")


def write_summary(path: Path, summary: dict[str, object]) -> None:
    (path / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")


def write_events(path: Path, events: Sequence[dict]) -> None:
    """events.jsonl: one JSON object per line, each with ``t`` [s] and ``event``."""
    with (path / "events.jsonl").open("w") as f:
        for e in events:
            f.write(json.dumps(e) + "\n")
