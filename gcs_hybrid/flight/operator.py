"""The operator's signals: before the takeoff, SIGINT / SIGTERM stops the pre-flight or the
arming (disarming if armed); after it, the first is a controlled landing, the second a disarm at
once."""

from __future__ import annotations

import asyncio
import signal

from gcs_hybrid.flight.context import Context
from gcs_hybrid.flight.course import Course
from gcs_hybrid.flight.ending import OPERATOR, Failsafe
from gcs_hybrid.flight.failsafes import Action
from gcs_hybrid.flight.phases import Phase, Phases
from gcs_hybrid.flight.response import FailsafeResponse

_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class OperatorSignals:
    """SIGINT / SIGTERM on the running loop while installed: ``count`` of them, the first one's
    name (``first``); ``task`` is cancelled by one before the takeoff."""

    def __init__(self, ctx: Context, phases: Phases, course: Course, response: FailsafeResponse,
                 task: asyncio.Task | None) -> None:
        self.ctx, self.phases, self.course, self.response = ctx, phases, course, response
        self.task = task
        self.count = 0
        self.first: str | None = None
        self._disarms: set[asyncio.Task] = set()

    def install(self) -> None:
        loop = asyncio.get_running_loop()
        for sig in _SIGNALS:
            loop.add_signal_handler(sig, self.on_signal, sig)

    def remove(self) -> None:
        loop = asyncio.get_running_loop()
        for sig in _SIGNALS:
            loop.remove_signal_handler(sig)

    def on_signal(self, sig: int) -> None:
        self.count += 1
        name = signal.Signals(sig).name
        if self.course.t_takeoff is None:  # not flying yet: stop, disarm if armed
            self.ctx.event("failsafe", kind="operator", action=Action.ABORT, text=name)
            self.task.cancel()
            return
        action = Action.CONTROLLED_LANDING if self.count == 1 else Action.DISARM_NOW
        self.ctx.event("failsafe", kind=OPERATOR, action=action, text=name)
        self.response.failsafes.append(Failsafe(OPERATOR, action, self.ctx.t()))
        if action is Action.CONTROLLED_LANDING:
            self.ctx.say(f"{name}: landing (again to disarm now)")
            self.first = name
            if self.phases.phase in (Phase.TAKEOFF, Phase.TRACK):
                self.response.land_here()
        else:
            self.ctx.say(f"{name}: disarming now")
            disarm = asyncio.get_running_loop().create_task(self.response.disarm(force=True))
            self._disarms.add(disarm)  # held until done: the loop keeps only weak references
            disarm.add_done_callback(self._disarms.discard)
