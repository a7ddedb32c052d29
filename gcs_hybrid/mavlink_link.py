"""The ground station's MAVLink 2 link (pymavlink): serial radios, UDP and TCP, on the asyncio
event loop (the connection's file descriptor is watched with ``add_reader``, so nothing blocks).

It sends the ground station's HEARTBEAT at ``link.heartbeat_hz``, accepts traffic only from the
configured target system (the rest is counted), optionally signs everything it sends and rejects
unsigned or wrongly signed input (MAVLink 2 signing, key file), and writes every message in and
out to ``link.tlog``. Plugins (telemetry, commands, time sync, offboard) subscribe by message type.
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

from .config import LinkConfig  # noqa: E402
from .signing import SigningKeyError, enable_signing, read_signing_key  # noqa: E402
from .tlog import TlogWriter  # noqa: E402

Handler = Callable[[Any], None]


class LinkError(RuntimeError):
    """The link could not be opened, or the vehicle does not answer (one-line message)."""


def open_connection(cfg: LinkConfig) -> mavutil.mavfile:
    """A pymavlink connection for ``cfg.url`` (``serial:DEVICE:BAUD`` or a pymavlink URL)."""
    kind, _, rest = cfg.url.partition(":")
    try:
        if kind == "serial":
            device, _, baud = rest.rpartition(":")
            return mavutil.mavlink_connection(device, baud=int(baud), dialect="common",
                                              source_system=cfg.source_system,
                                              source_component=cfg.source_component)
        return mavutil.mavlink_connection(cfg.url, dialect="common", retries=0,
                                          source_system=cfg.source_system,
                                          source_component=cfg.source_component)
    except (OSError, ValueError) as exc:
        raise LinkError(f"link.url {cfg.url}: cannot open ({exc})") from None


@dataclass
class LinkStats:
    """Counts of what crossed the link."""

    received: collections.Counter = field(default_factory=collections.Counter)
    sent: collections.Counter = field(default_factory=collections.Counter)
    foreign: int = 0  #: messages from another system than the target
    bad: int = 0  #: frames that failed to decode, CRC or signature
    bytes_in: int = 0
    bytes_out: int = 0


class MavlinkLink:
    """One MAVLink connection to one vehicle (``link.target_system``)."""

    def __init__(self, cfg: LinkConfig, tlog: TlogWriter | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 wall_clock: Callable[[], float] = time.time) -> None:
        self.cfg = cfg
        self.conn = open_connection(cfg)
        self.mav: mavlink.MAVLink = self.conn.mav
        self.tlog = tlog
        self.clock, self.wall_clock = clock, wall_clock
        self.stats = LinkStats()
        self.last_heard: float | None = None  #: clock time of the last message from the target
        self._handlers: dict[str, list[Handler]] = collections.defaultdict(list)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._heartbeat: asyncio.Task | None = None
        if cfg.signing_key_file:
            try:
                enable_signing(self.mav, read_signing_key(cfg.signing_key_file))
            except SigningKeyError as exc:
                self.conn.close()
                raise LinkError(f"link.signing_key_file: {exc}") from None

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

        self.subscribe(msg_type, handler)
        try:
            return await asyncio.wait_for(fut, timeout)
        except TimeoutError:
            return None
        finally:
            self.unsubscribe(msg_type, handler)

    def _on_readable(self) -> None:
        while True:
            try:
                msg = self.conn.recv_msg()
            except (OSError, mavlink.MAVError):
                self.stats.bad += 1
                return
            if msg is None:
                return
            self._dispatch(msg)

    def _dispatch(self, msg: Any) -> None:
        msg_type = msg.get_type()
        if msg_type == "BAD_DATA":
            self.stats.bad += 1
            return
        buf = msg.get_msgbuf()
        self.stats.bytes_in += len(buf)
        if self.tlog is not None:
            self.tlog.write(self.wall_clock(), bytes(buf))
        if msg.get_srcSystem() != self.cfg.target_system:
            self.stats.foreign += 1
            return
        self.stats.received[msg_type] += 1
        self.last_heard = self.clock()
        for handler in list(self._handlers.get(msg_type, ())):
            handler(msg)

    # -- sending ----------------------------------------------------------------------------
    def send(self, msg: Any) -> None:
        """Send (signed if signing is on) and log to the tlog."""
        self.mav.send(msg)
        buf = msg.get_msgbuf()
        self.stats.sent[msg.get_type()] += 1
        self.stats.bytes_out += len(buf)
        if self.tlog is not None:
            self.tlog.write(self.wall_clock(), bytes(buf))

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
