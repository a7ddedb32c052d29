"""What the link accepts: decoded by its frame reader (only the target system's), written to the
tlog, handed to the plugins (telemetry, commands, time sync, offboard) that subscribed by message
type, and counted.
"""

from __future__ import annotations

import asyncio
import collections
from collections.abc import Callable
from typing import Any

from gcs_hybrid.mavlink.frames import FrameReader, Received
from gcs_hybrid.mavlink.stats import LinkStats
from gcs_hybrid.runlog.tlog import TlogWriter

#: handler(msg) -> None if taken (or of no concern to it), else why it refused the message (a
#: reason counted in ``LinkStats.rejected``: a well-formed frame whose content is not credible).
Handler = Callable[[Any], str | None]


class Inbox:
    """The messages accepted from the target system and their subscribers."""

    def __init__(self, reader: FrameReader, stats: LinkStats, tlog: TlogWriter | None,
                 clock: Callable[[], float], wall_clock: Callable[[], float]) -> None:
        self.reader, self.stats, self.tlog = reader, stats, tlog
        self.clock, self.wall_clock = clock, wall_clock
        self.last_heard: float | None = None  #: clock time of the last message from the target
        self._handlers: dict[str, list[Handler]] = collections.defaultdict(list)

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

    def decode(self, data: bytes, datagram: bool, max_frames: int) -> Received:
        """What ``data`` (one datagram, or what a stream had waiting) gave, reading at most
        ``max_frames`` frames of it (the rest skipped, ``frame_cap``)."""
        return self.reader.feed(data, datagram=datagram, wall_s=self.wall_clock(),
                                max_frames=max_frames)

    def deliver(self, messages: list[Any]) -> None:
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
