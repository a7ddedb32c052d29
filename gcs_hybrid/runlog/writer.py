"""Logs written as they happen and flushed on a period, so that a reader of a running process,
or what a SIGKILL leaves, holds every row but those of the last period.

A :class:`PeriodicWriter` flushes once ``flush_s`` has passed since its last flush, checked on
each write and on :meth:`PeriodicWriter.poll`, and on close. Time is the caller's ``clock``
(the ground station's clock, the plant's vehicle time): no hidden clock. Whoever
runs the loop polls: a row written and then no other is on disk within ``flush_s`` plus one
period of the loop that polls.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

#: How often a log is flushed [s]: a reader is at most this far behind (plus one poll period).
FLUSH_S = 0.1


class PeriodicWriter:
    """A file (text, or bytes if ``binary``), created at ``path`` and flushed ``flush_s`` [s of
    ``clock``] after the last flush at the latest, when written or polled; ``flush_s`` = 0
    flushes every write."""

    def __init__(self, path: str | Path, clock: Callable[[], float], flush_s: float = FLUSH_S,
                 binary: bool = False) -> None:
        self.path = Path(path)
        self.clock, self.flush_s = clock, flush_s
        self._file: IO[Any] = self.path.open("wb" if binary else "w")
        self._last_flush = clock()
        self._pending = False

    def write(self, data: str | bytes) -> None:
        self._file.write(data)
        self._pending = True
        self.poll()

    def poll(self) -> None:
        """Flush if something is unflushed and ``flush_s`` has passed since the last flush."""
        if self._pending and self.clock() - self._last_flush >= self.flush_s:
            self.flush()

    def flush(self) -> None:
        self._file.flush()
        self._pending = False
        self._last_flush = self.clock()

    def close(self) -> None:
        self.flush()
        self._file.close()


class CsvWriter(PeriodicWriter):
    """A CSV table: the header ``columns`` (on disk at once), then a line per :meth:`row`, each
    value as ``%.9g`` (None: ``nan``)."""

    def __init__(self, path: str | Path, columns: Sequence[str], clock: Callable[[], float],
                 flush_s: float = FLUSH_S) -> None:
        super().__init__(path, clock, flush_s)
        self.columns = tuple(columns)
        self.rows = 0
        #: The line of a row, ``%.9g`` per value (the same text as ``format(v, ".9g")``).
        self._line = ",".join(["%.9g"] * len(self.columns)) + "\n"
        self.write(",".join(self.columns) + "\n")
        self.flush()

    def row(self, values: Sequence[float | None]) -> None:
        """One row, its values in column order."""
        if len(values) != len(self.columns):
            raise ValueError(f"{self.path.name}: a row of {len(values)} values, expected "
                             f"{len(self.columns)} ({','.join(self.columns)})")
        items = (values.tolist() if isinstance(values, np.ndarray)
                 else [math.nan if v is None else v for v in values])
        self.write(self._line % tuple(items))
        self.rows += 1


class JsonLinesWriter(PeriodicWriter):
    """JSON lines: one object per :meth:`line`."""

    def line(self, obj: dict[str, Any]) -> None:
        self.write(json.dumps(obj) + "\n")
