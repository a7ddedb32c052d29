"""The link's transport, one port per kind of endpoint (pymavlink opens the connection): a byte
stream (serial, TCP), UDP out, and UDP in answering one peer.

Under a flood, each readable callback does a bounded amount of work, so the loop's other tasks
(control, mocap) keep their rate. On UDP it reads at most :data:`MAX_DATAGRAMS_PER_CALLBACK`
datagrams, and decodes them one after the other until :data:`MAX_FRAMES_PER_CALLBACK` frames
have been read (it ends the datagram it is in), each at most
:data:`~gcs_hybrid.mavlink.frames.MAX_FRAMES_PER_DATAGRAM` frames; on serial and TCP, at most
:data:`MAX_STREAM_BYTES_PER_CALLBACK` bytes and :data:`MAX_FRAMES_PER_CALLBACK` frames of them.
What a cap cuts short is skipped unread (``frame_cap``). Datagrams read once the frames are
spent are dropped unread, one count each (``wakeup_cap``): the socket is drained, so a flood
leaves no backlog in the kernel's buffer for the genuine datagrams to wait behind. The caps are
sized so that what the vehicle sent during a long stall of the station (3.5 s of the SITL
vehicle's 145 messages/s) is read whole, in one callback.

On ``udpin`` a port answers one peer: the address of the first frame accepted, the vehicle
heard first. Datagrams from another address are dropped unread (``other_address``), and the
first of each new address is reported (``on_event("peer", ...)``, at most
:data:`MAX_REFUSED_ADDRESSES` of them). The peer moves to a new address (a re-lock) only after
it has been silent for ``link.link_timeout_s``, and only on a signed link (the new address's
frames carry the key: only the vehicle has it), or where the operator said so
(``link.relock_unsigned``): on an unsigned link anyone on the network can send a HEARTBEAT as
system 1, and would otherwise become "the vehicle" the moment the real one fell silent (a radio
hiccup), leaving the real one's datagrams dropped.

A port hands what it read to the link's :class:`~gcs_hybrid.mavlink.inbox.Inbox` in two steps,
``decode`` then ``deliver``, so that the udpin peer is locked before a handler answers.
"""

from __future__ import annotations

import os
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

os.environ.setdefault("MAVLINK20", "1")  # before pymavlink is imported: MAVLink 2 framing

from pymavlink import mavutil  # noqa: E402

from gcs_hybrid.clock.arrival import MAX_DATAGRAM  # noqa: E402
from gcs_hybrid.config import LinkConfig  # noqa: E402
from gcs_hybrid.errors import LinkError  # noqa: E402
from gcs_hybrid.mavlink.endpoint import Kind  # noqa: E402
from gcs_hybrid.mavlink.frames import MAX_FRAMES_PER_DATAGRAM  # noqa: E402
from gcs_hybrid.mavlink.inbox import Inbox  # noqa: E402
from gcs_hybrid.mavlink.stats import LinkStats  # noqa: E402

#: Datagrams read per readable callback at most (UDP): the rest waits for the next callback.
MAX_DATAGRAMS_PER_CALLBACK = 1024
#: Frames a readable callback reads before it drops the datagrams it reads (it ends the one it
#: is in: 639 frames at most, about 20 ms of decoding); a stream read's frames at most.
MAX_FRAMES_PER_CALLBACK = 512
#: Bytes read per readable callback at most (serial, TCP).
MAX_STREAM_BYTES_PER_CALLBACK = 16384
#: Other addresses whose first refused datagram is reported; the rest are only counted.
MAX_REFUSED_ADDRESSES = 16

#: on_event(kind, **data): what the port reports (the flight logs it as an event).
OnEvent = Callable[..., None]


def open_connection(cfg: LinkConfig) -> mavutil.mavfile:
    """A pymavlink connection for ``cfg.url`` (a serial device, or pymavlink's URL)."""
    endpoint = cfg.endpoint()
    try:
        if endpoint.kind is Kind.SERIAL:
            return mavutil.mavlink_connection(endpoint.device, baud=endpoint.baud,
                                              dialect="common", source_system=cfg.source_system,
                                              source_component=cfg.source_component)
        return mavutil.mavlink_connection(str(endpoint), dialect="common", retries=0,
                                          source_system=cfg.source_system,
                                          source_component=cfg.source_component)
    except (OSError, ValueError) as exc:
        raise LinkError(f"link.url {cfg.url}: cannot open ({exc})") from None


class Port(ABC):
    """A pymavlink connection read a bounded amount per readable callback (``on_readable``)."""

    #: The one peer answered (udpin only; None elsewhere, and before the first frame accepted).
    peer: tuple[str, int] | None = None

    def __init__(self, conn: mavutil.mavfile, inbox: Inbox, stats: LinkStats) -> None:
        self.conn, self.inbox, self.stats = conn, inbox, stats

    @abstractmethod
    def on_readable(self) -> None:
        """Read what is waiting, up to a bound (the rest waits for the next callback)."""

    def write(self, frame: bytes) -> bool:
        """Send ``frame``; whether it went out."""
        self.conn.write(frame)
        return True

    def close(self) -> None:
        self.conn.close()


