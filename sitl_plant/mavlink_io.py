"""The vehicle's MAVLink 2 link: a UDP endpoint, one frame reader for the life of the link (its
signing replay state included), counters of what was rejected, injected link faults (loss,
latency), and the tlog of every message in and out.

Each datagram is read on its own (a frame never spans datagrams, as on PX4's UDP links), so
every datagram is accounted for: either some message in it was acted on, or it is counted as
rejected under the first reason found (bad bytes, failed CRC, unknown message, ...). The reader
rejects bad data on the frame header where it can, so a flood of it costs the physics steps
little.

The work of each poll (a physics step, or input read between steps) is bounded, so a flood
cannot make the physics late: it reads at most :data:`READ_PER_POLL` datagrams from the socket;
of the datagrams due it decodes datagram after datagram until :data:`FRAMES_PER_POLL` frames
have been read (each datagram scanned counts one at least), each datagram at most
:data:`FRAMES_PER_DATAGRAM` frames (the rest skipped unread, ``frame_cap``); the datagrams due
beyond wait for the next poll, up to :data:`MAX_WAITING` of them: beyond, the oldest are
dropped unread (``wakeup_cap``, one count each), so the socket is drained and a flood leaves no
backlog for the ground station's setpoints to wait behind. A ground station sends one frame per
datagram (QGroundControl, MAVSDK, MAVProxy, this project's), a few per physics step: none of it
is cut or waits.

Times: ``t`` is the vehicle clock [s]; the tlog gets wall time [s since the epoch], passed in.
A datagram's arrival time is the kernel's receive time stamp where the OS gives one (Linux
SO_TIMESTAMPNS), so input that waited while this process was late (a busy machine) still takes
effect at the vehicle time it arrived, as on a vehicle whose autopilot never stalls.
"""

from __future__ import annotations

import collections
import errno
import math
import select
import socket
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.clock import wall
from gcs_hybrid.clock.arrival import (
    MAX_DATAGRAM,
    STAMP_SPACE,
    arrival_stamp,
    enable_arrival_stamps,
)
from gcs_hybrid.config import LinkFaultConfig
from gcs_hybrid.mavlink.endpoint import UDP_RCVBUF_BYTES, Endpoint, Kind
from gcs_hybrid.mavlink.frames import MAX_FRAMES_PER_DATAGRAM, FrameReader, encode_frame
from gcs_hybrid.mavlink.signing import enable_signing
from gcs_hybrid.runlog.tlog import TlogWriter

#: Datagrams read from the socket per poll at most (at least 32k/s in real time, faster than
#: the vehicle decodes frames).
READ_PER_POLL = 32
#: Frames a poll reads before it stops taking datagrams (it ends the datagram it is in:
#: 15 frames at most, about 0.5 ms of decoding and handling, of the 1 ms step).
FRAMES_PER_POLL = 8
#: Frames read from one datagram at most (a ground station sends one).
FRAMES_PER_DATAGRAM = 8
#: Datagrams due and waiting to be read at most after a poll (a burst of a few hundred is
#: decoded, over as many polls as it takes; a flood's oldest are dropped).
MAX_WAITING = 256


def _arrival(ancdata: list[tuple[int, int, bytes]], now: float, offset: float) -> float | None:
    """The arrival time [s, the host's monotonic clock] from a datagram's ancillary data, if
    stamped: its real-time stamp less ``offset`` (realtime - monotonic [s]), never later than
    ``now`` [s, monotonic] (should the real-time clock have been stepped)."""
    stamp = arrival_stamp(ancdata)
    return None if stamp is None else min(now, stamp - offset)


