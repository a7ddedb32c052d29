"""Mocap sources for the ground-station loop: ``async for frame in source`` yields PoseFrame.

Every source converts the pose once from its configured convention to NED/FRD
(:mod:`gcs_hybrid.mocap.frames`), runs the sanity gate (:mod:`gcs_hybrid.mocap.gate`) and keeps
:class:`MocapStats`. Times are on the ground station's clock, an injectable callable returning
seconds (default the host's monotonic clock; a flight's :class:`gcs_hybrid.clock.Clock`, which
also counts the source's bytes for the lockstep).

:class:`MavlinkMocapSource` reads ATT_POS_MOCAP and ODOMETRY (MAVLink 2 or 1) from a UDP
endpoint through asyncio's datagram endpoint (no threads). :class:`PosePipeline` is the part
shared with :class:`gcs_hybrid.mocap.motioncapture_source.MotionCaptureSource`.
"""

from __future__ import annotations

import asyncio
import collections
import ipaddress
import math
import socket
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.clock import Clock as FlightClock
from gcs_hybrid.clock import wall
from gcs_hybrid.config import LinkConfig, MocapInputConfig
from gcs_hybrid.errors import MocapSourceError
from gcs_hybrid.mavlink.endpoint import UDP_RCVBUF_BYTES
from gcs_hybrid.mavlink.frames import FrameReader
from gcs_hybrid.mocap.frames import frame_conversion
from gcs_hybrid.mocap.gate import Candidate, GateParams, GateState, gate
from gcs_hybrid.rotations import quat_to_matrix

#: Clock of the ground station: seconds, monotonic.
Clock = Callable[[], float]
#: Maps a vehicle time [s] to the ground station's clock [s]; None while no mapping is known.
VehicleToLocal = Callable[[float], float | None]

#: Frames kept for a slow consumer; older ones are dropped (counted in ``MocapStats.dropped``).
QUEUE_FRAMES = 256
#: Window of the rate estimate [s].
RATE_WINDOW_S = 1.0
#: ODOMETRY frames accepted: the pose of a body FRD frame in a local NED or FRD frame.
ODOMETRY_FRAMES = (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_FRD)
ODOMETRY_CHILD_FRAMES = (mavlink.MAV_FRAME_BODY_FRD,)


@dataclass(frozen=True, eq=False)
class PoseFrame:
    """One accepted mocap pose.

    ``t_capture``: when the pose was captured, ``t_receive``: when the ground station received
    it, both on the ground station's clock [s]. ``position`` (3,) NED [m]; ``rotation`` (3, 3)
    body FRD -> NED; ``quaternion`` (4,) [w, x, y, z] of ``rotation`` (unit). ``anchor``: the
    gate's anchoring it was accepted under (0 from the start, +1 per re-anchoring): frames of
    different anchors do not continue each other. ``stamp``: the capture time on the source's
    own clock [s] (the gate's, see :class:`~gcs_hybrid.mocap.gate.Candidate`), untouched by the
    clock mapping's steps; None where no source gave one.
    """

    t_capture: float
    t_receive: float
    position: np.ndarray
    rotation: np.ndarray
    quaternion: np.ndarray
    anchor: int = 0
    stamp: float | None = None


@dataclass(frozen=True)
class MocapStats:
    """What a source has seen.

    ``received``: input items (each decoded message or undecodable chunk, each library frame);
    ``accepted`` + sum(``rejected``) == ``received``; ``rejected`` by reason: the gate's
    (``pose_filter.GATE_REASONS``), ``capture_time_backwards``, and the source's own (MAVLink:
    ``other_source`` (a datagram from an address not in ``source_hosts``, not decoded),
    ``other_system`` (a message from another system id), ``bad_crc``, ``bad_length``,
    ``bad_bytes``, ``unknown_message``, ``truncated``, ``other_message``, ``odometry_frame``,
    ``odometry_failed``; motioncapture: ``rigid_body_missing``). ``time_fallbacks``: accepted
    frames whose capture time was taken as receive - latency because the vehicle-clock mapping
    was not available.
    ``dropped``: accepted frames discarded unread (consumer too slow). ``timeouts``: waits for a
    frame that exceeded ``timeout_s`` (motioncapture). ``reanchors``: gate re-anchorings.
    ``rate_hz``: accepted frames received over the last second.
    """

    received: int = 0
    accepted: int = 0
    rejected: dict[str, int] = field(default_factory=dict)
    time_fallbacks: int = 0
    dropped: int = 0
    timeouts: int = 0
    reanchors: int = 0
    rate_hz: float = 0.0


