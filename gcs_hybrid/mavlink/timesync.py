"""Time sync plugin: TIMESYNC round trips measure the link latency and the offset between the
vehicle's clock and the ground station's, so vehicle time stamps (ATT_POS_MOCAP.time_usec from
the SITL plant, ATTITUDE.time_boot_ms) can be placed on the ground station's clock.

PX4's convention: a request has tc1 = 0 and ts1 = the sender's time [ns]; the answer echoes ts1
and puts the responder's time in tc1. With the request sent at a and answered at b (local clock),
offset = tc1 - (a + b)/2 and t_local = t_vehicle - offset. The offset estimate is the one of the
round trip with the smallest RTT among the last ``window`` (least disturbed by queueing).
"""

from __future__ import annotations

import asyncio
import statistics
from collections import deque
from collections.abc import Callable
from typing import Any

from gcs_hybrid.mavlink.link import MavlinkLink


class TimeSync:
    """Sends TIMESYNC requests every ``period_s`` [s of the link's clock] and answers the
    vehicle's own requests; ``clock_ns`` [ns]: the link's clock unless given."""

    def __init__(self, link: MavlinkLink, period_s: float = 0.2, window: int = 25,
                 clock_ns: Callable[[], int] | None = None) -> None:
        self.link, self.period_s = link, period_s
        self.clock_ns = clock_ns or (lambda: round(link.clock() * 1e9))
        self._samples: deque[tuple[float, float]] = deque(maxlen=window)  # (rtt_s, offset_s)
        self._rtt_s: float | None = None
        self._min_rtt_s: float | None = None
        self._offset_s: float | None = None
        self._task: asyncio.Task | None = None
        #: ts1 of the requests sent and not yet answered (the newest ``window``).
        self._pending: deque[int] = deque(maxlen=window)
        link.subscribe("TIMESYNC", self._on_timesync)

    def start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._requests())

    async def close(self) -> None:
        if self._task is not None:
            self._task.cancel()
            await asyncio.gather(self._task, return_exceptions=True)

    async def _requests(self) -> None:
        while True:
            self.request()
            await self.link.clock.sleep(self.period_s)

    def request(self) -> int:
        """Send one request now; its ts1 [ns], which only an answer may echo."""
        ts1 = self.clock_ns()
        self._pending.append(ts1)
        self.link.send(self.link.mav.timesync_encode(0, ts1))
        return ts1

    def _on_timesync(self, msg: Any) -> str | None:
        now = self.clock_ns()
        if msg.tc1 == 0:  # the vehicle asks: answer with our time
            self.link.send(self.link.mav.timesync_encode(now, msg.ts1))
            return None
        if msg.ts1 not in self._pending:
            return "unmatched"  # not an answer to a request of ours (or one answered already)
        self._pending.remove(msg.ts1)
        rtt = now - msg.ts1
        offset = msg.tc1 - 0.5 * (msg.ts1 + now)
        self._samples.append((rtt * 1e-9, offset * 1e-9))
        self._rtt_s = statistics.median(r for r, _ in self._samples)
        self._min_rtt_s, self._offset_s = min(self._samples)
        return None

    @property
    def synced(self) -> bool:
        return len(self._samples) > 0

    @property
    def exchanges(self) -> int:
        """The round trips the estimates are taken from (the newest ``window``)."""
        return len(self._samples)

    @property
    def rtt_s(self) -> float | None:
        """The median round-trip time [s] of the recent exchanges."""
        return self._rtt_s

    @property
    def one_way_s(self) -> float | None:
        """Half the least-delayed recent round trip [s]: the link's latency without queueing
        (a relay such as MAVProxy can hold some messages for hundreds of milliseconds)."""
        return None if self._min_rtt_s is None else 0.5 * self._min_rtt_s

    @property
    def offset_s(self) -> float | None:
        """Vehicle clock minus local clock [s], from the least-delayed recent exchange."""
        return self._offset_s

    def vehicle_to_local(self, t_vehicle_s: float) -> float | None:
        """A vehicle time [s] on the local clock (the link's), or None before sync."""
        off = self.offset_s
        return None if off is None else t_vehicle_s - off
