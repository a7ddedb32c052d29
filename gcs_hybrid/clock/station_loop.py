"""The ground station's asyncio event loop in simulated time: the station inside the lockstep.

:class:`StationLoop` is asyncio's selector loop with two changes: its ``time()`` is the
vehicle's time, and when it has nothing left to do (asyncio asks its selector to wait) it does
not sleep: it tells the vehicle when it next has something to do (DONE) and waits for the
vehicle's next TICK, which sets its time (:mod:`gcs_hybrid.clock.wire`). Every timer, timeout
and sleep of the flight runtime is then in vehicle time, because asyncio's are.

While waiting for a TICK the loop watches only the lockstep connection and its own wake-up pipe
(a signal, the operator's Ctrl-C, is handled at once): the datagrams the vehicle sends for its
next time wait in the kernel until that TICK, and are then read in the order they arrived.
A TICK names how many bytes the vehicle wrote on each channel; the loop reads them all before it
counts itself done, so nothing the vehicle sent at ``t`` is left unread at ``t``.

A wall-clock watchdog (``watchdog_s``) only detects a deadlock: a vehicle that neither ticks nor
closes the channel for that long. It and a vehicle that closes the channel end the lockstep
loudly (:attr:`StationLoop.failure`, a line on stderr): from then on the loop's time runs on at
the wall clock's rate from where it stood, so the flight's own failsafes (the vehicle silent) end
it and its logs are written; its caller then reports the failure.
"""

from __future__ import annotations

import asyncio
import selectors
import sys
from collections.abc import Callable
from dataclasses import dataclass

from gcs_hybrid.clock import wall
from gcs_hybrid.clock.wire import DONE, NEVER, TICK, Hello, LockstepError, Step, Wire

#: The longest wall-clock wait for the vehicle before the lockstep is declared dead [s]: a busy
#: 2-core machine stalls a process for a second or two, never for this long.
WATCHDOG_S = 60.0


@dataclass
class _Counted:
    """A channel watched from some moment on: its counter and both sides' counts then."""

    count: Callable[[], int]
    own_at_start: int
    peer_at_start: int

    def since_start(self) -> int:
        return self.count() - self.own_at_start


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
        self.done_sent = False

    def watch_input(self, name: str, count: Callable[[], int]) -> None:
        self.inputs[name] = _Counted(count, count(), self.expected.get(name, 0))

    def watch_output(self, name: str, count: Callable[[], int]) -> None:
        previous = self.outputs.get(name)
        reported = 0 if previous is None else previous.peer_at_start + previous.since_start()
        self.outputs[name] = _Counted(count, count(), reported)

    def inputs_complete(self) -> bool:
        for name, ch in self.inputs.items():
            if name in self.expected and ch.since_start() < self.expected[name] - ch.peer_at_start:
                return False
        return True

    def output_counts(self) -> tuple[int, ...]:
        out = []
        for name in self.hello.in_:
            ch = self.outputs.get(name)
            out.append(0 if ch is None else ch.peer_at_start + ch.since_start())
        return tuple(out)

    def select(self, inner: selectors.BaseSelector, timeout: float | None) -> list:
        """asyncio's wait: at once with ``timeout`` 0; else the lockstep's (module doc)."""
        if timeout == 0:
            return inner.select(0)
        watch = wall.Stopwatch()
        while not self.inputs_complete():
            events = inner.select(self.watchdog_s)
            if events:
                return events
            if watch.elapsed() >= self.watchdog_s:
                raise LockstepError(f"lockstep: at t = {self.t:.6f} s the vehicle's bytes did "
                                    f"not arrive within {self.watchdog_s:g} s")
        if not self.done_sent:
            wake = NEVER if timeout is None else self.t + timeout
            self.wire.send(Step(DONE, wake, self.output_counts()).encode())
            self.done_sent = True
        readable = wall.wait_readable([self.wire, self.wakeup_fd], self.watchdog_s)
        if self.wire in readable:
            step = self.wire.read_step(TICK, len(self.hello.out))
            self.t = max(self.t, step.t)
            self.expected = dict(zip(self.hello.out, step.counts, strict=True))
            self.done_sent = False
            self.ticks += 1
            return inner.select(0)
        if readable:  # the loop's own wake-up pipe (a signal): handled at the present time
            return [ev for ev in inner.select(0) if ev[0].fd == self.wakeup_fd]
        raise LockstepError(f"lockstep: no TICK from the vehicle for {self.watchdog_s:g} s of "
                            f"wall time at t = {self.t:.6f} s (a deadlock)")


