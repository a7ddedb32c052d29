"""The ground station's MAVLink 2 link (pymavlink opens it and encodes): serial radios, UDP and
TCP, on the asyncio event loop (the connection's file descriptor is watched with ``add_reader``,
so nothing blocks).

It sends the ground station's HEARTBEAT at ``link.heartbeat_hz``, accepts traffic only from the
configured target system (read by one :class:`~gcs_hybrid.mavlink.frames.FrameReader` for the
link's life: the rest is counted by reason, without decoding), optionally signs everything it
sends and rejects unsigned, wrongly signed and replayed input (MAVLink 2 signing, key file), and
writes every message accepted and sent to ``link.tlog``. Plugins (telemetry, commands, time
sync, offboard) subscribe by message type.

Under a flood, each readable callback reads a bounded amount (the rest waits in the kernel's
buffer), so the loop's other tasks (control, mocap) keep their rate. On ``udpin`` it answers one
peer: the address of the first frame accepted; datagrams from another address are dropped unread
(``other_address``) until the peer has been silent for ``link.link_timeout_s``.
"""

from __future__ import annotations

import asyncio
import collections
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

os.environ.setdefault("MAVLINK20", "1")  # before pymavlink is imported: MAVLink 2 framing

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from gcs_hybrid.config import LinkConfig  # noqa: E402
from gcs_hybrid.errors import LinkError  # noqa: E402
from gcs_hybrid.mavlink.endpoint import Kind  # noqa: E402
from gcs_hybrid.mavlink.frames import FrameReader, encode_frame  # noqa: E402
from gcs_hybrid.mavlink.signing import SigningKeyError, enable_signing, read_signing_key  # noqa: E402
from gcs_hybrid.runlog.tlog import TlogWriter  # noqa: E402

#: handler(msg) -> None if taken (or of no concern to it), else why it refused the message (a
#: reason counted in ``LinkStats.rejected``: a well-formed frame whose content is not credible).
Handler = Callable[[Any], str | None]

#: Datagrams read per readable callback at most (UDP).
MAX_DATAGRAMS_PER_CALLBACK = 64
#: Bytes read per readable callback at most (serial, TCP).
MAX_STREAM_BYTES_PER_CALLBACK = 16384
#: Longest UDP payload read [bytes].
_MAX_DATAGRAM = 65535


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


@dataclass
class LinkStats:
    """Counts of what crossed the link."""

    received: collections.Counter = field(default_factory=collections.Counter)
    sent: collections.Counter = field(default_factory=collections.Counter)
    #: Frames rejected, by reason (the frame reader's; and ``other_address``: datagrams from
    #: another address than the locked peer, dropped unread).
    rejected: collections.Counter = field(default_factory=collections.Counter)
    bytes_in: int = 0  #: bytes read from the link
    bytes_out: int = 0
    send_errors: int = 0  #: frames the OS refused to send

    @property
    def foreign(self) -> int:
        """Frames from another system than the target."""
        return self.rejected["foreign"]

    @property
    def bad(self) -> int:
        """Frames rejected for any other reason (framing, CRC, unknown id, signature, ...)."""
        return sum(self.rejected.values()) - self.foreign


