"""Fixed-rate real time: steps on monotonic deadlines t0 + k / rate (never from accumulated
sleeps, so no drift), waiting for input between them.

:class:`DeadlineStats` is pure (times passed in). :class:`RealtimeLoop` owns the waiting: it
reads the host's monotonic clock (:mod:`gcs_hybrid.clock.wall`, or the clock given) and blocks
in ``select`` on the input sockets until the next deadline. A step that starts more than one
period after its deadline (after the next step's deadline) is a deadline miss; late steps are
run, not skipped, so the physics stays on its grid. (Simulated time:
:class:`sitl_plant.lockstep.LockstepLoop`, with the same interface.)
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from gcs_hybrid.clock import wall


@dataclass
class DeadlineStats:
    """Lateness of steps: start time minus deadline [s]."""

    period_s: float
    steps: int = 0
    misses: int = 0
    worst_lateness_s: float = 0.0
    total_lateness_s: float = 0.0

    def record(self, lateness_s: float) -> None:
        self.steps += 1
        self.total_lateness_s += lateness_s
        self.worst_lateness_s = max(self.worst_lateness_s, lateness_s)
        if lateness_s > self.period_s:
            self.misses += 1

    @property
    def mean_lateness_s(self) -> float:
        return self.total_lateness_s / self.steps if self.steps else 0.0

    def as_dict(self) -> dict[str, float]:
        return {"steps": self.steps, "deadline_misses": self.misses,
                "worst_lateness_ms": round(self.worst_lateness_s * 1e3, 3),
                "mean_lateness_ms": round(self.mean_lateness_s * 1e3, 4)}


class RealtimeLoop:
    """Calls ``step(k)`` at deadlines ``t0 + k period`` (k = 1, 2, ...) and ``on_input()``
    whenever one of ``inputs`` (objects with ``fileno()``) is readable, until ``stop()``.

    ``load``: the fraction of wall time spent outside ``select`` (stepping and handling input).
    """

    def __init__(self, rate_hz: float, clock: Callable[[], float] = wall.monotonic) -> None:
        self.period_s = 1.0 / rate_hz
        self.clock = clock
        self.t0 = clock()
        self.stats = DeadlineStats(self.period_s)
        self._next = 1
        self._busy_s = 0.0

    def now(self) -> float:
        """Seconds since the loop started (the vehicle clock)."""
        return self.clock() - self.t0

    def host_now(self) -> float:
        """The clock the vehicle's transports stamp arrivals with (the host's)."""
        return self.clock()

    def to_vehicle(self, host_s: float) -> float:
        """A host-clock stamp on the vehicle clock [s]."""
        return host_s - self.t0

    @property
    def load(self) -> float:
        elapsed = self.now()
        return self._busy_s / elapsed if elapsed > 0 else 0.0

    def start(self) -> None:
        """Make now time 0 of the vehicle clock (the first deadline is one period later)."""
        self.t0 = self.clock()
        self._next = 1
        self._busy_s = 0.0

    def run(self, step: Callable[[int], None], on_input: Callable[[], None],
            inputs: Sequence[object], stop: Callable[[], bool]) -> None:
        """Step from the current deadline on (call :meth:`start` first to begin at time 0)."""
        clock, period, t0 = self.clock, self.period_s, self.t0
        while not stop():
            now = clock()
            deadline = t0 + self._next * period
            if now >= deadline:
                self.stats.record(now - deadline)
                step(self._next)
                self._next += 1
                self._busy_s += clock() - now
                continue
            readable = wall.wait_readable(inputs, deadline - now)
            if readable:
                start = clock()
                on_input()
                self._busy_s += clock() - start
