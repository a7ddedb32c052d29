"""The SITL vehicle in simulated time: the physics steps as fast as the ground station answers,
the vehicle owning the clock (:mod:`gcs_hybrid.clock.wire`).

The vehicle steps on its grid ``k / rate`` as the real-time loop does. After a step in which it
wrote anything to the ground station (a mocap frame, telemetry, a reply), and whenever the
station's next wake-up comes before the next step, it sends a TICK with its time and its byte
counts and waits for the station's DONE; then it reads the bytes the station wrote meanwhile
(the DONE names how many) and acts on them at that time, as the real-time loop does between
steps. A reply written then is ticked at the same time, until the two are quiet.

A wake-up within round-off of a step's time (the station's periodic timers are sums of periods:
8.2 s + 0.2 s is 1 ulp short of the step at 8.4 s) counts as at that step, as
:func:`~sitl_plant.idle_steps.step_at_or_before` counts it: the step runs first and one TICK
at its time carries both, instead of a TICK 1e-15 s before the step and another after it. The
station's timer then runs in the wake-up that reads the step's bytes, at the step's time
instead of an ulp before it, and what it sends is handled after the step, as what the station
sends in answer to the step's bytes always is (before, it was handled an ulp before the step):
every message is received at the same vehicle time to the ulp, only the order within that
instant changes. The paper's flight: 369 TICKs fewer, its control.csv, events.jsonl and
state.csv the same, value for value.

So the station's setpoint for a mocap frame captured at ``t`` reaches the vehicle at the step
after the frame's release, whatever the host's load, and every fault the vehicle injects (loss,
latency, outages, a mocap dropout) is the same every run.

A station that closes the channel (it is gone: killed, or its flight is over) leaves the vehicle
free-running in simulated time, as fast as it can, so its own failsafes (offboard loss, data-link
loss) land it as they would a real one. A station that neither answers nor closes the channel
for ``watchdog_s`` of wall time is a deadlock: the vehicle says so on stdout and free-runs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from gcs_hybrid.clock import wall
from gcs_hybrid.clock.station_loop import WATCHDOG_S
from gcs_hybrid.clock.wire import DONE, NEVER, TICK, Hello, LockstepError, PeerGoneError, Step, Wire
from sitl_plant.idle_steps import first_step_at_or_after, step_at_or_before

#: How often a wait for the station looks at ``stop()`` [s, wall] (a signal's flag).
_STOP_POLL_S = 0.05


@dataclass
class LockstepStats:
    """What the lockstep did: TICKs sent, steps, vehicle and wall time [s], why it ended."""

    ticks: int = 0
    steps: int = 0
    passed: int = 0  #: steps passed without running them (:mod:`sitl_plant.idle_steps`)
    vehicle_s: float = 0.0
    wall_s: float = 0.0
    ended: str | None = None
    failed: bool = False  #: ended by a deadlock or a broken channel, not by the station leaving

    def as_dict(self) -> dict[str, object]:
        factor = self.vehicle_s / self.wall_s if self.wall_s > 0 else None
        return {"mode": "lockstep", "ticks": self.ticks, "steps": self.steps,
                "steps_passed": self.passed,
                "vehicle_s": round(self.vehicle_s, 6), "wall_s": round(self.wall_s, 3),
                "realtime_factor": None if factor is None else round(factor, 2),
                "ended": self.ended, "failed": self.failed}


@dataclass(frozen=True)
class Channels:
    """Byte counters of the vehicle's channels to and from the station, by name: ``out``
    (written to it: ``link``, ``mocap``), ``in_`` (read from it: ``link``)."""

    out: dict[str, Callable[[], int]]
    in_: dict[str, Callable[[], int]]

    def hello(self) -> Hello:
        return Hello(tuple(self.out), tuple(self.in_))

    def written(self) -> tuple[int, ...]:
        return tuple(count() for count in self.out.values())

    def total_written(self) -> int:
        """All the bytes written to the station (a cheap test for "anything new")."""
        return sum(count() for count in self.out.values())

    def read(self) -> tuple[int, ...]:
        return tuple(count() for count in self.in_.values())


class _StoppedError(Exception):
    """``stop()`` became true while waiting for the station."""


class LockstepLoop:
    """Calls ``step(k)`` for k = 1, 2, ... at vehicle times ``k / rate_hz`` and ``on_input()``
    (which reads and handles the station's input at :meth:`now`), in lockstep with the station
    at the other end of ``wire`` (module doc), until ``stop()``."""

    def __init__(self, rate_hz: float, wire: Wire, channels: Channels,
                 watchdog_s: float = WATCHDOG_S,
                 first_busy: Callable[[int], int] | None = None) -> None:
        """``first_busy(k)``: the first step >= k that may do anything but note its time (the
        steps before it are passed; None: every step runs)."""
        self.rate_hz = rate_hz
        self.first_busy = first_busy
        self.period_s = 1.0 / rate_hz
        self.wire: Wire | None = wire
        self.channels = channels
        self.watchdog_s = watchdog_s
        self.stats = LockstepStats()
        self._t = 0.0
        self._wake = 0.0  #: the station's next wake-up [s, vehicle time]
        self._written_at_tick = -1  #: total bytes written by the last TICK
        self._watch = wall.Stopwatch()
        wire.send(channels.hello().encode())

    # -- the vehicle clock ------------------------------------------------------------------
    def now(self) -> float:
        """Vehicle time [s]: that of the last step or TICK."""
        return self._t

    def host_now(self) -> float:
        """The time the vehicle's transports stamp with: vehicle time itself."""
        return self._t

    @staticmethod
    def to_vehicle(host_s: float) -> float:
        return host_s

    @property
    def load(self) -> float:
        """Not measured in simulated time (the vehicle waits for the station by design)."""
        return 0.0

    def start(self) -> None:
        self._watch = wall.Stopwatch()

    # -- running ----------------------------------------------------------------------------
    def run(self, step: Callable[[int], None], on_input: Callable[[], None],
            inputs: Sequence[object], stop: Callable[[], bool]) -> None:
        """Step from time 0 (``inputs``, the sockets, are read by ``on_input``)."""
        k, written = 1, self.channels.total_written
        try:
            self._sync(on_input, inputs, stop)
            while not stop():
                if self.first_busy is not None:
                    k = self._pass_idle(k)
                t_step = k / self.rate_hz
                if self.wire is not None and step_at_or_before(self._wake, self.rate_hz) < k:
                    self._t = max(self._t, self._wake)
                    self._sync(on_input, inputs, stop)
                    continue
                self._t = t_step
                step(k)
                k += 1
                self.stats.steps += 1
                if self.wire is not None and (written() != self._written_at_tick
                                              or self._wake <= t_step):
                    self._sync(on_input, inputs, stop)
        except _StoppedError:
            pass
        finally:
            self.stats.vehicle_s = self._t
            self.stats.wall_s = self._watch.elapsed()

    def _pass_idle(self, k: int) -> int:
        """The step to run next from ``k``: the first busy one, or the first at or after the
        station's next wake-up if that comes before."""
        busy = self.first_busy(k)
        if busy > k and self._wake < NEVER:
            busy = max(k, min(busy, first_step_at_or_after(self._wake, self.rate_hz)))
        self.stats.passed += busy - k
        return busy

    def _sync(self, on_input: Callable[[], None], inputs: Sequence[object],
              stop: Callable[[], bool]) -> None:
        """TICK at the present time until the two sides are quiet (module doc)."""
        while self.wire is not None:
            written = self.channels.written()
            try:
                self.wire.send(Step(TICK, self._t, written).encode())
                self.stats.ticks += 1
                self._await_readable([self.wire], stop, "its DONE")
                done = self.wire.read_step(DONE, len(self.channels.in_))
                self._wake = done.t
                while any(r < d for r, d in zip(self.channels.read(), done.counts, strict=True)):
                    self._await_readable(inputs, stop, "the bytes it wrote")
                    on_input()
            except PeerGoneError as exc:
                self._free_run(str(exc))
                return
            except LockstepError as exc:  # a deadlock or a broken channel: loudly, exit 1
                self.stats.failed = True
                self._free_run(str(exc))
                return
            self._written_at_tick = sum(written)
            on_input()
            if self.channels.written() == written:
                return

    def _await_readable(self, inputs: Sequence[object], stop: Callable[[], bool],
                        what: str) -> None:
        watch = wall.Stopwatch()
        while not wall.wait_readable(inputs, _STOP_POLL_S):
            if stop():
                raise _StoppedError
            if watch.elapsed() >= self.watchdog_s:
                raise LockstepError(f"lockstep: the ground station sent no {what} within "
                                    f"{self.watchdog_s:g} s of wall time at t = {self._t:.6f} s "
                                    f"(a deadlock)")

    def _free_run(self, reason: str) -> None:
        """The station is gone: step on without it."""
        if self.wire is not None:
            self.wire.close()
        self.wire = None
        self._wake = NEVER
        self.stats.ended = reason
        print(f"sitl-plant: {reason}; free-running in simulated time", flush=True)
