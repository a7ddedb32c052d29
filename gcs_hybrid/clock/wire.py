"""The lockstep channel between the SITL vehicle and its ground station: what MAVLink does not
carry, on a TCP connection of its own on the loopback.

The vehicle owns simulated time. After its HELLO (the channels it counts), the two alternate:

- TICK (vehicle -> station): vehicle time ``t`` [s] and, per channel the vehicle writes to the
  station on (``out``: e.g. ``link``, ``mocap``), the bytes written so far. The station's time
  becomes ``t``; it reads until it has read as many bytes on each channel, runs until it has
  nothing left to do at ``t``, and answers
- DONE (station -> vehicle): the time it next has something to do (``inf``: nothing until
  input comes) and, per channel the vehicle reads (``in``: ``link``), the bytes the station has
  written so far. The vehicle reads as many, acts on them at ``t``, and steps on to its next
  event or the station's, whichever comes first, where it sends the next TICK.

So every MAVLink byte either side sends at ``t`` is read and acted on by the other at ``t``,
whatever the host's load. Counts are cumulative (bytes since the connection began); a channel
the station watches only from some moment on is counted from there
(:class:`~gcs_hybrid.clock.station_loop.StationLoop`).
"""

from __future__ import annotations

import functools
import json
import math
import socket
import struct
from dataclasses import dataclass

from gcs_hybrid.errors import GcsError

MAGIC = b"GCSL"
VERSION = 1
_HELLO = struct.Struct("<4sHI")  # magic, version, JSON length
TICK, DONE = b"T", b"D"
#: A DONE's next wake-up when the station waits for input only.
NEVER = math.inf


@functools.cache
def _step_struct(channels: int) -> struct.Struct:
    """A TICK's or DONE's layout with ``channels`` counts: kind, time [s], the counts."""
    return struct.Struct("<cd" + "Q" * channels)


class LockstepError(GcsError):
    """The lockstep channel broke: the peer sent garbage, or went silent for longer than the
    watchdog allows (a deadlock, never stepped over silently)."""


class PeerGoneError(LockstepError):
    """The peer closed the lockstep channel (its process ended): not a fault of the channel."""


@dataclass(frozen=True)
class Hello:
    """The vehicle's channels: those it writes to the station (``out``) and reads (``in_``)."""

    out: tuple[str, ...]
    in_: tuple[str, ...]

    def encode(self) -> bytes:
        body = json.dumps({"out": list(self.out), "in": list(self.in_)}).encode()
        return _HELLO.pack(MAGIC, VERSION, len(body)) + body


@dataclass(frozen=True)
class Step:
    """A TICK or a DONE: its kind, time [s] and the byte counts of its channels."""

    kind: bytes
    t: float
    counts: tuple[int, ...]

    def encode(self) -> bytes:
        return _step_struct(len(self.counts)).pack(self.kind, self.t, *self.counts)


class Wire:
    """One end of the lockstep connection (a connected, blocking TCP socket)."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        sock.setblocking(True)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    def fileno(self) -> int:
        return self.sock.fileno()

    def _read(self, n: int, what: str) -> bytes:
        buf = b""
        while len(buf) < n:
            try:  # all at once but where a signal cuts the wait short
                chunk = self.sock.recv(n - len(buf), socket.MSG_WAITALL)
            except TimeoutError:
                raise LockstepError(f"lockstep: the peer sent half a {what} and stopped") from None
            except ConnectionResetError:
                raise PeerGoneError(f"lockstep: the peer closed the channel (expected a {what})"
                                    ) from None
            except OSError as exc:
                raise LockstepError(f"lockstep: reading a {what}: {exc}") from None
            if not chunk:
                raise PeerGoneError(f"lockstep: the peer closed the channel (expected a {what})")
            buf += chunk
        return buf

    def send(self, data: bytes) -> None:
        try:
            self.sock.sendall(data)
        except (BrokenPipeError, ConnectionResetError):
            raise PeerGoneError("lockstep: the peer closed the channel") from None
        except OSError as exc:
            raise LockstepError(f"lockstep: sending: {exc}") from None

    def read_hello(self) -> Hello:
        magic, version, size = _HELLO.unpack(self._read(_HELLO.size, "HELLO"))
        if magic != MAGIC or version != VERSION:
            raise LockstepError(f"lockstep: expected a HELLO of version {VERSION}, got "
                                f"{magic!r} version {version}")
        body = json.loads(self._read(size, "HELLO"))
        return Hello(tuple(body["out"]), tuple(body["in"]))

    def read_step(self, kind: bytes, channels: int) -> Step:
        """The next message, which must be of ``kind`` with ``channels`` counts."""
        layout = _step_struct(channels)
        got, t, *counts = layout.unpack(self._read(layout.size, kind.decode()))
        if got != kind:
            raise LockstepError(f"lockstep: expected {kind!r}, got {got!r}")
        return Step(kind, t, tuple(counts))

    def close(self) -> None:
        self.sock.close()
