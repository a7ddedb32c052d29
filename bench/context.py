"""What a section of ``python -m bench`` is given: whether the run is quick, where to say what
it measures now or what it leaves out, and results shared between sections of one run (a
real-time flight is flown once and reported by every section that needs it)."""

from __future__ import annotations

from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import Any, TypeVar

from bench.table import Report

T = TypeVar("T")


@dataclass
class Context:
    """``quick``: the short run (real-time flights of 20 s instead of 60 s, a soak of 3 minutes
    instead of 30, fewer flights where a section says so)."""

    quick: bool
    report: Report
    _memo: dict[tuple[Hashable, ...], Any] = field(default_factory=dict)

    @property
    def seconds(self) -> float:
        """Length of a real-time flight [s]."""
        return 20.0 if self.quick else 60.0

    @property
    def soak_minutes(self) -> float:
        return 3.0 if self.quick else 30.0

    def note(self, text: str) -> None:
        """The progress line: what the current section measures now."""
        self.report.note(f"{self.report.current}: {text}")

    def skip(self, what: str, reason: str) -> None:
        """A part of the current section left out of this run, and why."""
        self.report.skip(self.report.current, what, reason)

    def once(self, fn: Callable[..., T]) -> Callable[..., T]:
        """``fn`` called at most once per arguments in this run (its result kept)."""
        def call(*args: Hashable) -> T:
            key = (fn.__module__, fn.__qualname__, *args)
            if key not in self._memo:
                self._memo[key] = fn(*args)
            return self._memo[key]

        return call