class StreamPort(Port):
    """Serial and TCP: a byte stream."""

    def on_readable(self) -> None:
        try:
            data = self.conn.recv(MAX_STREAM_BYTES_PER_CALLBACK)
        except OSError:
            self.stats.rejected["read_error"] += 1
            return
        self.stats.bytes_in += len(data)
        self.inbox.deliver(self.inbox.decode(data, False, MAX_FRAMES_PER_CALLBACK).messages)


class DatagramPort(Port):
    """UDP out: datagrams to the configured address, replies taken on the same socket."""

    def on_readable(self) -> None:
        frames_left = MAX_FRAMES_PER_CALLBACK
        for _ in range(MAX_DATAGRAMS_PER_CALLBACK):
            try:
                data, addr = self.conn.port.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionRefusedError:  # ICMP port unreachable from an earlier send
                continue
            self.stats.bytes_in += len(data)
            frames_left -= self._on_datagram(data, addr, frames_left)

    def _on_datagram(self, data: bytes, addr: tuple[str, int], frames_left: int) -> int:
        """Take ``data`` from ``addr`` (``frames_left``: of the callback's); returns the frames
        read."""
        messages, frames = self._read(data, frames_left)
        self.inbox.deliver(messages)
        return frames

    def _read(self, data: bytes, frames_left: int) -> tuple[list[Any], int]:
        """The messages of ``data`` (none left of the callback's frames: dropped unread,
        ``wakeup_cap``) and the frames read (at least 1 for a datagram scanned)."""
        if frames_left <= 0:
            self.stats.rejected["wakeup_cap"] += 1
            return [], 0
        got = self.inbox.decode(data, True, MAX_FRAMES_PER_DATAGRAM)
        return got.messages, max(got.frames, 1)


class UdpinPort(DatagramPort):
    """UDP in: answers one peer, the address of the first frame accepted; ``relock``: another
    address may take its place once it has been silent for ``timeout_s`` [s of ``clock``]
    (a signed link, or the operator's ``link.relock_unsigned``). ``refused``: the datagrams
    dropped per other address (the first :data:`MAX_REFUSED_ADDRESSES` addresses). Reported:
    the first datagram of each of those addresses, the first refused while the peer is silent
    (a re-lock attempt: once per silence), and each re-lock."""

    def __init__(self, conn: mavutil.mavfile, inbox: Inbox, stats: LinkStats,
                 clock: Callable[[], float], timeout_s: float, relock: bool,
                 on_event: OnEvent) -> None:
        super().__init__(conn, inbox, stats)
        self.clock, self.timeout_s, self.relock = clock, timeout_s, relock
        self._on_event = on_event
        self._peer_heard = 0.0  #: clock time the peer was last accepted from
        self._attempt_reported = False  #: a re-lock attempt reported since the peer was heard
        self.refused: dict[tuple[str, int], int] = {}

    def _on_datagram(self, data: bytes, addr: tuple[str, int], frames_left: int) -> int:
        now = self.clock()
        other = self.peer is not None and addr != self.peer
        silent = now - self._peer_heard > self.timeout_s
        if other and not (self.relock and silent):
            self._refuse(addr, now, silent)  # a datagram, not read further
            return 0
        messages, frames = self._read(data, frames_left)
        if messages:
            if other:
                self._on_event("peer", state="relocked", address=list(addr),
                               previous=list(self.peer), silent_s=round(now - self._peer_heard, 3))
            self.peer, self._peer_heard, self._attempt_reported = addr, now, False
        self.inbox.deliver(messages)
        return frames

    def _refuse(self, addr: tuple[str, int], now: float, silent: bool) -> None:
        self.stats.rejected["other_address"] += 1
        new = addr not in self.refused and len(self.refused) < MAX_REFUSED_ADDRESSES
        if addr in self.refused or new:
            self.refused[addr] = self.refused.get(addr, 0) + 1
        attempt = silent and not self._attempt_reported
        if new or attempt:
            self._attempt_reported = self._attempt_reported or attempt
            self._on_event("peer", state="refused", address=list(addr), peer=list(self.peer),
                           peer_silent_s=round(now - self._peer_heard, 3), relock_attempt=silent)

    def write(self, frame: bytes) -> bool:
        """Send ``frame`` to the peer (nothing before a frame was accepted from it)."""
        if self.peer is None:
            return False
        try:
            self.conn.port.sendto(frame, self.peer)
        except OSError:
            self.stats.send_errors += 1
            return False
        return True


def open_port(cfg: LinkConfig, inbox: Inbox, stats: LinkStats, clock: Callable[[], float],
              on_event: OnEvent) -> Port:
    """The port for ``cfg.url`` handing what it reads to ``inbox`` (what it reports to
    ``on_event``); LinkError if it cannot open."""
    conn = open_connection(cfg)
    kind = cfg.endpoint().kind
    if kind is Kind.UDPIN:
        relock = bool(cfg.signing_key_file) or cfg.relock_unsigned
        return UdpinPort(conn, inbox, stats, clock, cfg.link_timeout_s, relock, on_event)
    if kind is Kind.UDPOUT:
        return DatagramPort(conn, inbox, stats)
    return StreamPort(conn, inbox, stats)