class UdpSocket:
    """A non-blocking UDP socket for an :class:`Endpoint`.

    ``udpout``: sends to HOST:PORT from an ephemeral local port and takes whatever arrives on
    that port (PX4 SITL's offboard link). ``udpin``: binds HOST:PORT and replies to the last
    sender (nothing is sent before someone has sent to it). ``arrival_stamps``: ask the kernel
    for each datagram's arrival time (real time; in simulated time input counts from when it is
    read). ``bytes_sent`` and ``bytes_received`` count the datagrams' bytes to and from the peer
    (for ``udpin``, whoever sent last): the lockstep's counts, which other senders' datagrams do
    not fill.
    """

    datagram = True  #: what ``receive`` returns are datagrams (a frame never spans two)

    def __init__(self, endpoint: Endpoint, arrival_stamps: bool = True) -> None:
        self.endpoint = endpoint
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, UDP_RCVBUF_BYTES)
        self.sock.setblocking(False)
        #: Whether datagrams carry the kernel's arrival time (else the time they are read).
        self.arrival_stamps = arrival_stamps and enable_arrival_stamps(self.sock)
        self._ancbuf = STAMP_SPACE if self.arrival_stamps else 0
        if endpoint.kind is Kind.UDPIN:
            self.sock.bind((endpoint.host, endpoint.port))
            self.peer: tuple[str, int] | None = None
        else:
            self.sock.bind(("127.0.0.1" if endpoint.host == "127.0.0.1" else "", 0))
            self.peer = (endpoint.host, endpoint.port)
        self.send_errors = 0
        self.bytes_sent = 0
        self.bytes_received = 0
        self._readable = select.poll()  # a poll(0) costs less than a recvmsg that finds nothing
        self._readable.register(self.sock, select.POLLIN)

    @property
    def local_address(self) -> tuple[str, int]:
        return self.sock.getsockname()[:2]

    def describe(self) -> str:
        """One line: the URL and the local address it uses."""
        host, port = self.local_address
        e = self.endpoint
        if e.kind is Kind.UDPIN:
            return f"{Endpoint(Kind.UDPIN, host, port)} (listening; sends to the last sender)"
        return f"{e} (from {host}:{port}, which takes replies)"

    def receive(self, max_datagrams: int) -> list[tuple[bytes, float | None]]:
        """Up to ``max_datagrams`` waiting datagrams (no waiting), each with its arrival time
        [s, the host's monotonic clock] or None where the OS does not stamp it."""
        if not self._readable.poll(0):  # nothing waiting (an error would be POLLERR)
            return []
        read = []
        for _ in range(max_datagrams):
            try:
                data, ancdata, _, addr = self.sock.recvmsg(MAX_DATAGRAM, self._ancbuf)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:  # ICMP port unreachable from an earlier send
                continue
            if self.endpoint.kind is Kind.UDPIN:
                self.peer = addr
            if addr == self.peer:
                self.bytes_received += len(data)
            read.append((data, ancdata))
        if not self.arrival_stamps:
            return [(data, None) for data, _ in read]
        # The clocks read once a call, after the reads (per datagram, they were two thirds of
        # its cost).
        now, offset = wall.monotonic(), wall.realtime_minus_monotonic()
        return [(data, _arrival(ancdata, now, offset)) for data, ancdata in read]

    def send(self, data: bytes) -> None:
        """Send one datagram; a peer that is not (yet) listening is counted, not fatal."""
        if self.peer is None:
            return
        try:
            self.sock.sendto(data, self.peer)
        except OSError as exc:
            if exc.errno not in (errno.ECONNREFUSED, errno.EAGAIN, errno.ENOBUFS):
                raise
            self.send_errors += 1
            return
        self.bytes_sent += len(data)

    def close(self) -> None:
        self.sock.close()


