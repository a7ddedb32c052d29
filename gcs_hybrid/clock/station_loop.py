"""The ground station's asyncio event loop in simulated time: the station inside the lockstep.

:class:`StationLoop` is asyncio's selector loop with two changes: its ``time()`` is the
vehicle's time, and when it has nothing left to do (asyncio asks its selector to wait) it does
not sleep: it tells the vehicle when it next has something to do (DONE) and waits for the
vehicle's next TICK, which sets its time (:mod:`gcs_hybrid.clock.wire`). Every timer, timeout
and sleep of the flight runtime is then in vehicle time, because asyncio's are.

While waiting for a TICK the loop watches only the lockstep connection and its own wake-up pipe
(a signal, the operator's Ctrl-C, is handled at once): the datagrams the vehicle sends for its
next time wait in the kernel until that TICK, and are then read in the order they arrived.
A TICK names how many bytes the vehicle wrote on each channel. Before the loop acts on any of
them (or runs a timer due at ``t``) it waits until they are all in the kernel
(:mod:`gcs_hybrid.clock.queued`: loopback datagrams are not delivered the instant they are sent,
nor two sockets' in the order sent); it then hands the channels' sockets to asyncio in the order
the channels were watched, and counts itself done only once it has read them all. So nothing the
vehicle sent at ``t`` is left unread at ``t``, and the same input is read in the same order every
run.

A vehicle that closes the channel (its process ended: it exits by itself once landed after its
own failsafe, or it was killed) leaves the station free-running: its time jumps from timer to
timer, as the vehicle's does when its station is gone, so the flight's own failsafes (the vehicle
silent) end it, the same every run (:attr:`StationLoop.ended` says when and why).
A wall-clock watchdog (``watchdog_s``) only detects a deadlock: a vehicle that neither ticks nor
closes the channel for that long. It, and a channel that breaks, end the lockstep loudly
(:attr:`StationLoop.failure`, a line on stderr); the station then free-runs likewise, its logs
are written, and its caller reports the failure.
"""

from __future__ import annotations

import asyncio
import selectors
import socket
import sys
from collections.abc import Callable
from dataclasses import dataclass, field

from gcs_hybrid.clock import wall
from gcs_hybrid.clock.queued import datagram_bytes, stream_bytes
from gcs_hybrid.clock.wire import (
    DONE,
    NEVER,
    TICK,
    Hello,
    LockstepError,
    PeerGoneError,
    Step,
    Wire,
)

#: The longest wall-clock wait for the vehicle before the lockstep is declared dead [s]: a busy
#: 2-core machine stalls a process for a second or two, never for this long.
WATCHDOG_S = 60.0
#: The wait between two looks at the kernel's queues for the bytes of a TICK [s, wall].
_ARRIVAL_POLL_S = 20e-6


@dataclass
class _Counted:
    """A channel watched from some moment on: its counter and both sides' counts then, and
    (an input's) the descriptor it is read from."""

    count: Callable[[], int]
    own_at_start: int
    peer_at_start: int
    fd: int = -1
    datagram: bool = False
    sock: socket.socket | None = field(default=None, repr=False)

    def since_start(self) -> int:
        return self.count() - self.own_at_start

    def missing(self, expected: int) -> int:
        """Bytes of ``expected`` (the peer's count) not read yet."""
        return expected - self.peer_at_start - self.since_start()

    def waiting(self, at_least: int) -> int:
        """Bytes waiting in the kernel (counted up to ``at_least``)."""
        if not self.datagram:
            return stream_bytes(self.fd)
        if self.sock is None:  # a duplicate of the descriptor, for the peeks
            self.sock = socket.fromfd(self.fd, socket.AF_INET, socket.SOCK_DGRAM)
        return datagram_bytes(self.sock, at_least)


