"""``gcs-hybrid review SWEEP_DIR``: a sweep directory (``sweep.json`` in it) reviewed.

Prints the sweep's summary table (:func:`gcs_hybrid.study.report.format_table`) and its failure
cases (flights not converged or not feasible), each with the ``gcs-hybrid sim`` command that
replays it alone; writes the figures (:mod:`.sweep_plots`) to ``--out`` (default
``SWEEP_DIR/review/``) and, with --html, ``review.html`` there. ``--json`` prints summary.json
with the failure cases under ``failures``.
"""

from __future__ import annotations

import argparse
import html
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gcs_hybrid.errors import ReviewError
from gcs_hybrid.review.report import table_html, write_page
from gcs_hybrid.review.sweep_plots import write_sweep_plots
from gcs_hybrid.study.chunks import RESULTS_FILE, SUMMARY_FILE, SWEEP_FILE, read_rows
from gcs_hybrid.study.expand import replay_command
from gcs_hybrid.study.report import LISTED, format_table
from gcs_hybrid.study.runner import spec_from_identity
from gcs_hybrid.study.spec import SweepSpec


def is_sweep_dir(path: Path) -> bool:
    return (path / SWEEP_FILE).is_file()


@dataclass(frozen=True)
class SweepResults:
    """A finished sweep as read from its directory: spec, summary and result rows."""

    path: Path
    spec: SweepSpec
    summary: dict[str, Any]
    rows: list[dict[str, str]]


def read_sweep(path: Path) -> SweepResults:
    """Read sweep directory ``path`` (a ReviewError names what is missing or unreadable)."""
    try:
        summary = json.loads((path / SUMMARY_FILE).read_text(encoding="utf-8"))
        rows = read_rows(path / RESULTS_FILE)
        identity = json.loads((path / SWEEP_FILE).read_text(encoding="utf-8"))
        spec = spec_from_identity(identity, summary["sweep"], summary["base"])
    except OSError as exc:
        raise ReviewError(f"{exc.filename}: {exc.strerror}; expected a finished sweep's "
                          f"{SUMMARY_FILE} and {RESULTS_FILE} (the same sweep command "
                          "finishes it)") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise ReviewError(f"{path}: expected a sweep directory written by gcs-hybrid sweep, "
                          f"got unreadable {SWEEP_FILE} or {SUMMARY_FILE} ({exc})") from None
    return SweepResults(path, spec, summary, rows)


def failures(sweep: SweepResults) -> list[dict[str, Any]]:
    """Every flight that did not converge: its index, why (``not feasible`` or ``not
    converged``) and the command that replays it alone."""
    return [{"flight": int(r["flight"]),
             "reason": "not feasible" if r["feasible"] != "true" else "not converged",
             "replay": replay_command(sweep.spec, int(r["flight"]))}
            for r in sweep.rows if r["converged"] != "true"]


def _failures_text(cases: list[dict[str, Any]]) -> str:
    if not cases:
        return "failures: none"
    lines = [f"failures: {len(cases)}"]
    lines += [f"  flight {c['flight']} ({c['reason']}): {c['replay']}" for c in cases[:LISTED]]
    if len(cases) > LISTED:
        lines.append(f"  ... {len(cases) - LISTED} more (--json lists them all)")
    return "\n".join(lines)


def _page_body(summary: dict[str, Any], cases: list[dict[str, Any]]) -> str:
    rows = [["flight", "reason", "replay"],
            *([str(c["flight"]), c["reason"], c["replay"]] for c in cases)]
    return (f"<pre>{html.escape(format_table(summary))}</pre>"
            f"<h2>Failures ({len(cases)})</h2>" + (table_html(rows) if cases else "none"))


def review_sweep(path: Path, args: argparse.Namespace) -> int:
    """Review sweep directory ``path`` with the review's arguments (--out, --json, --html)."""
    sweep = read_sweep(path)
    out = Path(args.out) if args.out else path / "review"
    cases = failures(sweep)
    data = {**sweep.summary, "failures": cases}
    try:
        plots = write_sweep_plots(sweep.spec, sweep.rows, out)
        page = (write_page(out / "review.html", _page_body(sweep.summary, cases), plots,
                           json.dumps(data, indent=2)) if args.html else None)
    except OSError as exc:
        raise ReviewError(f"{out}: cannot write ({exc.strerror}); expected a writable "
                          "directory for --out") from None
    written = f"figures: {len(plots)} PNG in {out}" + (f"; report: {page}" if page else "")
    if args.json:
        print(json.dumps(data, indent=2))
        print(written, file=sys.stderr)
    else:
        print(format_table(sweep.summary))
        print(f"\n{_failures_text(cases)}\n\n{written}")
    return 0
