"""``python -m bench``: every benchmark in one streaming table, the targets summed up at the end.

The sections run in order, each row printed as it is measured (see :mod:`bench.table`); with
``--json PATH`` every row and the machine make one JSON document (for CI's history).

``--quick`` runs the sections that fit in a minute on a 2-core machine and says which it leaves
out and why; ``--only KEY ...`` runs just those sections (with ``--quick``, in their short form:
real-time flights of 20 s, a soak of 3 minutes); ``--list`` lists the sections.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import TextIO

from bench.context import Context
from bench.machine import load_average, machine
from bench.table import Report, Row


@dataclass(frozen=True)
class Section:
    """A part of the bench: ``key`` (for ``--only`` and the JSON), its title, its rows
    (``run(context)``, measured as they are iterated) and why ``--quick`` leaves it out ("" if
    it runs)."""

    key: str
    title: str
    run: Callable[[Context], Iterable[Row]]
    quick_skip: str = ""


def plan(sections: Sequence[Section], only: Sequence[str], quick: bool
         ) -> list[tuple[Section, str]]:
    """Each section to report, with why it is skipped ("" if it runs): those of ``only`` (all
    if empty) in the bench's order; ``quick`` skips those it would leave out unless named."""
    return [(s, f"--quick: {s.quick_skip}" if quick and s.quick_skip and not only else "")
            for s in sections if not only or s.key in only]


def _parser(sections: Sequence[Section]) -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m bench", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="the sections that fit in a minute; real-time flights of 20 s")
    ap.add_argument("--only", nargs="+", action="extend", default=[], metavar="SECTION",
                    choices=[s.key for s in sections], help="run only these sections")
    ap.add_argument("--json", type=Path, metavar="PATH",
                    help="write every row and the machine to PATH as JSON")
    ap.add_argument("--list", action="store_true", help="list the sections and exit")
    return ap


def _list(sections: Sequence[Section], out: TextIO) -> None:
    width = max(len(s.key) for s in sections)
    for s in sections:
        print(f"{s.key:<{width}}  {s.title}" + (f" (not in --quick: {s.quick_skip})"
                                                 if s.quick_skip else ""), file=out)


def main(argv: Sequence[str] | None, sections: Sequence[Section], out: TextIO,
         err: TextIO) -> int:
    """Run the bench; the exit status (0: the bench ran; targets not met do not fail it)."""
    args = _parser(sections).parse_args(argv)
    if args.list:
        _list(sections, out)
        return 0
    report = Report(out, err)
    ctx = Context(args.quick, report)
    context = {"started": datetime.now(UTC).isoformat(timespec="seconds"),
               "argv": list(argv or []), "quick": args.quick, "only": args.only,
               "machine": machine()}
    start = time.perf_counter()
    section_wall: dict[str, float] = {}
    complete = False
    try:
        for section, skip in plan(sections, args.only, args.quick):
            if skip:
                report.skip(section.key, section.key, skip)
                continue
            report.section(section.key, section.title)
            ctx.note("running")
            begun = time.perf_counter()
            for row in section.run(ctx):
                report.row(row)
            section_wall[section.key] = time.perf_counter() - begun
        complete = True
    finally:
        wall = time.perf_counter() - start
        report.summary(wall)
        if args.json:
            doc = report.document(**context, load_average_end=load_average(), wall_s=wall,
                                  section_wall_s=section_wall, complete=complete)
            args.json.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    return 0