class PosePipeline:
    """Conversion to NED/FRD, the gate and the counters, for one source (explicit times)."""

    def __init__(self, cfg: MocapInputConfig) -> None:
        self.conversion = frame_conversion(cfg.frame)
        self.params = GateParams(max_speed_m_s=cfg.max_speed_m_s, reanchor_after_s=cfg.timeout_s,
                                 max_latency_s=cfg.max_latency_s,
                                 stamp_tolerance_s=cfg.stamp_tolerance_s)
        self.state = GateState()
        self.received = 0
        self.accepted = 0
        self.rejected: dict[str, int] = {}
        self.time_fallbacks = 0
        self.dropped = 0
        self.timeouts = 0
        self._accepted_at: collections.deque[float] = collections.deque()
        self._last_capture: float | None = None

    def reject(self, reason: str) -> None:
        """Count one input item rejected for ``reason``."""
        self.received += 1
        self.rejected[reason] = self.rejected.get(reason, 0) + 1

    def process(self, stamp: float, t_capture: float, t_receive: float, position: np.ndarray,
                quaternion: np.ndarray, time_fallback: bool = False) -> PoseFrame | None:
        """Convert and gate one pose in the source's convention; the frame if accepted.

        ``stamp``: capture time on the source's clock [s] (for the gate); ``t_capture``,
        ``t_receive``: on the ground station's clock [s]; ``time_fallback``: ``t_capture`` is
        receive - latency because the clock mapping was missing (counted if accepted; the gate
        then checks the stamp against the anchor frame only). Yielded capture times increase
        strictly within an anchoring: a frame whose ``t_capture`` is not after the last
        accepted one (the clock mapping appeared or stepped back) is ``capture_time_backwards``;
        a re-anchoring of the gate forgets the last capture time.
        """
        with np.errstate(invalid="ignore", over="ignore"):  # garbage in: the gate rejects it
            candidate = Candidate(stamp, t_receive, self.conversion.position(position),
                                  self.conversion.attitude(quaternion),
                                  None if time_fallback else t_capture)
        if not math.isfinite(t_capture):
            self.reject("non_finite")
            return None
        reanchors = self.state.reanchors
        self.state, ok, reason = gate(self.params, self.state, candidate)
        if self.state.reanchors != reanchors:
            self._last_capture = None
        if ok is None:
            self.reject(str(reason))
            return None
        if self._last_capture is not None and t_capture <= self._last_capture:
            self.reject("capture_time_backwards")  # a sane pose: the gate keeps it as reference
            return None
        self.received += 1
        self.accepted += 1
        self.time_fallbacks += time_fallback
        self._accepted_at.append(t_receive)
        self._last_capture = t_capture
        return PoseFrame(t_capture, t_receive, ok.position, quat_to_matrix(ok.quaternion),
                         ok.quaternion, self.state.reanchors, ok.stamp)

    def stats(self, now: float) -> MocapStats:
        """A snapshot at ground-station time ``now`` [s]."""
        while self._accepted_at and self._accepted_at[0] <= now - RATE_WINDOW_S:
            self._accepted_at.popleft()
        return MocapStats(self.received, self.accepted, dict(sorted(self.rejected.items())),
                          self.time_fallbacks, self.dropped, self.timeouts, self.state.reanchors,
                          len(self._accepted_at) / RATE_WINDOW_S)


class _FrameQueue:
    """Accepted frames waiting for ``async for``: bounded (oldest dropped), closable."""

    def __init__(self, pipeline: PosePipeline) -> None:
        self._frames: collections.deque[PoseFrame] = collections.deque()
        self._ready = asyncio.Event()
        self._pipeline = pipeline
        self.closed = False

    def put(self, frame: PoseFrame) -> None:
        if len(self._frames) >= QUEUE_FRAMES:
            self._frames.popleft()
            self._pipeline.dropped += 1
        self._frames.append(frame)
        self._ready.set()

    def close(self) -> None:
        self.closed = True
        self._ready.set()

    async def get(self) -> PoseFrame:
        """The oldest waiting frame; StopAsyncIteration once closed."""
        while not self._frames:
            if self.closed:
                raise StopAsyncIteration
            self._ready.clear()
            await self._ready.wait()
        return self._frames.popleft()


class _Protocol(asyncio.DatagramProtocol):
    def __init__(self, on_datagram: Callable[[bytes, tuple], None]) -> None:
        self._on_datagram = on_datagram

    def datagram_received(self, data: bytes, addr: tuple) -> None:
        self._on_datagram(data, addr)