class MavlinkLink:
    """One MAVLink connection to one vehicle (``link.target_system``)."""

    def __init__(self, cfg: LinkConfig, tlog: TlogWriter | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 wall_clock: Callable[[], float] = time.time) -> None:
        self.cfg = cfg
        key = None
        if cfg.signing_key_file:
            try:
                key = read_signing_key(cfg.signing_key_file)
            except SigningKeyError as exc:
                raise LinkError(f"link.signing_key_file: {exc}") from None
        self.conn = open_connection(cfg)
        self.mav: mavlink.MAVLink = self.conn.mav
        if key is not None:
            enable_signing(self.mav, key)
        self.reader = FrameReader({cfg.target_system}, key)
        self.tlog = tlog
        self.clock, self.wall_clock = clock, wall_clock
        self.stats = LinkStats(rejected=self.reader.rejected)
        self.last_heard: float | None = None  #: clock time of the last message from the target
        #: udpin: the one peer answered, and the clock time it was last accepted from.
        self.peer: tuple[str, int] | None = None
        self._peer_heard = 0.0
        self._udp = isinstance(self.conn, mavutil.mavudp)
        self._udpin = self._udp and self.conn.udp_server
        self._handlers: dict[str, list[Handler]] = collections.defaultdict(list)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._heartbeat: asyncio.Task | None = None

    # -- lifetime ---------------------------------------------------------------------------
    def start(self) -> None:
        """Watch the connection on the running event loop and start the HEARTBEAT task."""
        self._loop = asyncio.get_running_loop()
        self._loop.add_reader(self.conn.fd, self._on_readable)
        self._heartbeat = self._loop.create_task(self._heartbeats())

    async def close(self) -> None:
        if self._heartbeat is not None:
            self._heartbeat.cancel()
            await asyncio.gather(self._heartbeat, return_exceptions=True)
        if self._loop is not None:
            self._loop.remove_reader(self.conn.fd)
        self.conn.close()

    # -- receiving --------------------------------------------------------------------------
    def subscribe(self, msg_type: str, handler: Handler) -> None:
        """Call ``handler(msg)`` for every ``msg_type`` message from the target system."""
        self._handlers[msg_type].append(handler)

    def unsubscribe(self, msg_type: str, handler: Handler) -> None:
        self._handlers[msg_type].remove(handler)

    async def wait_for(self, msg_type: str, predicate: Callable[[Any], bool] = lambda m: True,
                       timeout: float = 1.0) -> Any | None:
        """The next ``msg_type`` message satisfying ``predicate``, or None after ``timeout``."""
        fut: asyncio.Future = asyncio.get_running_loop().create_future()

        def handler(msg: Any) -> None:
            if not fut.done() and predicate(msg):
                fut.set_result(msg)
            return None

        self.subscribe(msg_type, handler)
        try:
            return await asyncio.wait_for(fut, timeout)
        except TimeoutError:
            return None
        finally:
            self.unsubscribe(msg_type, handler)

    def _on_readable(self) -> None:
        """Read what is waiting, up to a bound (the rest waits for the next callback)."""
        if self._udp:
            for _ in range(MAX_DATAGRAMS_PER_CALLBACK):
                try:
                    data, addr = self.conn.port.recvfrom(_MAX_DATAGRAM)
                except (BlockingIOError, InterruptedError):
                    return
                except ConnectionRefusedError:  # ICMP port unreachable from an earlier send
                    continue
                self._on_datagram(data, addr)
            return
        try:
            data = self.conn.recv(MAX_STREAM_BYTES_PER_CALLBACK)
        except OSError:
            self.stats.rejected["read_error"] += 1
            return
        self.stats.bytes_in += len(data)
        self._deliver(self.reader.feed(data, datagram=False, wall_s=self.wall_clock()).messages)

    def _on_datagram(self, data: bytes, addr: tuple[str, int]) -> None:
        self.stats.bytes_in += len(data)
        now = self.clock()
        if (self._udpin and self.peer is not None and addr != self.peer
                and now - self._peer_heard <= self.cfg.link_timeout_s):
            self.stats.rejected["other_address"] += 1  # a datagram, not read further
            return
        messages = self.reader.feed(data, datagram=True, wall_s=self.wall_clock()).messages
        if messages and self._udpin:
            self.peer, self._peer_heard = addr, now
        self._deliver(messages)

    def _deliver(self, messages: list[Any]) -> None:
        """Log and hand the accepted messages (all from the target system) to the handlers, in
        the order they subscribed (the plugins first, then waiters); a message a handler refuses
        goes no further and is counted under its reason instead of as received."""
        for msg in messages:
            if self.tlog is not None:
                self.tlog.write(self.wall_clock(), bytes(msg.get_msgbuf()))
            msg_type = msg.get_type()
            refused = None
            for handler in list(self._handlers.get(msg_type, ())):
                refused = handler(msg)
                if refused is not None:
                    break
            if refused is not None:
                self.stats.rejected[refused] += 1
                continue
            self.stats.received[msg_type] += 1
            self.last_heard = self.clock()

    # -- sending ----------------------------------------------------------------------------
    def send(self, msg: Any) -> None:
        """Send (signed if signing is on) and log to the tlog; on ``udpin``, to the one peer
        (nothing before a frame was accepted from it)."""
        wall = self.wall_clock()
        frame = encode_frame(self.mav, msg, wall)
        if self._udpin:
            if self.peer is None:
                return
            try:
                self.conn.port.sendto(frame, self.peer)
            except OSError:
                self.stats.send_errors += 1
                return
        else:
            self.conn.write(frame)
        self.stats.sent[msg.get_type()] += 1
        self.stats.bytes_out += len(frame)
        if self.tlog is not None:
            self.tlog.write(wall, frame)

    def send_heartbeat(self) -> None:
        self.send(self.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                            0, 0, mavlink.MAV_STATE_ACTIVE))

    async def _heartbeats(self) -> None:
        period = 1.0 / self.cfg.heartbeat_hz
        while True:
            self.send_heartbeat()
            await asyncio.sleep(period)

    async def wait_vehicle(self) -> Any:
        """The vehicle's first HEARTBEAT, or LinkError after ``link.connect_timeout_s``."""
        hb = await self.wait_for("HEARTBEAT", lambda m: m.type != mavlink.MAV_TYPE_GCS,
                                 self.cfg.connect_timeout_s)
        if hb is None:
            extra = f"; {self.stats.foreign} messages from other systems" if self.stats.foreign \
                else ""
            raise LinkError(f"no HEARTBEAT from system {self.cfg.target_system} on "
                            f"{self.cfg.url} within {self.cfg.connect_timeout_s:g} s{extra}")
        return hb
