"""The ground station's clock: what its flight runtime reads time from and waits on.

``clock()`` is now [s]; ``await clock.sleep(dt)`` waits ``dt`` seconds of that time. Both go
through the running asyncio loop, whose ``time()`` is the clock: in a real flight the host's
monotonic clock (asyncio's own), in simulated time the vehicle's time, advanced by the vehicle
over the lockstep channel (:class:`~gcs_hybrid.clock.station_loop.StationLoop`). So a
timeout (``asyncio.timeout``, ``wait_for``) waits in the same time as the clock reads, and the
same flight code runs on either.

``unix(t)`` is the Unix time [s] of clock time ``t``, for log stamps and signed frames: the
host's in a real flight, a fixed epoch plus the vehicle's time in simulated time (the same every
run, so a simulated run's logs are the same every run).

``arrivals()`` puts the kernel's arrival stamps of the datagrams read now on this clock
(:mod:`gcs_hybrid.clock.arrival`): the host's real time less its offset from the monotonic
clock in a real flight, now in simulated time (where a datagram arrives when the lockstep has it
read).

``await clock.offload(fn, *args)`` runs a CPU-heavy computation without holding up the loop's
other work on the wall clock (in a worker thread), at once in simulated time (where computing
takes no time, and a thread's finishing moment would make runs differ).

A flight's inputs and outputs are counted for the lockstep (``watch_input``, ``watch_output``:
bytes read or written so far on a named channel, and where an input is read from); on the wall
clock these do nothing.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Protocol, TypeVar

from gcs_hybrid.clock import wall
from gcs_hybrid.clock.arrival import Arrivals

_T = TypeVar("_T")

#: The Unix time of simulated time 0 [s]: 2026-01-01T00:00:00Z (any fixed value would do).
SIM_EPOCH_UNIX_S = 1767225600.0


class ChannelWatch(Protocol):
    """Where a simulated clock's loop counts what its flight reads and writes."""

    def watch_input(self, name: str, count: Callable[[], int], fd: int,
                    datagram: bool) -> None: ...

    def watch_output(self, name: str, count: Callable[[], int]) -> None: ...


class Clock:
    """Now [s] (``clock()``), waits in that time, Unix stamps and arrival times; see the module.

    ``realtime_offset()``: the host's real time minus ``now()`` [s], read afresh (the wall
    clock's; None in simulated time, or where no kernel stamp can be put on ``now``'s time)."""

    def __init__(self, now: Callable[[], float], unix_offset_s: float,
                 channels: ChannelWatch | None = None,
                 realtime_offset: Callable[[], float] | None = None) -> None:
        self.now = now
        self._unix_offset_s = unix_offset_s
        self._channels = channels
        self._realtime_offset = realtime_offset

    @property
    def simulated(self) -> bool:
        """Whether this is the vehicle's simulated time (else the host's monotonic clock)."""
        return self._channels is not None

    def __call__(self) -> float:
        return self.now()

    def unix(self, t: float | None = None) -> float:
        """The Unix time [s] of clock time ``t`` (now if None)."""
        return self._unix_offset_s + (self.now() if t is None else t)

    async def sleep(self, seconds: float) -> None:
        """Wait ``seconds`` [s] of this clock (the running loop's time is this clock's)."""
        await asyncio.sleep(seconds)

    def arrivals(self) -> Arrivals:
        """How the datagrams read now are timed (their kernel stamps on this clock)."""
        offset = None if self._realtime_offset is None else self._realtime_offset()
        return Arrivals(self.now(), offset)

    async def offload(self, fn: Callable[..., _T], *args: object) -> _T:
        """``fn(*args)``, a CPU-heavy computation on data nothing else changes meanwhile: in a
        worker thread on the wall clock (the loop runs on, taking the interpreter back at its
        switch interval, 5 ms), at once in simulated time."""
        if self.simulated:
            return fn(*args)
        return await asyncio.to_thread(fn, *args)

    def watch_input(self, name: str, count: Callable[[], int], fd: int, datagram: bool) -> None:
        """``count()``: the bytes read so far on channel ``name``, from the file descriptor
        ``fd`` (a UDP socket if ``datagram``, else a byte stream) (lockstep; else nothing)."""
        if self._channels is not None:
            self._channels.watch_input(name, count, fd, datagram)

    def watch_output(self, name: str, count: Callable[[], int]) -> None:
        """``count()``: the bytes written so far on channel ``name`` (lockstep; else nothing)."""
        if self._channels is not None:
            self._channels.watch_output(name, count)


def arrivals(clock: Callable[[], float]) -> Arrivals:
    """How input read now is timed on ``clock``: a flight's :class:`Clock` puts arrival stamps
    on its time (:meth:`Clock.arrivals`); a bare callable cannot, and its input arrives when it
    is read."""
    return clock.arrivals() if isinstance(clock, Clock) else Arrivals(clock())


def wall_clock() -> Clock:
    """The host's monotonic clock (asyncio's default loop time), for real flights."""
    return Clock(wall.monotonic, wall.realtime_minus_monotonic(),
                 realtime_offset=wall.realtime_minus_monotonic)


def sim_clock(now: Callable[[], float], channels: ChannelWatch) -> Clock:
    """The vehicle's simulated time ``now()`` (a :class:`StationLoop`'s ``time``), its Unix
    time from :data:`SIM_EPOCH_UNIX_S`, its channels counted on ``channels``."""
    return Clock(now, SIM_EPOCH_UNIX_S, channels)