class _Sync:
    """The station's end of the lockstep connection: the time, the counts, the waits."""

    def __init__(self, wire: Wire, hello: Hello, wakeup_fd: int, watchdog_s: float) -> None:
        self.wire, self.hello, self.wakeup_fd = wire, hello, wakeup_fd
        self.watchdog_s = watchdog_s
        self.t = 0.0
        self.ticks = 0
        #: Bytes the vehicle said it wrote on each of its ``out`` channels, by the last TICK.
        self.expected = dict.fromkeys(hello.out, 0)
        self.inputs: dict[str, _Counted] = {}
        self.outputs: dict[str, _Counted] = {}
        #: The order input descriptors are handed to asyncio in: the order they were watched.
        self.rank: dict[int, int] = {}
        #: Whether the DONE for the present time went out (the first TICK is awaited first).
        self.done_sent = True
        self._wire_fd = wire.fileno()
        self._waited = [self._wire_fd, wakeup_fd]  #: what a wait for a TICK watches

    def watch_input(self, name: str, count: Callable[[], int], fd: int, datagram: bool) -> None:
        old = self.inputs.pop(name, None)
        if old is not None and old.sock is not None:
            old.sock.close()
        self.inputs[name] = _Counted(count, count(), self.expected.get(name, 0), fd, datagram)
        self.rank = {ch.fd: i for i, ch in enumerate(self.inputs.values())}

    def watch_output(self, name: str, count: Callable[[], int]) -> None:
        previous = self.outputs.get(name)
        reported = 0 if previous is None else previous.peer_at_start + previous.since_start()
        self.outputs[name] = _Counted(count, count(), reported)

    def close(self) -> None:
        self.wire.close()
        for ch in self.inputs.values():
            if ch.sock is not None:
                ch.sock.close()

    def inputs_complete(self) -> bool:
        """Whether every byte the last TICK named has been read."""
        return all(ch.missing(self.expected[name]) <= 0 for name, ch in self.inputs.items()
                   if name in self.expected)

    def inputs_arrived(self) -> bool:
        """Whether every byte the last TICK named is read or waiting in the kernel."""
        for name, ch in self.inputs.items():
            missing = ch.missing(self.expected.get(name, 0))
            if missing > 0 and ch.waiting(missing) < missing:
                return False
        return True

    def await_arrival(self) -> None:
        """Block until :meth:`inputs_arrived` (LockstepError after the watchdog)."""
        if self.inputs_arrived():  # mostly: loopback delivers before the TICK is read
            return
        watch = wall.Stopwatch()
        while not self.inputs_arrived():
            if watch.elapsed() >= self.watchdog_s:
                raise LockstepError(f"lockstep: at t = {self.t:.6f} s the vehicle's bytes did "
                                    f"not arrive within {self.watchdog_s:g} s")
            wall.blocking_sleep(_ARRIVAL_POLL_S)

    def in_order(self, events: list) -> list:
        """``events`` with the watched inputs first, in the order they were watched."""
        if len(events) < 2:
            return events
        last = len(self.rank)
        return sorted(events, key=lambda ev: self.rank.get(ev[0].fd, last))

    def output_counts(self) -> tuple[int, ...]:
        out = []
        for name in self.hello.in_:
            ch = self.outputs.get(name)
            out.append(0 if ch is None else ch.peer_at_start + ch.since_start())
        return tuple(out)

    def select(self, inner: selectors.BaseSelector, timeout: float | None) -> list:
        """asyncio's wait: at once with ``timeout`` 0; else the lockstep's (module doc)."""
        if timeout == 0:
            return self.in_order(inner.select(0))
        if not self.inputs_complete():  # all in the kernel (await_arrival): read on
            return self.in_order(inner.select(self.watchdog_s))
        if not self.done_sent:
            wake = NEVER if timeout is None else self.t + timeout
            self.wire.send(Step(DONE, wake, self.output_counts()).encode())
            self.done_sent = True
        readable = wall.wait_readable(self._waited, self.watchdog_s)
        if self._wire_fd in readable:
            step = self.wire.read_step(TICK, len(self.hello.out))
            self.t = max(self.t, step.t)
            self.expected = dict(zip(self.hello.out, step.counts, strict=True))
            self.done_sent = False
            self.ticks += 1
            self.await_arrival()
            return self.in_order(inner.select(0))
        if readable:  # the loop's own wake-up pipe (a signal): handled at the present time
            return [ev for ev in inner.select(0) if ev[0].fd == self.wakeup_fd]
        raise LockstepError(f"lockstep: no TICK from the vehicle for {self.watchdog_s:g} s of "
                            f"wall time at t = {self.t:.6f} s (a deadlock)")


