"""Run directories under ``logs/``: config.yaml, control.csv, events.jsonl, summary.json."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import yaml

from gcs_hybrid.clock import wall
from gcs_hybrid.config import Config
from gcs_hybrid.errors import RunDirError


def new_run_dir(cfg: Config, out: str | Path | None = None) -> Path:
    """``out`` if given, else ``<sim.logs_dir>/<sim.name>-<UTC time>``; created, must be empty."""
    if out is None:
        stamp = wall.utc_stamp()
        out = Path(cfg.sim.logs_dir) / f"{cfg.sim.name}-{stamp}"
    path = Path(out)
    path.mkdir(parents=True, exist_ok=True)
    if any(path.iterdir()):
        raise RunDirError(f"--out {path}: expected an empty or new directory")
    return path


def write_config(path: Path, cfg: Config) -> None:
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
