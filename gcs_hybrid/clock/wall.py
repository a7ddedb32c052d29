"""The host's clocks and blocking waits: the one module that reads them.

A real flight and the SITL vehicle in real time read :func:`monotonic`; Unix time
(:func:`unix_now`) only stamps logs and signed frames; :class:`Stopwatch` measures how long
something took (wall seconds, for realtime factors and benchmarks), never what a flight does.
"""

from __future__ import annotations

import select
import time
from collections.abc import Sequence
from datetime import UTC, datetime
from typing import Protocol


class FileLike(Protocol):
    def fileno(self) -> int: ...


def monotonic() -> float:
    """The host's monotonic clock [s]."""
    return time.monotonic()


def unix_now() -> float:
    """The host's Unix time [s since 1970-01-01 UTC]."""
    return time.time()


def utc_stamp(fmt: str = "%Y%m%dT%H%M%S.%fZ") -> str:
    """Now in UTC as text (``fmt``): names of run directories, never read back as a time."""
    return datetime.now(UTC).strftime(fmt)


def realtime_minus_monotonic(reads: int = 3) -> float:
    """``unix_now() - monotonic()`` [s], from the tightest of ``reads`` bracketed reads (a
    process preempted between two reads would otherwise skew the offset by as long)."""
    best_gap, offset = float("inf"), 0.0
    for _ in range(reads):
        before = time.monotonic()
        wall = time.time()
        after = time.monotonic()
        if after - before < best_gap:
            best_gap, offset = after - before, wall - 0.5 * (before + after)
    return offset


def blocking_sleep(seconds: float) -> None:
    """Block the calling thread for ``seconds`` [s] of wall time (a process's polling waits)."""
    time.sleep(seconds)


def wait_readable(inputs: Sequence[FileLike | int], timeout_s: float | None) -> list:
    """Block until one of ``inputs`` is readable or ``timeout_s`` [s, wall] passed; the
    readable ones."""
    readable, _, _ = select.select(inputs, [], [], timeout_s)
    return readable


class Stopwatch:
    """Wall seconds since it was made (``elapsed()``): for measuring, never for flying."""

    def __init__(self) -> None:
        self._start = time.perf_counter()

    def elapsed(self) -> float:
        return time.perf_counter() - self._start
