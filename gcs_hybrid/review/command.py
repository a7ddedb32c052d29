"""``gcs-hybrid review RUN_DIR [RUN_DIR ...] [--json] [--out DIR] [--html]``.

Prints the table (or, with --json, the metrics), writes the figures to --out (default
``RUN_DIR/review/`` for one run directory, ``<name>-review/`` beside a tlog file, and
``review-<UTC time>/`` beside the runs for several) and, with --html, ``review.html`` there.
A sweep directory (``sweep.json`` in it) is reviewed as a sweep (:mod:`.sweep`).
Input that cannot be reviewed prints one line naming the file and exits with status 2.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from gcs_hybrid.clock import wall
from gcs_hybrid.review.metrics import run_metrics
from gcs_hybrid.review.plots import write_plots
from gcs_hybrid.review.report import format_table, to_json, write_html
from gcs_hybrid.review.run_reader import ReviewError, Run, read_run
from gcs_hybrid.review.sweep import is_sweep_dir, review_sweep


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the review's arguments to its subparser."""
    parser.add_argument("runs", nargs="+", metavar="RUN_DIR",
                        help="run directory (control.csv, events.jsonl, ...), a .tlog, or "
                             "one sweep directory (sweep.json, results.csv, ...)")
    parser.add_argument("--json", action="store_true",
                        help="print the metrics as JSON (keys as summary.json) instead")
    parser.add_argument("--out", help="directory for the figures (default: RUN_DIR/review, "
                                      "or review-<UTC time> beside several runs)")
    parser.add_argument("--html", action="store_true",
                        help="also write one self-contained review.html into the --out dir")
    parser.set_defaults(func=review)


def default_out_dir(runs: list[Run]) -> Path:
    """Where the figures go when --out is not given."""
    if len(runs) == 1:
        run = runs[0]
        return run.path / "review" if run.path.is_dir() else run.path.with_name(
            f"{run.path.stem}-review")
    parent = Path(os.path.commonpath([r.path.resolve().parent for r in runs]))
    return parent / f"review-{wall.utc_stamp('%Y%m%dT%H%M%SZ')}"


def review(args: argparse.Namespace) -> int:
    sweeps = [p for p in args.runs if is_sweep_dir(Path(p))]
    if sweeps and len(args.runs) > 1:
        raise ReviewError(f"{sweeps[0]}: a sweep directory; expected it alone, got "
                          f"{len(args.runs)} paths")
    if sweeps:
        return review_sweep(Path(sweeps[0]), args)
    runs = [read_run(p) for p in args.runs]
    out = Path(args.out) if args.out else default_out_dir(runs)
    metrics = [run_metrics(r) for r in runs]
    try:
        plots = write_plots(runs, out)
        page = write_html(out / "review.html", metrics, plots) if args.html else None
    except OSError as exc:
        raise ReviewError(f"{out}: cannot write ({exc.strerror}); expected a writable "
                          "directory for --out") from None
    written = f"figures: {len(plots)} PNG in {out}" + (f"; report: {page}" if page else "")
    if args.json:
        print(to_json(metrics))
        print(written, file=sys.stderr)
    else:
        print(format_table(metrics))
        print(f"\n{written}")
    return 0
