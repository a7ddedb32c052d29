"""The vehicle's MAVLink link on a serial port: a pseudo-terminal pair behind an emulated
SiK-class radio pair (``plant.mavlink_url: serial:PATH:BAUD``, ``plant.radio``).

The plant keeps both ends of the pseudo-terminal open: the master is its side, the slave (in
raw mode) is linked at PATH for the ground station to open as its radio (``link.url:
serial:PATH:BAUD``). Bytes the ground station writes are read from the master and go through
the uplink radio (:mod:`sitl_plant.radio`) before the vehicle reads them, with their arrival
time; the vehicle's frames go through the downlink radio into the master, written when they are
due by :meth:`SerialPort.service` (called every physics step). Both radios run on the
``clock`` given: the vehicle loop's host clock (the monotonic clock in real time, the vehicle's
own time in simulated time), the clock of the arrival stamps
:class:`~sitl_plant.mavlink_io.VehicleLink` takes. ``bytes_sent`` and ``bytes_received`` count
what was written to and read from the ground station's side (the lockstep's counts).

It has :class:`~sitl_plant.mavlink_io.UdpSocket`'s interface; ``datagram = False``: what
``receive`` returns is a byte stream's chunks (here whole air packets), not datagrams.
"""

from __future__ import annotations

import collections
import errno
import fcntl
import os
import struct
import termios
import tty
from collections.abc import Callable
from pathlib import Path

import numpy as np

from gcs_hybrid.clock import wall
from gcs_hybrid.config import PlantConfig, RadioConfig
from gcs_hybrid.mavlink.endpoint import Endpoint, Kind
from sitl_plant.mavlink_io import UdpSocket
from sitl_plant.radio import Air, AirTiming, Radio

#: Bytes read from the master at a time.
_READ_BYTES = 4096
#: On close, the longest wait for the downlink radio to deliver what it holds [s] (its 1850-byte
#: buffer takes 0.33 s at 57600 baud).
DRAIN_S = 1.0
_DRAIN_POLL_S = 0.005


def radio_pair(baud: int, cfg: RadioConfig) -> tuple[Radio, Radio]:
    """(uplink, downlink): two directions sharing one air channel, drawn from one seed."""
    air = Air(AirTiming.sik(cfg.air_speed_kbps, cfg.ecc))
    rng = np.random.default_rng(cfg.seed)
    return tuple(Radio(baud, air, rng, cfg.packet_bytes, cfg.buffer_bytes, cfg.latency_s,
                       cfg.jitter_s, cfg.loss) for _ in range(2))  # type: ignore[return-value]


class SerialPort:
    """The plant's end of the emulated radio link (see the module docstring)."""

    datagram = False

    def __init__(self, endpoint: Endpoint, cfg: RadioConfig,
                 clock: Callable[[], float] = wall.monotonic) -> None:
        self.endpoint, self.clock = endpoint, clock
        #: Where the pseudo-terminal is linked for the ground station.
        self.path = Path(endpoint.device)
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        flags = fcntl.fcntl(self._master, fcntl.F_GETFL)
        fcntl.fcntl(self._master, fcntl.F_SETFL, flags | os.O_NONBLOCK)
        self.device = os.ttyname(self._slave)
        if self.path.is_symlink():
            self.path.unlink()  # a stale link from an earlier run
        self.path.symlink_to(self.device)
        self.uplink, self.downlink = radio_pair(endpoint.baud, cfg)
        self._ready: collections.deque[tuple[float, bytes]] = collections.deque()
        self.send_errors = 0
        self.bytes_sent = 0
        self.bytes_received = 0
        self.unwritten_bytes = 0  #: downlink bytes the ground station's side had no room for

    @property
    def sock(self) -> SerialPort:
        """What the physics loop selects on (this port: :meth:`fileno`)."""
        return self

    def fileno(self) -> int:
        return self._master

    def describe(self) -> str:
        c = self.uplink
        return (f"{self.endpoint} (pseudo-terminal {self.device}, "
                f"through an emulated SiK radio: {c.packet_bytes}-byte packets, "
                f"{c.buffer_bytes}-byte buffers)")

    def receive(self, max_chunks: int) -> list[tuple[bytes, float | None]]:
        """Up to ``max_chunks`` uplink packets that have come out of the radio, each with the
        time it did [s, the port's clock]."""
        now = self.clock()
        while True:
            try:
                data = os.read(self._master, _READ_BYTES)
            except (BlockingIOError, InterruptedError):
                break
            if not data:
                break
            self.bytes_received += len(data)
            self.uplink.offer(now, data)
        self._ready.extend(self.uplink.due(now))
        out = []
        while self._ready and len(out) < max_chunks:
            t, data = self._ready.popleft()
            out.append((data, t))
        return out

    def send(self, data: bytes) -> None:
        """Hand bytes to the downlink radio (written out when due, by :meth:`service`)."""
        self.downlink.offer(self.clock(), data)
        self.service()

    def service(self) -> None:
        """Write the downlink packets due by now to the ground station's side."""
        for _, packet in self.downlink.due(self.clock()):
            try:
                written = os.write(self._master, packet)
            except OSError as exc:
                if exc.errno not in (errno.EAGAIN, errno.EIO):
                    raise
                written = 0
            self.bytes_sent += written
            if written < len(packet):
                self.send_errors += 1
                self.unwritten_bytes += len(packet) - written

    def _unread(self) -> int:
        """Bytes written to the ground station's side that it has not read yet (they are lost
        when the master closes)."""
        return struct.unpack("i", fcntl.ioctl(self._slave, termios.FIONREAD, b"\0\0\0\0"))[0]

    def counts(self) -> dict[str, object]:
        """Both directions' radio counts, and what could not be written."""
        return {"uplink": self.uplink.stats.as_dict(), "downlink": self.downlink.stats.as_dict(),
                "unwritten_bytes": self.unwritten_bytes}

    def close(self) -> None:
        """Let the downlink radio deliver what it holds (a radio is powered apart from the
        autopilot: the last COMMAND_ACK still reaches the ground) and the ground station read
        it, at most DRAIN_S; then close both ends and remove the link at PATH if it is still
        this port's."""
        drain = wall.Stopwatch()
        self.service()
        while (not self.downlink.empty or self._unread()) and drain.elapsed() < DRAIN_S:
            wall.blocking_sleep(_DRAIN_POLL_S)
            self.service()
        if self.path.is_symlink() and os.readlink(self.path) == self.device:
            self.path.unlink()
        os.close(self._master)
        os.close(self._slave)


def open_transport(cfg: PlantConfig, clock: Callable[[], float] = wall.monotonic,
                   arrival_stamps: bool = True) -> UdpSocket | SerialPort:
    """The vehicle's MAVLink transport for ``cfg.mavlink_url``: a radio on ``clock``, or a UDP
    socket (with the kernel's ``arrival_stamps``, or none)."""
    endpoint = cfg.mavlink_endpoint()
    if endpoint.kind is Kind.SERIAL:
        return SerialPort(endpoint, cfg.radio, clock)
    return UdpSocket(endpoint, arrival_stamps)