class _LockstepSelector(selectors.BaseSelector):
    """asyncio's selector, waiting through :class:`_Sync` once attached."""

    def __init__(self) -> None:
        self._inner = selectors.DefaultSelector()
        self.sync: _Sync | None = None
        self.failure: str | None = None
        self._t_failed = 0.0
        self._since_failure: wall.Stopwatch | None = None

    def now(self) -> float:
        if self._since_failure is not None:
            return self._t_failed + self._since_failure.elapsed()
        return 0.0 if self.sync is None else self.sync.t

    def fail(self, reason: str) -> None:
        """End the lockstep: time runs on at the wall clock's rate from now."""
        self._t_failed = self.now()
        self.failure = reason
        self._since_failure = wall.Stopwatch()
        if self.sync is not None:
            self.sync.wire.close()
        self.sync = None
        print(f"gcs-hybrid: {reason}; the flight goes on at the wall clock's rate",
              file=sys.stderr, flush=True)

    def register(self, fileobj, events, data=None):  # type: ignore[no-untyped-def]
        return self._inner.register(fileobj, events, data)

    def unregister(self, fileobj):  # type: ignore[no-untyped-def]
        return self._inner.unregister(fileobj)

    def modify(self, fileobj, events, data=None):  # type: ignore[no-untyped-def]
        return self._inner.modify(fileobj, events, data)

    def get_map(self):  # type: ignore[no-untyped-def]
        return self._inner.get_map()

    def select(self, timeout: float | None = None) -> list:
        if self.sync is None:
            if self._since_failure is None and timeout != 0:
                raise LockstepError("lockstep: the station waited before the vehicle connected")
            return self._inner.select(timeout)
        try:
            return self.sync.select(self._inner, timeout)
        except LockstepError as exc:
            self.fail(str(exc))
            return self._inner.select(0)

    def close(self) -> None:
        if self.sync is not None:
            self.sync.wire.close()
        self._inner.close()


class StationLoop(asyncio.SelectorEventLoop):
    """asyncio's loop on the vehicle's time (module doc). :meth:`attach` the lockstep
    connection before anything waits; until then the time is 0."""

    def __init__(self) -> None:
        self._lockstep = _LockstepSelector()
        super().__init__(self._lockstep)
        self._pending_inputs: list[tuple[str, Callable[[], int]]] = []
        self._pending_outputs: list[tuple[str, Callable[[], int]]] = []

    def time(self) -> float:
        return self._lockstep.now()

    def attach(self, wire: Wire, hello: Hello, watchdog_s: float = WATCHDOG_S) -> None:
        """From now on the vehicle behind ``wire`` (its HELLO read) sets the time."""
        sync = _Sync(wire, hello, self._ssock.fileno(), watchdog_s)  # asyncio's wake-up pipe
        for name, count in self._pending_inputs:
            sync.watch_input(name, count)
        for name, count in self._pending_outputs:
            sync.watch_output(name, count)
        self._lockstep.sync = sync

    @property
    def failure(self) -> str | None:
        """Why the lockstep ended before the flight did (None: it did not)."""
        return self._lockstep.failure

    @property
    def ticks(self) -> int:
        """The vehicle's TICKs handled so far."""
        sync = self._lockstep.sync
        return 0 if sync is None else sync.ticks

    def watch_input(self, name: str, count: Callable[[], int]) -> None:
        if self._lockstep.sync is None:
            self._pending_inputs.append((name, count))
        else:
            self._lockstep.sync.watch_input(name, count)

    def watch_output(self, name: str, count: Callable[[], int]) -> None:
        if self._lockstep.sync is None:
            self._pending_outputs.append((name, count))
        else:
            self._lockstep.sync.watch_output(name, count)
