"""MAVLink telemetry logs (tlog): each record is an 8-byte big-endian time [us since the Unix
epoch] followed by one raw MAVLink frame. Read with pymavlink; a frame cut short at the end of the
file (a crash while logging) is reported, not fatal."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymavlink import mavutil

from gcs_hybrid.errors import TlogError


@dataclass
class TlogMessages:
    """Every message of one type in a tlog.

    ``t`` [s] since the tlog's first record; ``index``: the record's position among all decoded
    records of the file; ``src_system``, ``src_component`` and ``seq`` (0..255) from the frame
    header; ``fields``: the numeric fields, an array field ``q`` split into
    ``q_0`` .. ``q_3``, in the message's own units (MAVLink: SI, radians, ``thrust`` 0..1).
    """

    t: np.ndarray
    index: np.ndarray
    src_system: np.ndarray
    src_component: np.ndarray
    seq: np.ndarray
    fields: dict[str, np.ndarray]


@dataclass
class ModeChange:
    """A vehicle's HEARTBEAT whose mode differs from the previous one of the same system (ground
    stations' heartbeats carry no mode and are left out)."""

    t: float  #: [s] since the tlog's first record
    system: int
    mode: str


@dataclass
class Tlog:
    """The contents of one tlog."""

    path: Path
    start_unix_s: float  #: time of the first record [s since the Unix epoch]
    messages: dict[str, TlogMessages]
    modes: list[ModeChange]
    bad_frames: int  #: frames pymavlink could not decode (bad CRC, unknown id)
    size_bytes: int
    complete_bytes: int  #: end of the last complete frame; less than size_bytes if cut
    sources: list[tuple[int, int]]  #: (system, component) pairs seen

    @property
    def cut(self) -> bool:
        return self.complete_bytes < self.size_bytes


def read_tlog(path: str | Path) -> Tlog:
    """All messages of ``path`` up to its last complete frame."""
    path = Path(path)
    size = path.stat().st_size
    conn = mavutil.mavlink_connection(str(path), robust_parsing=True)
    rows: dict[str, list[tuple[float, int, int, int, int, dict]]] = {}
    last_mode: dict[int, str] = {}
    modes: list[tuple[float, int, str]] = []
    bad = 0
    complete = 0
    count = 0
    try:
        while (msg := conn.recv_match()) is not None:
            if msg.get_type() == "BAD_DATA":
                bad += 1
                continue
            complete = conn.f.tell()
            hdr = msg.get_header()
            rows.setdefault(msg.get_type(), []).append(
                (msg._timestamp, count, hdr.srcSystem, hdr.srcComponent, hdr.seq, _numeric(msg)))
            count += 1
            if msg.get_type() == "HEARTBEAT" and msg.type != mavutil.mavlink.MAV_TYPE_GCS:
                mode = mavutil.mode_string_v10(msg)
                if last_mode.get(hdr.srcSystem) != mode:
                    last_mode[hdr.srcSystem] = mode
                    modes.append((msg._timestamp, hdr.srcSystem, mode))
    finally:
        conn.close()
    if not rows and size > 0:
        raise TlogError("no MAVLink records (8-byte time + frame)")
    t0 = min((r[0][0] for r in rows.values()), default=0.0)
    messages = {name: _stack(r, t0) for name, r in rows.items()}
    sources = sorted({(int(s), int(c)) for m in messages.values()
                      for s, c in zip(m.src_system, m.src_component, strict=True)})
    return Tlog(path, t0, messages, [ModeChange(t - t0, s, m) for t, s, m in modes], bad, size,
                complete if rows else 0, sources)


def _numeric(msg) -> dict[str, float]:
    out: dict[str, float] = {}
    for name in msg.get_fieldnames():
        value = getattr(msg, name)
        if isinstance(value, (int, float)):
            out[name] = float(value)
        elif isinstance(value, (list, tuple)) and all(isinstance(v, (int, float)) for v in value):
            out.update({f"{name}_{i}": float(v) for i, v in enumerate(value)})
    return out


def _stack(rows: list[tuple[float, int, int, int, int, dict]], t0: float) -> TlogMessages:
    names = [n for n in rows[0][5] if all(n in r[5] for r in rows)]
    col = list(zip(*[r[:5] for r in rows], strict=True))
    return TlogMessages(
        t=np.array(col[0]) - t0, index=np.array(col[1], dtype=int),
        src_system=np.array(col[2], dtype=int), src_component=np.array(col[3], dtype=int),
        seq=np.array(col[4], dtype=int),
        fields={n: np.array([r[5][n] for r in rows]) for n in names})
