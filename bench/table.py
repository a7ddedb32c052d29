"""Benchmark rows (name, value, unit[, target]) and the table they are printed in.

A target is a string ``"<= 50"`` or ``">= 100"`` in the row's unit; the table then says whether
the figure meets it (``yes`` / ``NO``).

The table streams (:class:`Report`): its header once, then each row as soon as it is measured,
the columns' widths fixed up front; one progress line on ``err`` while a section runs, and at the
end a summary of the targets met and not met. The same rows, with the machine they were measured
on, make one JSON document (:meth:`Report.document`). A figure's name longer than its column is
wrapped over lines of the column's width, the values on its last line, so the columns stay
aligned whatever the names.
"""

from __future__ import annotations

import math
import sys
import textwrap
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, TextIO

Row = tuple[str, float, str] | tuple[str, float, str, str]

#: Column widths: figure, measured value, unit, target (the "met" column follows).
NAME_W, VALUE_W, UNIT_W, TARGET_W = 64, 12, 14, 10


def meets(value: float, target: str) -> bool:
    """Whether ``value`` meets ``target`` (``"<= x"`` or ``">= x"``); a value that is not a
    number (not measured) meets none."""
    op, bound = target.split()
    return value <= float(bound) if op == "<=" else value >= float(bound)


@dataclass(frozen=True)
class Measured:
    """One row of one section: the figure's name, its value in ``unit``, the target ("<= x" or
    ">= x" in the same unit, "" for none) and whether it is met (None without a target)."""

    section: str
    figure: str
    value: float
    unit: str
    target: str

    @property
    def met(self) -> bool | None:
        return meets(self.value, self.target) if self.target else None

    @classmethod
    def of(cls, section: str, row: Row) -> Measured:
        name, value, unit = row[:3]
        return cls(section, name, float(value), unit, row[3] if len(row) > 3 else "")

    def as_json(self) -> dict[str, Any]:
        """The row for JSON: a value that is not finite (a figure that could not be measured)
        as null."""
        return {"section": self.section, "figure": self.figure,
                "value": self.value if math.isfinite(self.value) else None, "unit": self.unit,
                "target": self.target or None, "met": self.met}


def _value(v: float) -> str:
    return f"{v:{VALUE_W}.3f}" if abs(v) < 1e7 or not math.isfinite(v) else f"{v:{VALUE_W}.4g}"


def _met(met: bool | None) -> str:
    return "" if met is None else ("yes" if met else "NO")


class Report:
    """Rows printed as they come (``row``), sections announced (``section``) or skipped with
    their reason (``skip``), progress notes (``note``: one line on ``err``, rewritten in place
    on a terminal, else one line a note), and the ``summary`` at the end."""

    def __init__(self, out: TextIO, err: TextIO) -> None:
        self.out, self.err = out, err
        self.rows: list[Measured] = []
        self.skipped: list[dict[str, str]] = []
        self._section = ""
        self._note = ""
        self._tty = err.isatty()
        self._header = False

    def _print(self, line: str) -> None:
        """A line on ``out``, the progress line cleared first and drawn again after it."""
        if self._tty and self._note:
            self.err.write("\r\033[K")
            self.err.flush()
        print(line, file=self.out, flush=True)
        if self._tty and self._note:
            self.err.write(self._note)
            self.err.flush()

    def note(self, text: str) -> None:
        """Say what runs now (on ``err``)."""
        self._note = f"bench: {text}"
        if self._tty:
            self.err.write(f"\r\033[K{self._note}")
        else:
            self.err.write(f"{self._note}\n")
        self.err.flush()

    def clear_note(self) -> None:
        if self._tty and self._note:
            self.err.write("\r\033[K")
            self.err.flush()
        self._note = ""

    def section(self, name: str, title: str) -> None:
        """Start section ``name`` (its rows' ``section`` in JSON), headed ``title``."""
        if not self._header:
            self._print(f"{'figure':<{NAME_W}}  {'measured':>{VALUE_W}}  {'unit':<{UNIT_W}}  "
                        f"{'target':<{TARGET_W}}  met")
            self._header = True
        self._section = name
        if title:
            self._print(f"== {title}")

    def row(self, row: Row) -> Measured:
        """Print one row of the current section now; keep it for the summary and JSON."""
        m = Measured.of(self._section, row)
        self.rows.append(m)
        *first, last = textwrap.wrap(m.figure, NAME_W) or [""]
        for line in first:
            self._print(line)
        self._print(f"{last:<{NAME_W}}  {_value(m.value)}  {m.unit:<{UNIT_W}}  "
                    f"{m.target:<{TARGET_W}}  {_met(m.met)}".rstrip())
        return m

    @property
    def current(self) -> str:
        """The name of the section being measured."""
        return self._section

    def skip(self, name: str, title: str, reason: str) -> None:
        """``title`` (section ``name``, or a part of it) not measured in this run, and why."""
        self.skipped.append({"section": name, "what": title, "reason": reason})
        self._print(f"-- skipped: {title} ({reason})")

    def summary(self, wall_s: float) -> None:
        """The targets met and not met (each not met with its value), what was skipped (named;
        the reasons are on the skipped lines above), and the run's wall time."""
        self.clear_note()
        judged = [m for m in self.rows if m.met is not None]
        missed = [m for m in judged if not m.met]
        self._print(f"== summary: {len(judged) - len(missed)} of {len(judged)} targets met, "
                    f"{len(missed)} not met; {len(self.skipped)} skipped; {wall_s:.0f} s")
        for m in missed:
            self._print(f"   not met: {m.section}: {m.figure}: {m.value:.4g} {m.unit} "
                        f"(target {m.target})")
        if self.skipped:
            names = "; ".join(s["section"] if s["what"] == s["section"] else
                              f"{s['section']}: {s['what']}" for s in self.skipped)
            for line in textwrap.wrap(f"skipped: {names}", 96, initial_indent="   ",
                                      subsequent_indent="     "):
                self._print(line)

    def document(self, **context: Any) -> dict[str, Any]:
        """The JSON document: ``context`` (the machine, the options, the wall time), every row
        and every skipped section."""
        return {**context, "rows": [m.as_json() for m in self.rows], "skipped": self.skipped}


def print_table(rows: Iterable[Row], title: str | None = None) -> None:
    """Print the rows on stdout as they come (a module run alone): figure, measured value, unit,
    target and whether it is met."""
    report = Report(sys.stdout, sys.stderr)
    report.section("", title or "")
    for row in rows:
        report.row(row)
