"""Telemetry log (``.tlog``), as MAVProxy and QGroundControl write it: per message an 8-byte
big-endian timestamp [us since the Unix epoch], then the raw MAVLink frame. pymavlink's
``mavlogdump.py`` and ``mavutil.mavlink_connection(path)`` read it."""

from __future__ import annotations

import struct
from pathlib import Path
from typing import BinaryIO

_STAMP = struct.Struct(">Q")


class TlogWriter:
    """Append frames to a tlog file. The caller passes the wall time [s since the epoch] and
    calls :meth:`flush` as often as it can afford to lose (the ground station: every 100 ms)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._file: BinaryIO = self.path.open("wb")
        self.frames = 0

    def write(self, unix_time_s: float, frame: bytes) -> None:
        self._file.write(_STAMP.pack(int(unix_time_s * 1e6)) + frame)
        self.frames += 1

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
