"""The MAVLink mocap source for the ground-station loop: ``async for frame in source`` yields
:class:`~gcs_hybrid.mocap.pipeline.PoseFrame`.

Every source converts the pose once from its configured convention to NED/FRD
(:mod:`gcs_hybrid.mocap.frames`), runs the sanity gate (:mod:`gcs_hybrid.mocap.gate`) and keeps
:class:`~gcs_hybrid.mocap.pipeline.MocapStats` (:mod:`gcs_hybrid.mocap.pipeline`, shared with
:class:`gcs_hybrid.mocap.motioncapture_source.MotionCaptureSource`). Times are on the ground
station's clock, an injectable callable returning seconds (default the host's monotonic clock;
a flight's :class:`gcs_hybrid.clock.Clock`, which also puts the kernel's arrival stamps on its
time and counts the source's bytes for the lockstep).

:class:`MavlinkMocapSource` reads ATT_POS_MOCAP and ODOMETRY (MAVLink 2 or 1) from a UDP socket
on the event loop (no threads). At each wake-up it reads every datagram waiting (up to
:data:`READS_PER_WAKEUP`), each with the kernel's arrival stamp, and hands them to
:class:`~gcs_hybrid.mocap.mavlink_poses.MavlinkPoses`, which decodes the newest few (bounded
work) and times each pose by its arrival: asyncio's own datagram transport reads one datagram
per loop iteration and gives no arrival time, so a backlog drained oldest first while fresh
frames waited behind it, each read late and judged stale.
"""

from __future__ import annotations

import asyncio
import collections
import socket
from collections.abc import Callable

from gcs_hybrid.clock import Clock as FlightClock
from gcs_hybrid.clock import arrivals, wall
from gcs_hybrid.clock.arrival import enable_arrival_stamps, read_datagrams
from gcs_hybrid.config import LinkConfig, MocapInputConfig
from gcs_hybrid.errors import MocapSourceError
from gcs_hybrid.mavlink.endpoint import UDP_RCVBUF_BYTES
from gcs_hybrid.mocap.mavlink_poses import MavlinkPoses, VehicleToLocal
from gcs_hybrid.mocap.pipeline import MocapStats, PoseFrame, PosePipeline

#: Clock of the ground station: seconds, monotonic.
Clock = Callable[[], float]

#: Frames kept for a slow consumer; older ones are dropped (counted in ``MocapStats.dropped``).
QUEUE_FRAMES = 256
#: Datagrams read per wake-up at most (a flood's are read on at the next ones; the loop's other
#: work runs in between). Reading is cheap beside decoding, which is bounded further
#: (:data:`~gcs_hybrid.mocap.mavlink_poses.DATAGRAMS_PER_WAKEUP`).
READS_PER_WAKEUP = 1024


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


class MavlinkMocapSource:
    """ATT_POS_MOCAP / ODOMETRY poses from a UDP endpoint (``cfg.url`` = ``udpin:HOST:PORT``),
    read as :class:`~gcs_hybrid.mocap.mavlink_poses.MavlinkPoses` says (time stamps, frames,
    the sender heard: ``cfg.source_hosts`` and ``cfg.system_id``, None: ``link_target``, the
    vehicle the link talks to).

    Use: ``await source.start()`` (binds; ``source.port`` is the bound port), then
    ``async for frame in source``; ``close()`` ends the iteration. Or ``async with``.
    """

    def __init__(self, cfg: MocapInputConfig, vehicle_to_local: VehicleToLocal | None = None,
                 clock: Clock = wall.monotonic, *,
                 link_target: int = LinkConfig.target_system) -> None:
        self.cfg = cfg
        endpoint = cfg.endpoint()
        self.host, self._port = endpoint.host, endpoint.port
        #: The MAVLink system id the poses must come from.
        self.system_id = link_target if cfg.system_id is None else cfg.system_id
        self._clock = clock
        self._poses = MavlinkPoses(cfg, self.system_id, vehicle_to_local)
        self._queue = _FrameQueue(self._poses.pipeline)
        self._sock: socket.socket | None = None
        self._loop: asyncio.AbstractEventLoop | None = None

    async def start(self) -> None:
        """Bind the UDP endpoint (once); MocapSourceError if it cannot be bound."""
        if self._sock is not None:
            return
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setblocking(False)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, UDP_RCVBUF_BYTES)
        try:
            sock.bind((self.host, self._port))
        except OSError as exc:
            sock.close()
            raise MocapSourceError(f"mocap_input.url {self.cfg.url}: cannot bind "
                                   f"({exc.strerror or exc})") from None
        enable_arrival_stamps(sock)
        self._sock = sock
        self._port = sock.getsockname()[1]
        self._loop = asyncio.get_running_loop()
        self._loop.add_reader(sock.fileno(), self._on_readable)
        if isinstance(self._clock, FlightClock):
            self._clock.watch_input("mocap", lambda: self._poses.bytes_in, sock.fileno(),
                                    datagram=True)

    @property
    def port(self) -> int:
        """The bound UDP port (the configured one, or the one chosen for port 0)."""
        return self._port

    @property
    def stats(self) -> MocapStats:
        """Counters now (rate over the last second of the clock)."""
        return self._poses.pipeline.stats(self._clock())

    def close(self) -> None:
        """Release the socket; a waiting ``async for`` ends."""
        if self._sock is not None and self._loop is not None and self._sock.fileno() >= 0:
            self._loop.remove_reader(self._sock.fileno())
            self._sock.close()
        self._queue.close()

    async def __aenter__(self) -> MavlinkMocapSource:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        self.close()

    def __aiter__(self) -> MavlinkMocapSource:
        return self

    async def __anext__(self) -> PoseFrame:
        if self._sock is None and not self._queue.closed:
            raise MocapSourceError("MavlinkMocapSource: call start() before iterating")
        return await self._queue.get()

    def _on_readable(self) -> None:
        assert self._sock is not None
        datagrams = read_datagrams(self._sock, READS_PER_WAKEUP)
        for frame in self._poses.read(datagrams, arrivals(self._clock)):
            self._queue.put(frame)