class MavlinkMocapSource:
    """ATT_POS_MOCAP / ODOMETRY poses from a UDP endpoint (``cfg.url`` = ``udpin:HOST:PORT``).

    Time stamps (``time_usec``): with ``cfg.time_base == "vehicle"`` the capture time is
    ``vehicle_to_local(time_usec * 1e-6)``; when that is None (no callable, or no mapping yet) it
    falls back to receive - ``cfg.latency_s`` (counted in ``time_fallbacks``). With
    ``"receive"`` it is receive - ``cfg.latency_s`` and ``time_usec`` is ignored. The gate checks
    repeats, order and speed on ``time_usec`` (vehicle) or on that capture time (receive).
    ``cfg.frame`` applies to both messages; ODOMETRY must declare ``frame_id`` LOCAL_NED or
    LOCAL_FRD and ``child_frame_id`` BODY_FRD (else ``odometry_frame``), and quality -1 (failed)
    is ``odometry_failed``. Other messages are ``other_message``.

    Only the configured sender is heard: a datagram from an address not in ``cfg.source_hosts``
    is ``other_source`` (dropped undecoded), a message from a system id other than
    ``cfg.system_id`` (None: ``link_target``, the vehicle the link talks to) is ``other_system``.

    Use: ``await source.start()`` (binds; ``source.port`` is the bound port), then
    ``async for frame in source``; ``close()`` ends the iteration. Or ``async with``.
    """

    def __init__(self, cfg: MocapInputConfig, vehicle_to_local: VehicleToLocal | None = None,
                 clock: Clock = wall.monotonic, *,
                 link_target: int = LinkConfig.target_system) -> None:
        self.cfg = cfg
        endpoint = cfg.endpoint()
        self.host, self._port = endpoint.host, endpoint.port
        self._hosts = frozenset(str(ipaddress.ip_address(h)) for h in cfg.source_hosts)
        #: The MAVLink system id the poses must come from.
        self.system_id = link_target if cfg.system_id is None else cfg.system_id
        self._vehicle_to_local = vehicle_to_local
        self._clock = clock
        self._pipeline = PosePipeline(cfg)
        self._queue = _FrameQueue(self._pipeline)
        self._transport: asyncio.DatagramTransport | None = None
        #: Reads every datagram (unsigned, any system: it keeps no state between datagrams).
        self._reader = FrameReader()
        #: Bytes of every datagram read (from any sender): the lockstep's ``mocap`` channel.
        self.bytes_in = 0

    async def start(self) -> None:
        """Bind the UDP endpoint (once); MocapSourceError if it cannot be bound."""
        if self._transport is not None:
            return
        loop = asyncio.get_running_loop()
        try:
            transport, _ = await loop.create_datagram_endpoint(
                lambda: _Protocol(self._on_datagram), local_addr=(self.host, self._port))
        except OSError as exc:
            raise MocapSourceError(f"mocap_input.url {self.cfg.url}: cannot bind "
                                   f"({exc.strerror or exc})") from None
        sock = transport.get_extra_info("socket")
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, UDP_RCVBUF_BYTES)
        self._transport = transport
        self._port = transport.get_extra_info("sockname")[1]
        if isinstance(self._clock, FlightClock):
            self._clock.watch_input("mocap", lambda: self.bytes_in, sock.fileno(), datagram=True)

    @property
    def port(self) -> int:
        """The bound UDP port (the configured one, or the one chosen for port 0)."""
        return self._port

    @property
    def stats(self) -> MocapStats:
        """Counters now (rate over the last second of the clock)."""
        return self._pipeline.stats(self._clock())

    def close(self) -> None:
        """Release the socket; a waiting ``async for`` ends."""
        if self._transport is not None:
            self._transport.close()
        self._queue.close()

    async def __aenter__(self) -> MavlinkMocapSource:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        self.close()

    def __aiter__(self) -> MavlinkMocapSource:
        return self

    async def __anext__(self) -> PoseFrame:
        if self._transport is None and not self._queue.closed:
            raise MocapSourceError("MavlinkMocapSource: call start() before iterating")
        return await self._queue.get()

    def _on_datagram(self, data: bytes, addr: tuple) -> None:
        self.bytes_in += len(data)
        if addr[0] not in self._hosts:
            self._pipeline.reject("other_source")
            return
        t_receive = self._clock()
        datagram = self._reader.feed(data, datagram=True)
        messages, bad = datagram.messages, datagram.bad_reason
        if bad is not None:
            self._pipeline.reject(bad)
        for msg in messages:
            frame = self._handle(msg, t_receive)
            if frame is not None:
                self._queue.put(frame)

    def _handle(self, msg: mavlink.MAVLink_message, t_receive: float) -> PoseFrame | None:
        if msg.get_srcSystem() != self.system_id:
            self._pipeline.reject("other_system")
            return None
        msg_id = msg.get_msgId()
        if msg_id == mavlink.MAVLINK_MSG_ID_ODOMETRY:
            if msg.frame_id not in ODOMETRY_FRAMES or msg.child_frame_id not in (
                    ODOMETRY_CHILD_FRAMES):
                self._pipeline.reject("odometry_frame")
                return None
            if msg.quality == -1:
                self._pipeline.reject("odometry_failed")
                return None
        elif msg_id != mavlink.MAVLINK_MSG_ID_ATT_POS_MOCAP:
            self._pipeline.reject("other_message")
            return None
        t_fallback = t_receive - self.cfg.latency_s
        if self.cfg.time_base == "receive":
            stamp, t_capture, fallback = t_fallback, t_fallback, False
        else:
            stamp = msg.time_usec * 1e-6
            mapped = None if self._vehicle_to_local is None else self._vehicle_to_local(stamp)
            fallback = mapped is None
            t_capture = t_fallback if mapped is None else mapped
        return self._pipeline.process(stamp, t_capture, t_receive,
                                      np.array([msg.x, msg.y, msg.z]), np.array(msg.q),
                                      time_fallback=fallback)
