"""The run directory of a flight, written as it happens: ``control.csv`` (a row per control
step), ``events.jsonl`` (a line per event), ``link.tlog``; ``config.yaml`` first and
``summary.json`` last. Each event is on disk at once; the table and the tlog are flushed every
``flush_s`` (100 ms) while written or polled (:mod:`gcs_hybrid.runlog.writer`), so a SIGKILL
loses at most that much; a cut last line is what a reader has to expect."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from gcs_hybrid.config import Config
from gcs_hybrid.runlog.run_dir import write_config, write_summary
from gcs_hybrid.runlog.tlog import TlogWriter
from gcs_hybrid.runlog.writer import FLUSH_S, CsvWriter, JsonLinesWriter


class FlightLog:
    """Streaming writer of one run directory (``path`` must exist and be empty); ``clock`` [s]
    times the flushes. The flight's loop calls :meth:`poll` on each pass, so that a row written
    before a silence (no control step: the vehicle landing on its own) reaches the disk."""

    def __init__(self, path: Path, cfg: Config, columns: Sequence[str],
                 clock: Callable[[], float], flush_s: float = FLUSH_S) -> None:
        self.path = path
        write_config(path, cfg)
        self._table = CsvWriter(path / "control.csv", columns, clock, flush_s)
        self._events = JsonLinesWriter(path / "events.jsonl", clock, 0.0)
        self.tlog = TlogWriter(path / "link.tlog", clock, flush_s)

    @property
    def rows(self) -> int:
        return self._table.rows

    def row(self, values: Sequence[float | None]) -> None:
        """A control.csv row, its values in column order."""
        self._table.row(values)

    def event(self, t: float, event: str, **fields: Any) -> None:
        """An events.jsonl line: run time ``t`` [s], the event's name and its fields."""
        self._events.line({"t": round(t, 6), "event": event, **fields})

    def poll(self) -> None:
        """Flush what is due (see :class:`gcs_hybrid.runlog.writer.PeriodicWriter`)."""
        self._table.poll()
        self.tlog.poll()

    def flush(self) -> None:
        self._table.flush()
        self.tlog.flush()

    def close(self, summary: dict[str, Any] | None) -> None:
        self._table.close()
        self._events.close()
        self.tlog.close()
        if summary is not None:
            write_summary(self.path, summary)