class _LockstepSelector(selectors.BaseSelector):
    """asyncio's selector, waiting through :class:`_Sync` once attached."""

    def __init__(self) -> None:
        self._inner = selectors.DefaultSelector()
        self.sync: _Sync | None = None
        #: Why the lockstep broke (a deadlock, a broken channel), else None.
        self.failure: str | None = None
        #: (time [s], why) the lockstep ended before the loop did, else None.
        self.ended: tuple[float, str] | None = None
        self._t = 0.0  #: the time once free-running
        self._ticks_before = 0  #: the TICKs of an ended lockstep

    @property
    def ticks(self) -> int:
        return self._ticks_before + (0 if self.sync is None else self.sync.ticks)

    def now(self) -> float:
        if self.sync is not None:
            return self.sync.t
        return self._t

    def end(self, reason: str, failed: bool) -> None:
        """End the lockstep: from now on the time jumps from timer to timer (free-running)."""
        self._t = self.now()
        self.ended = (self._t, reason)
        if failed:
            self.failure = reason
            print(f"gcs-hybrid: {reason}; the station free-runs to the end of its flight",
                  file=sys.stderr, flush=True)
        if self.sync is not None:
            self._ticks_before += self.sync.ticks
            self.sync.close()
        self.sync = None

    def register(self, fileobj, events, data=None):  # type: ignore[no-untyped-def]
        return self._inner.register(fileobj, events, data)

    def unregister(self, fileobj):  # type: ignore[no-untyped-def]
        return self._inner.unregister(fileobj)

    def modify(self, fileobj, events, data=None):  # type: ignore[no-untyped-def]
        return self._inner.modify(fileobj, events, data)

    def get_map(self):  # type: ignore[no-untyped-def]
        return self._inner.get_map()

    def select(self, timeout: float | None = None) -> list:
        if self.sync is not None:
            try:
                return self.sync.select(self._inner, timeout)
            except PeerGoneError as exc:
                self.end(str(exc), failed=False)
            except LockstepError as exc:
                self.end(str(exc), failed=True)
            return self._inner.select(0)
        if self.ended is None and timeout != 0:
            raise LockstepError("lockstep: the station waited before the vehicle connected")
        events = self._inner.select(0)
        if events or timeout == 0:
            return events
        if timeout is None:  # nothing to wait for but input: wait for it on the wall clock
            return self._inner.select(None)
        self._t += timeout
        return []

    def close(self) -> None:
        if self.sync is not None:
            self.sync.close()
        self._inner.close()


class StationLoop(asyncio.SelectorEventLoop):
    """asyncio's loop on the vehicle's time (module doc). :meth:`attach` the lockstep
    connection before anything waits; until then the time is 0."""

    def __init__(self) -> None:
        self._lockstep = _LockstepSelector()
        super().__init__(self._lockstep)
        self._pending_inputs: list[tuple[str, Callable[[], int], int, bool]] = []
        self._pending_outputs: list[tuple[str, Callable[[], int]]] = []

    def time(self) -> float:
        sync = self._lockstep.sync  # asyncio asks several times a wake-up: one call
        return self._lockstep.now() if sync is None else sync.t

    def attach(self, wire: Wire, hello: Hello, watchdog_s: float = WATCHDOG_S) -> None:
        """From now on the vehicle behind ``wire`` (its HELLO read) sets the time."""
        sync = _Sync(wire, hello, self._ssock.fileno(), watchdog_s)  # asyncio's wake-up pipe
        for name, count, fd, datagram in self._pending_inputs:
            sync.watch_input(name, count, fd, datagram)
        for name, count in self._pending_outputs:
            sync.watch_output(name, count)
        self._lockstep.sync = sync

    @property
    def failure(self) -> str | None:
        """Why the lockstep broke before the loop ended (None: it did not)."""
        return self._lockstep.failure

    @property
    def ended(self) -> tuple[float, str] | None:
        """(time [s], why) the lockstep ended before the loop did (None: it did not)."""
        return self._lockstep.ended

    @property
    def ticks(self) -> int:
        """The vehicle's TICKs handled so far."""
        return self._lockstep.ticks

    def watch_input(self, name: str, count: Callable[[], int], fd: int, datagram: bool) -> None:
        if self._lockstep.sync is None:
            self._pending_inputs.append((name, count, fd, datagram))
        else:
            self._lockstep.sync.watch_input(name, count, fd, datagram)

    def watch_output(self, name: str, count: Callable[[], int]) -> None:
        if self._lockstep.sync is None:
            self._pending_outputs.append((name, count))
        else:
            self._lockstep.sync.watch_output(name, count)
