"""``gcs-hybrid sweep SPEC.yaml [--out DIR] [--workers N] [--scheduler ADDRESS] [--limit N]
[--json]``.

Flies the spec's flights in chunks into ``--out`` (default ``<sim.logs_dir>/sweep-<spec
name>``, so running it again takes up where it stopped), with a progress line on stderr; then
prints the table (or, with --json, the summary) and the command that replays the slowest flight
alone. Bad input prints one line and exits with status 2; Ctrl-C keeps the finished chunks,
says so in one line and exits with 130.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TextIO

from gcs_hybrid.study.execution import execution
from gcs_hybrid.study.expand import replay_command
from gcs_hybrid.study.report import Progress, format_table, progress_line
from gcs_hybrid.study.runner import run_sweep
from gcs_hybrid.study.spec import SweepSpec, load_spec

#: Exit status of a sweep stopped by the operator (128 + SIGINT), as a flight's.
INTERRUPTED = 130


def _count(least: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = least - 1
        if value < least:
            raise argparse.ArgumentTypeError(f"expected an integer >= {least}, got {text!r}")
        return value

    return parse


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the sweep's arguments to its subparser."""
    parser.add_argument("spec", metavar="SPEC.yaml", help="sweep spec (config/sweeps/...)")
    parser.add_argument("--out", help="sweep directory (default: logs/sweep-<spec name>); "
                                      "an interrupted sweep resumes there")
    parser.add_argument("--workers", type=_count(0), metavar="N",
                        help="local Dask worker processes (default: one per core; "
                             "0 or 1: in this process)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="a Dask scheduler to run the chunks on, e.g. tcp://host:8786")
    parser.add_argument("--limit", type=_count(1), metavar="N",
                        help="fly only the first N flights of the spec")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.set_defaults(func=sweep)


def default_out(spec: SweepSpec) -> Path:
    return Path(spec.base_config.sim.logs_dir) / f"sweep-{spec.name}"


def _printer(stream: TextIO):
    """Progress lines on ``stream``: one line refreshed in place on a terminal, else a line
    each."""
    end = "\r" if stream.isatty() else "\n"

    def show(p: Progress) -> None:
        print(progress_line(p), end=end, file=stream, flush=True)

    return show


def sweep(args: argparse.Namespace) -> int:
    spec = load_spec(args.spec)
    out = Path(args.out) if args.out else default_out(spec)
    try:
        with execution(args.workers, args.scheduler) as execute:
            run = run_sweep(spec, out, execute, args.limit, _printer(sys.stderr))
    except KeyboardInterrupt:
        print(f"\ngcs-hybrid: sweep interrupted; its finished chunks are kept in {out}, the "
              "same command resumes it", file=sys.stderr)
        return INTERRUPTED
    if sys.stderr.isatty():
        print(file=sys.stderr)
    print(f"chunks: {run.chunks_flown} flown, {run.chunks_done_before} done before",
          file=sys.stderr)
    summary = run.summary
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print(format_table(summary))
    if summary["slowest_flight"] is not None:
        print(f"slowest: {replay_command(spec, summary['slowest_flight'])}")
    if summary["not_converged_flights"]:
        print(f"not converged: {replay_command(spec, summary['not_converged_flights'][0])}")
    return 0
