"""A check's verdict and its row: the measured value, the limit, and a one-line hint for a NO-GO;
the table of all rows (pure formatting)."""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any


class Verdict(enum.Enum):
    GO = "GO"
    NO_GO = "NO-GO"


@dataclass(frozen=True)
class CheckResult:
    """One row: the check's ``name``, its verdict, what was measured and the limit (one line
    each), and for a NO-GO a hint naming what to look at (a config key)."""

    name: str
    verdict: Verdict
    measured: str
    limit: str
    hint: str = ""

    @property
    def go(self) -> bool:
        return self.verdict is Verdict.GO

    def to_dict(self) -> dict[str, Any]:
        """The row for the run log (events.jsonl, summary.json)."""
        return {**asdict(self), "verdict": self.verdict.value}


def judge(ok: bool) -> Verdict:
    return Verdict.GO if ok else Verdict.NO_GO


def no_go(results: Sequence[CheckResult]) -> list[str]:
    """The names of the NO-GO rows, in order."""
    return [r.name for r in results if not r.go]


def table(results: Sequence[CheckResult]) -> str:
    """The GO / NO-GO table: a row per check, then the overall verdict and each NO-GO's hint."""
    width = max(len(r.name) for r in results)
    meas = max(len(r.measured) for r in results)
    lines = [f"{'check':<{width}}  {'verdict':<7}  {'measured':<{meas}}  limit"]
    lines += [f"{r.name:<{width}}  {r.verdict.value:<7}  {r.measured:<{meas}}  {r.limit}"
              for r in results]
    failed = no_go(results)
    if not failed:
        lines.append(f"GO: all {len(results)} checks")
        return "\n".join(lines)
    lines.append(f"NO-GO: {', '.join(failed)}")
    lines += [f"  {r.name}: {r.hint}" for r in results if not r.go and r.hint]
    return "\n".join(lines)
