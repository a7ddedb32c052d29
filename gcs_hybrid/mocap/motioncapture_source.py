"""Mocap poses from libmotioncapture (vicon, optitrack, qualisys, vrpn, mock; PyPI motioncapture).

The library's blocking calls (``connect``, ``waitForNextFrame``, reading
``rigidBodies[name]``) run in a child process (:mod:`gcs_hybrid.mocap.motioncapture_worker`) that
streams one line per frame over a pipe read by the event loop: ``connect`` can block while
holding the GIL, which would stall the whole ground station if it ran in a thread. The
connection is bounded by ``cfg.connect_timeout_s`` (the child is killed and a
:class:`MocapSourceError` raised); each wait for a frame by ``cfg.timeout_s`` (counted in
``MocapStats.timeouts``; the iteration keeps waiting, the loop's own mocap timeout decides).

The library gives no capture time stamp, so the capture time is receive - ``cfg.latency_s``
(the config requires ``time_base: receive`` for this source), the receive time being when the
client had the frame (its stamp, put on the flight's clock: :func:`gcs_hybrid.clock.arrivals`),
not when the line was read. Poses are converted from
``cfg.frame`` and gated as in :mod:`gcs_hybrid.mocap.mavlink_source`; a frame without the rigid body
``cfg.rigid_body`` is rejected as ``rigid_body_missing``.
"""

from __future__ import annotations

import asyncio
import importlib.util
import json
import sys
from collections.abc import Mapping

import numpy as np

from gcs_hybrid.clock import arrivals, wall
from gcs_hybrid.config import MocapInputConfig
from gcs_hybrid.errors import MocapSourceError
from gcs_hybrid.mocap.mavlink_source import Clock
from gcs_hybrid.mocap.pipeline import MocapStats, PoseFrame, PosePipeline


class MotionCaptureSource:
    """``async for frame in source`` over libmotioncapture's ``cfg.backend`` at ``cfg.hostname``.

    ``options``: further backend settings passed to ``motioncapture.connect`` as strings (for
    example ``interface_ip`` for optitrack, or the mock's ``rigid_bodies`` =
    ``"name(x,y,z,qw,qx,qy,qz)"`` and ``frequency`` [Hz]); ``hostname`` comes from ``cfg``.
    """

    def __init__(self, cfg: MocapInputConfig, clock: Clock = wall.monotonic,
                 options: Mapping[str, str] | None = None) -> None:
        self.cfg = cfg
        self._clock = clock
        self._options = {"hostname": cfg.hostname, **dict(options or {})}
        self._pipeline = PosePipeline(cfg)
        self._proc: asyncio.subprocess.Process | None = None
        self._closed = False

    async def start(self) -> None:
        """Start the client and wait for its connection (at most ``cfg.connect_timeout_s``)."""
        if importlib.util.find_spec("motioncapture") is None:
            raise MocapSourceError("mocap_input.source motioncapture: the optional package "
                                   "'motioncapture' is not installed "
                                   "(pip install 'gcs-hybrid[motioncapture]')")
        spec = {"backend": self.cfg.backend, "options": self._options,
                "rigid_body": self.cfg.rigid_body}
        self._proc = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "gcs_hybrid.mocap.motioncapture_worker", json.dumps(spec),
            stdin=asyncio.subprocess.DEVNULL, stdout=asyncio.subprocess.PIPE)
        where = f"{self.cfg.backend} at {self.cfg.hostname}"
        try:
            line = await asyncio.wait_for(self._read_line(), self.cfg.connect_timeout_s)
        except TimeoutError:
            await self.aclose()
            raise MocapSourceError(f"motioncapture: no connection to {where} within "
                                   f"{self.cfg.connect_timeout_s:g} s") from None
        if not line.get("connected"):
            await self.aclose()
            raise MocapSourceError(f"motioncapture: cannot connect to {where}: "
                                   f"{line.get('error', 'client exited')}")

    @property
    def stats(self) -> MocapStats:
        """Counters now (rate over the last second of the clock)."""
        return self._pipeline.stats(self._clock())

    def close(self) -> None:
        """Stop the client; a waiting ``async for`` ends."""
        self._closed = True
        if self._proc is not None and self._proc.returncode is None:
            self._proc.kill()

    async def aclose(self) -> None:
        """:meth:`close`, then wait for the client to exit."""
        self.close()
        if self._proc is not None:
            await self._proc.wait()

    async def __aenter__(self) -> MotionCaptureSource:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()

    def __aiter__(self) -> MotionCaptureSource:
        return self

    async def __anext__(self) -> PoseFrame:
        if self._proc is None and not self._closed:
            raise MocapSourceError("MotionCaptureSource: call start() before iterating")
        while not self._closed:
            try:
                line = await asyncio.wait_for(self._read_line(), self.cfg.timeout_s)
            except TimeoutError:
                self._pipeline.timeouts += 1
                continue
            if self._closed:
                break
            if "error" in line or not line:
                raise MocapSourceError(f"motioncapture: client stopped: "
                                       f"{line.get('error', 'exited')}")
            t_receive = arrivals(self._clock).at(line.get("t"))
            if line.get("missing"):
                self._pipeline.reject("rigid_body_missing")
                continue
            t_capture = t_receive - self.cfg.latency_s
            frame = self._pipeline.process(t_capture, t_capture, t_receive,
                                           np.array(line["p"], dtype=float),
                                           np.array(line["q"], dtype=float))
            if frame is not None:
                return frame
        raise StopAsyncIteration

    async def _read_line(self) -> dict:
        """The client's next line as a dict; ``{}`` at end of stream."""
        assert self._proc is not None and self._proc.stdout is not None
        raw = await self._proc.stdout.readline()
        return json.loads(raw) if raw else {}