class DelayLine:
    """One direction of the link: each datagram is lost with probability ``loss``, else delivered
    ``latency_s`` [s] after it was offered, unless it is in the air during an outage: a window
    ``(start, end)`` of ``outages_s`` [s] with start <= delivery time and offer time < end (with
    no latency: offered in [start, end)). Pure: times are arguments.

    The random draw is made for every datagram, so an outage leaves the loss pattern outside it
    as it was. ``lost`` counts every datagram lost, ``lost_in_outages`` those of the outages."""

    def __init__(self, loss: float, latency_s: float, rng: np.random.Generator,
                 outages_s: tuple[tuple[float, float], ...] = ()) -> None:
        self.loss = loss
        self.latency_s = latency_s
        self.outages_s = outages_s
        self._rng = rng
        self._queue: collections.deque[tuple[float, bytes]] = collections.deque()
        self.offered = 0
        self.lost = 0
        self.lost_in_outages = 0

    def offer(self, t: float, data: bytes) -> None:
        self.offered += 1
        randomly_lost = self.loss > 0 and self._rng.random() < self.loss
        deliver = t + self.latency_s
        if any(start <= deliver and t < end for start, end in self.outages_s):
            self.lost += 1
            self.lost_in_outages += 1
            return
        if randomly_lost:
            self.lost += 1
            return
        self._queue.append((deliver, data))

    def pending(self, t: float) -> bool:
        """Whether a datagram is due at ``t`` [s] (:meth:`due` would return one)."""
        return bool(self._queue) and self._queue[0][0] <= t

    def next_due(self) -> float:
        """The delivery time [s] of the next datagram (infinite: none queued)."""
        return self._queue[0][0] if self._queue else math.inf

    def due_count(self, t: float) -> int:
        """How many datagrams :meth:`due` would return at ``t`` [s]."""
        n = 0
        for deliver, _ in self._queue:
            if deliver > t:
                break
            n += 1
        return n

    def pop(self) -> bytes:
        """The next datagram (the caller checked :meth:`pending`)."""
        return self._queue.popleft()[1]

    def due(self, t: float) -> list[bytes]:
        """Datagrams whose delivery time is <= ``t``, in order."""
        out = []
        while self._queue and self._queue[0][0] <= t:
            out.append(self._queue.popleft()[1])
        return out


@dataclass
class InputCounts:
    """What came in: datagrams, frames read, messages acted on, and rejections by reason.

    ``datagrams_rejected`` counts datagrams in which nothing was acted on; ``rejected`` counts
    each reason once per datagram, the first reason found in it (the frame reader's:
    ``bad_bytes``, ``bad_flags``, ``bad_length``, ``bad_crc``, ``undecodable``, ``truncated``,
    ``unknown_message``, ``bad_signature``, ``replayed``, ``stale_timestamp``, ``frame_cap``;
    the vehicle's: ``unsupported_message``, ``other_target``, ``unsupported_type_mask``,
    ``non_finite``, ``unsupported_command``; and ``wakeup_cap``, a datagram dropped unread).
    ``frames_read``: the frames the reader read (accepted or not); ``datagrams_cut``: the
    datagrams cut short at the cap on frames, the rest skipped unread (whatever was acted on).
    """

    datagrams: int = 0
    datagrams_rejected: int = 0
    messages_accepted: int = 0
    frames_read: int = 0
    datagrams_cut: int = 0
    rejected: dict[str, int] = field(default_factory=dict)

    def record(self, accepted_messages: int, first_reason: str | None, frames: int = 0,
               cut: bool = False) -> None:
        """Account for one datagram (``frames`` read from it, ``cut`` short at the cap)."""
        self.datagrams += 1
        self.messages_accepted += accepted_messages
        self.frames_read += frames
        self.datagrams_cut += cut
        if accepted_messages == 0:
            self.datagrams_rejected += 1
            reason = first_reason or "empty"
            self.rejected[reason] = self.rejected.get(reason, 0) + 1

    def as_dict(self) -> dict[str, object]:
        return {"datagrams": self.datagrams, "datagrams_rejected": self.datagrams_rejected,
                "messages_accepted": self.messages_accepted, "frames_read": self.frames_read,
                "datagrams_cut": self.datagrams_cut,
                "rejected": dict(sorted(self.rejected.items()))}


#: handler(t, message) -> None if acted on, else the reason it was ignored.
Handler = Callable[[float, mavlink.MAVLink_message], str | None]


