"""The run directory of a flight, written as it happens: ``control.csv`` (a row per control
step), ``events.jsonl`` (a line per event), ``link.tlog``; ``config.yaml`` first and
``summary.json`` last. Each event is on disk at once; the table and the tlog are flushed every
``flush_s`` (100 ms) while written or polled (:mod:`gcs_hybrid.runlog.writer`), so a SIGKILL
loses at most that much; a cut last line is what a reader has to expect.

A disk that fails during the flight loses the files it fails (each warned of once, on stderr),
not the flight: :attr:`FlightLog.lost` names them, the summary is made from memory (each log
keeps its last :data:`~gcs_hybrid.runlog.writer.TAIL_BYTES`), and a summary.json that cannot be
written goes to stderr as one JSON line. Only the start (config.yaml, opening the files) is a
:class:`~gcs_hybrid.errors.RunDirError`: nothing has been flown then."""

from __future__ import annotations

import contextlib
import json
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from gcs_hybrid.config import Config
from gcs_hybrid.runlog.run_dir import write_config, write_summary, writing
from gcs_hybrid.runlog.tlog import TlogWriter
from gcs_hybrid.runlog.writer import (
    FLUSH_S,
    TAIL_BYTES,
    CsvWriter,
    JsonLinesWriter,
    OnLost,
    warn_lost,
)

#: What :meth:`FlightLog.close` lets its caller do to the summary once it knows what was lost:
#: ``settle(summary, lost)``.
Settle = Callable[[dict[str, Any], Mapping[str, str]], None]


class FlightLog:
    """Streaming writer of one run directory (``path`` must exist and be empty); ``clock`` [s]
    times the flushes; ``on_lost`` is told of each file lost (default: a warning on stderr);
    each log keeps its last ``tail_bytes`` in memory.
    The flight's loop calls :meth:`poll` on each pass, so that a row written before a silence
    (no control step: the vehicle landing on its own) reaches the disk."""

    def __init__(self, path: Path, cfg: Config, columns: Sequence[str],
                 clock: Callable[[], float], flush_s: float = FLUSH_S,
                 on_lost: OnLost = warn_lost, tail_bytes: int = TAIL_BYTES) -> None:
        self.path = path
        self._lost: dict[str, str] = {}
        self._on_lost = on_lost
        write_config(path, cfg)
        with writing(path, "control.csv, events.jsonl, link.tlog"):
            self._table = CsvWriter(path / "control.csv", columns, clock, flush_s, self._lose,
                                    tail_bytes)
            self._events = JsonLinesWriter(path / "events.jsonl", clock, 0.0,
                                           on_lost=self._lose, tail_bytes=tail_bytes)
            self.tlog = TlogWriter(path / "link.tlog", clock, flush_s, self._lose, tail_bytes)

    def _lose(self, path: Path, error: OSError) -> None:
        self._lost[path.name] = str(error)
        self._on_lost(path, error)

    @property
    def rows(self) -> int:
        return self._table.rows

    @property
    def lost(self) -> dict[str, str]:
        """The files not written to the end, by name, each with its error (control.csv's also
        saying how many of its rows memory kept, if not all)."""
        lost = dict(self._lost)
        kept = len(self._table.tail.chunks)
        if "control.csv" in lost and kept < self.rows:
            lost["control.csv"] += f"; the summary from its last {kept} of {self.rows} rows"
        return lost

    def row(self, values: Sequence[float | None]) -> None:
        """A control.csv row, its values in column order."""
        self._table.row(values)

    def table_rows(self) -> list[str]:
        """control.csv's rows so far (no header, a string each): read back from the file
        (flushed first), or, once the file is lost, from memory (the last rows)."""
        self._table.flush()
        if self._table.lost is None:
            return (self.path / "control.csv").read_text().splitlines()[1:]
        return [row.rstrip("\n") for row in self._table.tail.chunks]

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

    def close(self, summary: dict[str, Any] | None,
              settle: Settle = lambda summary, lost: None) -> None:
        """Close the logs, then write ``summary`` (None: none) to summary.json, ``settle``\\ d
        first with what was lost; if it cannot be written, settled again (summary.json lost
        too) and printed on stderr as one JSON line."""
        self._table.close()
        self._events.close()
        self.tlog.close()
        if summary is None:
            return
        settle(summary, self.lost)
        try:
            write_summary(self.path, summary)
            return
        except OSError as exc:
            self._lost["summary.json"] = str(exc)
        with contextlib.suppress(OSError):  # no cut JSON file left behind
            (self.path / "summary.json").unlink(missing_ok=True)
        settle(summary, self.lost)
        with contextlib.suppress(OSError):  # stderr on the failed disk: the printout is left
            print(f"gcs-hybrid: {self.path / 'summary.json'}: {self._lost['summary.json']}: "
                  f"the summary here instead: {json.dumps(summary)}", file=sys.stderr,
                  flush=True)
