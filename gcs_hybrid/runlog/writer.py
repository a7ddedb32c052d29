"""Logs written as they happen and flushed on a period, so that a reader of a running process,
or what a SIGKILL leaves, holds every row but those of the last period.

A :class:`PeriodicWriter` flushes once ``flush_s`` has passed since its last flush, checked on
each write and on :meth:`PeriodicWriter.poll`, and on close. Time is the caller's ``clock``
(the ground station's clock, the plant's vehicle time): no hidden clock. Whoever
runs the loop polls: a row written and then no other is on disk within ``flush_s`` plus one
period of the loop that polls.

A log outlives its disk: the first write or flush that fails (an ``OSError``: a full disk,
``ENOSPC``; a file size limit, ``EFBIG``; ``EIO``) makes it *lost*: one warning line (``on_lost``,
by default on stderr, naming the file and the error), the file closed, nothing more written to
it, and no error raised to the flight that writes it. Every log keeps its last
:data:`TAIL_BYTES` in memory (:class:`Tail`), before the loss and after it, so a lost log is
the file as far as the disk took it plus that tail. Only opening a log (and writing a table's
header) raises: that is before anything is flown.
"""

from __future__ import annotations

import json
import math
import sys
from collections import deque
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

#: How often a log is flushed [s]: a reader is at most this far behind (plus one poll period).
FLUSH_S = 0.1
#: What each log keeps in memory of what it wrote last [bytes; characters of a text log]: 8 MiB,
#: about 5 min of control.csv at 50 Hz (some 520 bytes a row); a whole flight of the paper's
#: experiment with room to spare.
TAIL_BYTES = 8 * 2**20

#: What a writer calls when its log is lost: ``(path, error)``.
OnLost = Callable[[Path, OSError], None]


def warn_lost(path: Path, error: OSError) -> None:
    """The warning line of a lost log, on stderr (unless stderr is on the same failed disk)."""
    try:
        print(f"warning: {path}: {error}: not written any more (the run goes on; what it "
              f"writes last is kept in memory)", file=sys.stderr, flush=True)
    except OSError:
        pass  # stderr is a file on the same full disk: there is nowhere left to say it


class Tail:
    """The last chunks written, at most ``limit`` bytes (characters) of them, in order; the
    oldest go first (``dropped`` counts them). A single chunk is kept whatever its size."""

    def __init__(self, limit: int = TAIL_BYTES) -> None:
        self.limit = limit
        self.chunks: deque[str | bytes] = deque()
        self.size = 0
        self.dropped = 0

    def add(self, chunk: str | bytes) -> None:
        self.chunks.append(chunk)
        self.size += len(chunk)
        while self.size > self.limit and len(self.chunks) > 1:
            self.size -= len(self.chunks.popleft())
            self.dropped += 1


class PeriodicWriter:
    """A file (text, or bytes if ``binary``), created at ``path`` with ``header`` (on disk at
    once; both raise ``OSError`` if they fail) and flushed ``flush_s`` [s of ``clock``] after the
    last flush at the latest, when written or polled; ``flush_s`` = 0 flushes every write.
    A failed write or flush loses the log (module doc): ``lost`` is then the error, ``on_lost``
    has been called once, and what follows goes to ``tail`` only."""

    def __init__(self, path: str | Path, clock: Callable[[], float], flush_s: float = FLUSH_S,
                 binary: bool = False, header: str | bytes | None = None,
                 on_lost: OnLost = warn_lost, tail_bytes: int = TAIL_BYTES) -> None:
        self.path = Path(path)
        self.clock, self.flush_s = clock, flush_s
        self._file: IO[Any] = self.path.open("wb" if binary else "w")
        if header is not None:
            self._file.write(header)
            self._file.flush()
        self._last_flush = clock()
        self._pending = False
        self.tail = Tail(tail_bytes)
        self.lost: OSError | None = None
        self._on_lost = on_lost

    def write(self, data: str | bytes) -> None:
        self.tail.add(data)
        if self.lost is not None:
            return
        try:
            self._file.write(data)
        except OSError as exc:
            self._lose(exc)
            return
        self._pending = True
        self.poll()

    def poll(self) -> None:
        """Flush if something is unflushed and ``flush_s`` has passed since the last flush."""
        if self._pending and self.clock() - self._last_flush >= self.flush_s:
            self.flush()

    def flush(self) -> None:
        if self.lost is None:
            try:
                self._file.flush()
            except OSError as exc:
                self._lose(exc)
        self._pending = False
        self._last_flush = self.clock()

    def close(self) -> None:
        self.flush()
        if self.lost is None:
            try:
                self._file.close()
            except OSError as exc:  # a disk that fails only now (EIO)
                self._lose(exc)

    def _lose(self, error: OSError) -> None:
        """The log is lost: closed (what its buffer held is in the tail), said once."""
        self.lost = error
        self._pending = False
        try:
            self._file.close()  # closes even when its last flush fails again
        except OSError:
            pass
        self._on_lost(self.path, error)


class CsvWriter(PeriodicWriter):
    """A CSV table: the header ``columns`` (on disk at once), then a line per :meth:`row`, each
    value as ``%.9g`` (None: ``nan``). Its tail holds the rows only (no header)."""

    def __init__(self, path: str | Path, columns: Sequence[str], clock: Callable[[], float],
                 flush_s: float = FLUSH_S, on_lost: OnLost = warn_lost,
                 tail_bytes: int = TAIL_BYTES) -> None:
        super().__init__(path, clock, flush_s, header=",".join(columns) + "\n", on_lost=on_lost,
                         tail_bytes=tail_bytes)
        self.columns = tuple(columns)
        self.rows = 0
        #: The line of a row, ``%.9g`` per value (the same text as ``format(v, ".9g")``).
        self._line = ",".join(["%.9g"] * len(self.columns)) + "\n"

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
