"""The run directory of a flight, written as it happens: ``control.csv`` (a row per control
step), ``events.jsonl`` (a line per event), ``link.tlog``; ``config.yaml`` first and
``summary.json`` last. Everything is flushed at least every ``flush_s`` (100 ms), so a SIGKILL
loses at most that much; a cut last line is what a reader has to expect."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TextIO

from gcs_hybrid.config import Config
from gcs_hybrid.mavlink.tlog import TlogWriter
from gcs_hybrid.runlog.run_dir import write_config, write_summary


class FlightLog:
    """Streaming writer of one run directory (``path`` must exist and be empty)."""

    def __init__(self, path: Path, cfg: Config, columns: Sequence[str],
                 clock: Callable[[], float], flush_s: float = 0.1) -> None:
        self.path = path
        write_config(path, cfg)
        self.columns = tuple(columns)
        self.clock, self.flush_s = clock, flush_s
        self._csv: TextIO = (path / "control.csv").open("w")
        self._csv.write(",".join(self.columns) + "\n")
        self._csv.flush()
        self._events: TextIO = (path / "events.jsonl").open("w")
        self.tlog = TlogWriter(path / "link.tlog")
        self._last_flush = clock()
        self.rows = 0

    def row(self, values: Sequence[float]) -> None:
        self._csv.write(",".join(_fmt(v) for v in values) + "\n")
        self.rows += 1
        self._maybe_flush()

    def event(self, t: float, event: str, **fields: Any) -> None:
        self._events.write(json.dumps({"t": round(t, 6), "event": event, **fields}) + "\n")
        self._events.flush()

    def _maybe_flush(self) -> None:
        now = self.clock()
        if now - self._last_flush >= self.flush_s:
            self.flush()

    def flush(self) -> None:
        self._csv.flush()
        self.tlog.flush()
        self._last_flush = self.clock()

    def close(self, summary: dict[str, Any] | None) -> None:
        self.flush()
        self._csv.close()
        self._events.close()
        self.tlog.close()
        if summary is not None:
            write_summary(self.path, summary)


def _fmt(v: float) -> str:
    return "nan" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.9g}"
