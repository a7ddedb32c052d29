"""What a sweep reports: the summary (summary.json, ``--json``) of its result rows, the
terminal table, and the progress line with its ETA (pure functions; times are arguments).

The summary is over the flights with results: ``flights``, ``feasible``, ``converged`` (counts)
and ``converged_fraction``; convergence time median / p90 / max over the converged flights
[s]; the median RMS error after 10 s [m] and step-to-step rate command [deg/s]; the most
altitude lost [m]; over the flights flown, the mean jumps of h and sign changes of eta1 per
flight, the mean and max h switches per second of the attitude transient [1/s] and how many
flights switch at all, the wasted rotation median / p90 / max [deg] (definitions in
:mod:`.metrics`); the slowest flight and the first flights that did not converge; ``results``:
the path of results.csv. Where the spec varies ``controller.kind`` or ``controller.level``, the
same figures per controller under ``controllers`` (keyed by the value, ``kind/level`` where both
vary).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gcs_hybrid.study.chunks import RESULTS_FILE
from gcs_hybrid.study.spec import SweepSpec

#: The columns a results row may be grouped by, as controllers.
CONTROLLER_KEYS = ("controller.kind", "controller.level")
#: The most flights listed under ``not_converged_flights``.
LISTED = 20


@dataclass(frozen=True)
class Progress:
    """A sweep under way: ``total`` flights asked for, ``done`` with results (flown now or
    before), ``flown`` in this run, in ``elapsed_s`` [s] of it."""

    total: int
    done: int
    flown: int
    elapsed_s: float


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--"
    s = round(seconds)
    h, rest = divmod(s, 3600)
    return f"{h} h {rest // 60:02d} min" if h else (
        f"{rest // 60} min {rest % 60:02d} s" if rest >= 60 else f"{rest} s")


def progress_line(p: Progress, width: int = 24) -> str:
    """``[#####.....]  120/400 flights  30%  52 flights/min  ETA 5 min 23 s``."""
    share = p.done / p.total if p.total else 1.0
    per_s = p.flown / p.elapsed_s if p.flown and p.elapsed_s > 0 else math.nan
    eta = 0.0 if p.done >= p.total else (p.total - p.done) / per_s
    bar = "#" * round(width * share)
    rate = f"{60 * per_s:6.1f}" if math.isfinite(per_s) else f"{'--':>6}"
    return (f"[{bar:.<{width}}] {p.done:>6}/{p.total} flights {100 * share:3.0f}%  "
            f"{rate} flights/min  ETA {_duration(eta)}")


def _numbers(rows: Sequence[Mapping[str, str]], column: str) -> np.ndarray:
    return np.array([float(r[column]) for r in rows if r.get(column, "") != ""], dtype=float)


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _stats(rows: Sequence[Mapping[str, str]]) -> dict[str, Any]:
    converged = [r for r in rows if r["converged"] == "true"]
    times = _numbers(converged, "convergence_time_s")
    flown = [r for r in rows if r["feasible"] == "true"]

    def finite(column: str) -> np.ndarray:
        x = _numbers(flown, column)
        return x[np.isfinite(x)]

    def median(column: str) -> float | None:
        x = finite(column)
        return _finite(float(np.median(x))) if len(x) else None

    def mean(column: str) -> float | None:
        x = finite(column)
        return float(np.mean(x)) if len(x) else None

    switches, wasted = finite("h_switches_per_s"), finite("wasted_rotation_deg")

    lost = _numbers(flown, "altitude_lost_m")
    return {
        "flights": len(rows), "feasible": len(flown), "converged": len(converged),
        "converged_fraction": len(converged) / len(rows) if rows else None,
        "convergence_time_s": {
            "median": _finite(float(np.median(times))) if len(times) else None,
            "p90": _finite(float(np.percentile(times, 90))) if len(times) else None,
            "max": _finite(float(np.max(times))) if len(times) else None},
        "slowest_flight": int(converged[int(np.argmax(times))]["flight"]) if len(times) else None,
        "not_converged_flights": [int(r["flight"]) for r in rows
                                  if r["converged"] != "true"][:LISTED],
        "rms_err_after_10s_m": median("rms_err_after_10s_m"),
        "rate_cmd_step_rms_deg_s": median("rate_cmd_step_rms_deg_s"),
        "altitude_lost_max_m": _finite(float(np.max(lost))) if len(lost) else None,
        "jumps_per_flight": mean("jumps"),
        "eta1_sign_changes_per_flight": mean("eta1_sign_changes"),
        "h_switches_per_s": {"mean": mean("h_switches_per_s"),
                             "max": float(np.max(switches)) if len(switches) else None},
        "flights_with_h_switches": int(np.count_nonzero(finite("h_switches"))),
        "wasted_rotation_deg": {
            "median": float(np.median(wasted)) if len(wasted) else None,
            "p90": float(np.percentile(wasted, 90)) if len(wasted) else None,
            "max": float(np.max(wasted)) if len(wasted) else None},
    }


def by_controller(rows: Sequence[Mapping[str, str]]) -> dict[str, list[Mapping[str, str]]]:
    """The rows of each controller (in order of first appearance), named by the values of the
    :data:`CONTROLLER_KEYS` the rows vary (``kind/level`` where both vary); empty where the
    rows vary neither."""
    keys = [k for k in CONTROLLER_KEYS if any(k in r for r in rows)]
    groups: dict[str, list[Mapping[str, str]]] = {}
    if keys:
        for r in rows:
            groups.setdefault("/".join(r[k] for k in keys), []).append(r)
    return groups


def sweep_summary(spec: SweepSpec, rows: Sequence[Mapping[str, str]],
                  out: Path) -> dict[str, Any]:
    """summary.json of the result rows (cells as written) of sweep ``spec`` in ``out``."""
    summary = {"sweep": spec.name, "base": spec.base, "flights_in_spec": spec.flights,
               **_stats(rows), "results": str(out / RESULTS_FILE)}
    groups = by_controller(rows)
    if groups:
        summary["controllers"] = {name: _stats(group) for name, group in groups.items()}
    return summary


def _cells(s: Mapping[str, Any]) -> list[str]:
    def num(x: float | None, scale: float = 1.0, fmt: str = ".1f") -> str:
        return "-" if x is None else format(scale * x, fmt)

    # A summary written before a figure existed has none: "-".
    t, rot, sw = (s["convergence_time_s"], s.get("wasted_rotation_deg", {}),
                  s.get("h_switches_per_s", {}))
    share = "" if s["converged_fraction"] is None else f" ({100 * s['converged_fraction']:.0f}%)"
    return [str(s["flights"]), f"{s['converged']}{share}",
            f"{num(t['median'])} / {num(t['p90'])} / {num(t['max'])}",
            num(s["rms_err_after_10s_m"], 1000.0), num(s["rate_cmd_step_rms_deg_s"]),
            num(s["altitude_lost_max_m"]), num(s.get("jumps_per_flight"), fmt=".2f"),
            f"{num(sw.get('mean'), fmt='.2f')} / {num(sw.get('max'), fmt='.2f')}",
            f"{num(rot.get('median'))} / {num(rot.get('p90'))} / {num(rot.get('max'))}"]


def format_table(summary: Mapping[str, Any]) -> str:
    """The terminal table: one line for all the flights, one per controller."""
    head = ["controller", "flights", "converged", "t_conv median / p90 / max [s]",
            "rms err > 10 s [mm]", "rate step rms [deg/s]", "altitude lost max [m]",
            "jumps/flight", "h switches/s mean / max", "wasted rot median / p90 / max [deg]"]
    lines = [["all", *_cells(summary)]]
    lines += [[name, *_cells(s)] for name, s in summary.get("controllers", {}).items()]
    widths = [max(len(row[j]) for row in [head, *lines]) for j in range(len(head))]
    text = ["  ".join(c.ljust(w) if j == 0 else c.rjust(w)
                      for j, (c, w) in enumerate(zip(row, widths, strict=True)))
            for row in [head, *lines]]
    return "\n".join([f"sweep {summary['sweep']}: {summary['flights']} of "
                      f"{summary['flights_in_spec']} flights; results {summary['results']}",
                      *text])