class VehicleLink:
    """The vehicle side of a MAVLink link: ``system_id``, component MAV_COMP_ID_AUTOPILOT1."""

    def __init__(self, sock: UdpSocket, system_id: int, faults: LinkFaultConfig,
                 tlog: TlogWriter | None, unix_time: Callable[[float], float],
                 signing_key: bytes | None = None,
                 vehicle_time: Callable[[float], float] | None = None) -> None:
        """``vehicle_time`` maps an arrival stamp (on the transport's clock) to the vehicle clock
        (None: arrival stamps are not used, input counts from when it is read)."""
        self.sock = sock
        self._vehicle_time = vehicle_time
        self.mav = mavlink.MAVLink(None, srcSystem=system_id,
                                   srcComponent=mavlink.MAV_COMP_ID_AUTOPILOT1)
        if signing_key is not None:
            enable_signing(self.mav, signing_key, unix_time(0.0))
        #: Reads every datagram for the life of the link: from any ground station, signed ones
        #: only (and none replayed) with a key. A serial radio's chunks are read whole (its
        #: rate bounds them).
        self.reader = FrameReader(None, signing_key)
        self._max_frames = FRAMES_PER_DATAGRAM if sock.datagram else MAX_FRAMES_PER_DATAGRAM
        rng = np.random.default_rng(faults.seed)
        self.uplink = DelayLine(faults.uplink_loss, faults.uplink_latency_s, rng,
                                faults.outages_s + faults.uplink_outages_s)
        self.downlink = DelayLine(faults.downlink_loss, faults.downlink_latency_s, rng,
                                  faults.outages_s)
        self.counts = InputCounts()
        self.messages_sent = 0
        self._tlog = tlog
        self._unix_time = unix_time

    def poll(self, t: float, handler: Handler, max_datagrams: int = READ_PER_POLL,
             read: bool = True) -> int:
        """Read up to ``max_datagrams`` waiting datagrams into the uplink (offered at their
        arrival time on the vehicle clock, or at ``t`` if unstamped; not if ``read`` is False),
        then decode and handle those due at ``t`` until :data:`FRAMES_PER_POLL` frames are read
        (the rest wait, the oldest beyond :data:`MAX_WAITING` dropped: module doc). Returns the
        number of datagrams handled."""
        for data, arrival in self.sock.receive(max_datagrams) if read else ():
            stamped = arrival is not None and self._vehicle_time is not None
            self.uplink.offer(self._vehicle_time(arrival) if stamped else t, data)
        if not self.uplink.pending(t):
            return 0
        for _ in range(self.uplink.due_count(t) - MAX_WAITING):
            self.uplink.pop()
            self.counts.record(0, "wakeup_cap")
        frames_left, handled = FRAMES_PER_POLL, 0
        while frames_left > 0 and self.uplink.pending(t):
            frames_left -= self._take(t, self.uplink.pop(), handler)
            handled += 1
        return handled

    def _take(self, t: float, data: bytes, handler: Handler) -> int:
        """Decode and handle one datagram (or radio chunk); returns the frames read (at least
        1)."""
        got = self.reader.feed(data, datagram=self.sock.datagram, wall_s=self._unix_time(t),
                               max_frames=self._max_frames)
        accepted = 0
        first = got.bad_reason
        for msg in got.messages:
            if self._tlog is not None:
                self._tlog.write(self._unix_time(t), bytes(msg.get_msgbuf()))
            reason = handler(t, msg)
            if reason is None:
                accepted += 1
            else:
                first = first or reason
        self.counts.record(accepted, first, got.frames, got.cut)
        return max(got.frames, 1)

    def send(self, t: float, msg: mavlink.MAVLink_message) -> None:
        """Encode ``msg`` as MAVLink 2 from this vehicle, log it, and queue it on the downlink."""
        frame = encode_frame(self.mav, msg, self._unix_time(t))
        self.messages_sent += 1
        if self._tlog is not None:
            self._tlog.write(self._unix_time(t), frame)
        self.downlink.offer(t, frame)

    def flush(self, t: float) -> None:
        """Send the downlink datagrams due at ``t``."""
        if not self.downlink.pending(t):
            return
        for frame in self.downlink.due(t):
            self.sock.send(frame)
