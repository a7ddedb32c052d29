"""When a datagram arrived: the kernel's receive time stamp (Linux SO_TIMESTAMPNS) on a UDP
socket, put on a flight's clock, so that a process that reads its input late (a busy machine, a
stall, a backlog) still knows when the input came.

:func:`read_datagrams` takes what waits on a non-blocking socket, each datagram with its stamp
(the host's real-time clock [s since the epoch], or None where the OS gives none);
:class:`Arrivals` puts the stamps of one wake-up's datagrams on the flight's clock: on the wall
clock, stamp - (real time - monotonic time), that offset read at the wake-up (NTP slews the real
time against the monotonic one), never later than now; in simulated time, now: a datagram arrives
at the vehicle time whose TICK named its bytes, which is when the lockstep has it read
(:mod:`gcs_hybrid.clock.station_loop`), so a simulated run stays the same every run.
"""

from __future__ import annotations

import platform
import socket
import struct
import sys
from dataclasses import dataclass
from typing import NamedTuple

#: Linux's SO_TIMESTAMPNS (= SCM_TIMESTAMPNS), which the socket module does not export: 35 in
#: asm-generic/socket.h, used by these architectures (others number it differently).
SO_TIMESTAMPNS = 35
_GENERIC_SOCKET_ABI = ("x86_64", "aarch64", "i386", "i686", "armv7l", "riscv64", "ppc64le",
                       "s390x")
#: struct timespec: seconds and nanoseconds, as two native longs.
_TIMESPEC = struct.Struct("@ll")
#: Longest UDP payload read [bytes].
MAX_DATAGRAM = 65535
#: The ancillary buffer a stamped recvmsg needs [bytes].
STAMP_SPACE = socket.CMSG_SPACE(_TIMESPEC.size)


class Datagram(NamedTuple):
    """One datagram read: its bytes, the sender's address, and the kernel's arrival stamp [s
    since the epoch, the host's real-time clock] (None: not stamped)."""

    data: bytes
    addr: tuple
    stamp: float | None


def enable_arrival_stamps(sock: socket.socket) -> bool:
    """Ask the kernel to stamp each datagram on ``sock`` with its arrival; False where it
    cannot (the datagrams then arrive when they are read)."""
    if sys.platform != "linux" or platform.machine() not in _GENERIC_SOCKET_ABI:
        return False
    try:
        sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
    except OSError:
        return False
    return True


def arrival_stamp(ancdata: list[tuple[int, int, bytes]]) -> float | None:
    """The kernel's arrival stamp [s since the epoch] in a datagram's ancillary data (None: not
    stamped)."""
    for level, kind, data in ancdata:
        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(data) >= _TIMESPEC.size:
            sec, nsec = _TIMESPEC.unpack_from(data)
            return sec + 1e-9 * nsec
    return None


def read_datagrams(sock: socket.socket, max_datagrams: int) -> list[Datagram]:
    """Up to ``max_datagrams`` of the datagrams waiting on the non-blocking ``sock``, oldest
    first, each with its arrival stamp (see :func:`enable_arrival_stamps`)."""
    out: list[Datagram] = []
    space = STAMP_SPACE
    while len(out) < max_datagrams:
        try:
            data, ancdata, _, addr = sock.recvmsg(MAX_DATAGRAM, space)
        except (BlockingIOError, InterruptedError):
            break
        except ConnectionRefusedError:  # an ICMP error queued on the socket: not data
            continue
        out.append(Datagram(data, addr, arrival_stamp(ancdata)))
    return out


@dataclass(frozen=True)
class Arrivals:
    """The arrival times of one wake-up's datagrams on a flight's clock: ``now`` [s] when they
    are read, and the host's real time minus that clock [s] (None: simulated time, where a
    datagram arrives when it is read)."""

    now: float
    realtime_offset_s: float | None = None

    def at(self, stamp: float | None) -> float:
        """The clock time [s] a datagram stamped ``stamp`` [s since the epoch] arrived: now
        without a stamp or in simulated time, and never later than now (the real-time clock may
        have been stepped)."""
        if stamp is None or self.realtime_offset_s is None:
            return self.now
        return min(self.now, stamp - self.realtime_offset_s)
