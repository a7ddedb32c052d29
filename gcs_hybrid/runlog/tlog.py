"""Telemetry log (``.tlog``), as MAVProxy and QGroundControl write it: per message an 8-byte
big-endian timestamp [us since the Unix epoch], then the raw MAVLink frame. pymavlink's
``mavlogdump.py`` and ``mavutil.mavlink_connection(path)`` read it."""

from __future__ import annotations

import struct
from collections.abc import Callable
from pathlib import Path

from gcs_hybrid.runlog.writer import FLUSH_S, TAIL_BYTES, OnLost, PeriodicWriter, Tail, warn_lost

_STAMP = struct.Struct(">Q")


class TlogWriter:
    """Append frames to a tlog file, flushed every ``flush_s`` [s of ``clock``] while written or
    polled (:class:`gcs_hybrid.runlog.writer.PeriodicWriter`: a write error loses the file, not
    the flight; ``lost``, ``tail``: a chunk per frame). The caller passes each frame's wall time
    [s since the epoch]."""

    def __init__(self, path: str | Path, clock: Callable[[], float],
                 flush_s: float = FLUSH_S, on_lost: OnLost = warn_lost,
                 tail_bytes: int = TAIL_BYTES) -> None:
        self._out = PeriodicWriter(path, clock, flush_s, binary=True, on_lost=on_lost,
                                   tail_bytes=tail_bytes)
        self.path = self._out.path
        self.frames = 0

    @property
    def lost(self) -> OSError | None:
        return self._out.lost

    @property
    def tail(self) -> Tail:
        return self._out.tail

    def write(self, unix_time_s: float, frame: bytes) -> None:
        self._out.write(_STAMP.pack(int(unix_time_s * 1e6)) + frame)
        self.frames += 1

    def poll(self) -> None:
        self._out.poll()

    def flush(self) -> None:
        self._out.flush()

    def close(self) -> None:
        self._out.close()

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
