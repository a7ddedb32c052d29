"""The ground station's MAVLink 2 link: serial radios, UDP and TCP, on the asyncio event loop
(the connection's file descriptor is watched with ``add_reader``, so nothing blocks).

It sends the ground station's HEARTBEAT at ``link.heartbeat_hz``, accepts traffic only from the
configured target system (read by one :class:`~gcs_hybrid.mavlink.frames.FrameReader` for the
link's life: the rest is counted by reason, without decoding), optionally signs everything it
sends and rejects unsigned, wrongly signed and replayed input (MAVLink 2 signing, key file), and
writes every message accepted and sent to ``link.tlog``. Reading, bounded per callback, and the
``udpin`` peer lock are the :mod:`~gcs_hybrid.mavlink.transport`'s; the subscriptions by message
type (telemetry, commands, time sync, offboard) the :mod:`~gcs_hybrid.mavlink.inbox`'s.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.clock import Clock, wall_clock
from gcs_hybrid.config import LinkConfig
from gcs_hybrid.errors import LinkError
from gcs_hybrid.mavlink.frames import FrameReader, encode_frame
from gcs_hybrid.mavlink.inbox import Handler, Inbox
from gcs_hybrid.mavlink.signing import SigningKeyError, enable_signing, read_signing_key
from gcs_hybrid.mavlink.stats import LinkStats
from gcs_hybrid.mavlink.transport import DatagramPort, OnEvent, open_port
from gcs_hybrid.runlog.tlog import TlogWriter


def _signing_key(cfg: LinkConfig) -> bytes | None:
    """The key of ``link.signing_key_file`` (None: no signing); LinkError if it is unreadable."""
    if not cfg.signing_key_file:
        return None
    try:
        return read_signing_key(cfg.signing_key_file)
    except SigningKeyError as exc:
        raise LinkError(f"link.signing_key_file: {exc}") from None


class MavlinkLink:
    """One MAVLink connection to one vehicle (``link.target_system``), on ``clock`` (default:
    the host's); its bytes in and out are the lockstep's ``link`` channel. What its port
    reports (a udpin peer refused or re-locked) goes to ``on_event(kind, **data)``."""

    def __init__(self, cfg: LinkConfig, tlog: TlogWriter | None = None,
                 clock: Clock | None = None, on_event: OnEvent | None = None) -> None:
        self.cfg, self.tlog = cfg, tlog
        self.clock = clock = clock or wall_clock()
        self.wall_clock = clock.unix
        key = _signing_key(cfg)
        reader = FrameReader({cfg.target_system}, key)
        self.stats = LinkStats(rejected=reader.rejected)
        self.inbox = Inbox(reader, self.stats, tlog, clock, clock.unix)
        self.port = open_port(cfg, self.inbox, self.stats, clock,
                              on_event or (lambda kind, **data: None))
        self.mav: mavlink.MAVLink = self.port.conn.mav
        if key is not None:
            enable_signing(self.mav, key, clock.unix())
        clock.watch_input("link", lambda: self.stats.bytes_in, self.port.conn.fd,
                          datagram=isinstance(self.port, DatagramPort))
        clock.watch_output("link", lambda: self.stats.bytes_out)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._heartbeat: asyncio.Task | None = None

    @property
    def last_heard(self) -> float | None:
        """Clock time of the last message from the target (None before the first)."""
        return self.inbox.last_heard

    @property
    def peer(self) -> tuple[str, int] | None:
        """udpin: the one peer answered (None before a frame was accepted, and elsewhere)."""
        return self.port.peer

    # -- lifetime ---------------------------------------------------------------------------
    def start(self) -> None:
        """Watch the connection on the running event loop and start the HEARTBEAT task."""
        self._loop = asyncio.get_running_loop()
        self._loop.add_reader(self.port.conn.fd, self.port.on_readable)
        self._heartbeat = self._loop.create_task(self._heartbeats())

    async def close(self) -> None:
        if self._heartbeat is not None:
            self._heartbeat.cancel()
            await asyncio.gather(self._heartbeat, return_exceptions=True)
        if self._loop is not None:
            self._loop.remove_reader(self.port.conn.fd)
        self.port.close()

    # -- receiving --------------------------------------------------------------------------
    def subscribe(self, msg_type: str, handler: Handler) -> None:
        """Call ``handler(msg)`` for every ``msg_type`` message from the target system."""
        self.inbox.subscribe(msg_type, handler)

    def unsubscribe(self, msg_type: str, handler: Handler) -> None:
        self.inbox.unsubscribe(msg_type, handler)

    async def wait_for(self, msg_type: str, predicate: Callable[[Any], bool] = lambda m: True,
                       timeout: float = 1.0) -> Any | None:
        """The next ``msg_type`` message satisfying ``predicate``, or None after ``timeout``."""
        return await self.inbox.wait_for(msg_type, predicate, timeout)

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

    # -- sending ----------------------------------------------------------------------------
    def send(self, msg: Any) -> None:
        """Send (signed if signing is on) and log to the tlog; on ``udpin``, to the one peer
        (nothing before a frame was accepted from it)."""
        wall = self.wall_clock()
        frame = encode_frame(self.mav, msg, wall)
        if not self.port.write(frame):
            return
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
            await self.clock.sleep(period)
