"""A sweep's figures as PNGs (matplotlib, Agg, explicit Figure objects), from its results rows
(cells as written in results.csv) and its spec:

- ``convergence_cdf``: the share of each controller's flights converged by time t;
- ``convergence_vs_attitude``: convergence time against the initial attitude error
  2 acos|eta1| [deg] (study/metrics.py), the flights that did not converge marked on top;
- ``tracking_vs_chatter``: the RMS position error after convergence [mm] against the
  step-to-step roll/pitch rate command RMS [deg/s], one point per grid point (the medians over
  its converged flights) where the spec has a grid, else per converged flight, with the Pareto
  front (:func:`pareto_front`: neither figure can be lowered without raising the other);
- ``wasted_rotation``: the rotation about the error axis wasted in the attitude transient [deg]
  against h0 eta1 at the first step (study/metrics.py), per controller: where h0 eta1 < 0 the
  hybrid law's hysteresis turns the long way, 2 (180 deg - the initial error) more.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from gcs_hybrid.review.plots import DPI
from gcs_hybrid.study.expand import grid_point, yaml_value
from gcs_hybrid.study.report import by_controller
from gcs_hybrid.study.spec import SweepSpec

Row = Mapping[str, str]


def pareto_front(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The points (finite x[i], y[i]) no other point dominates, both figures to be minimised:
    j dominates i when x[j] <= x[i] and y[j] <= y[i], one of them strictly. Equal points are
    kept together. Returns a boolean mask."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    keep = np.zeros(len(x), dtype=bool)
    best_x, best_y = np.inf, np.inf
    for i in np.lexsort((y, x)):  # by x, then y
        if y[i] < best_y or (y[i] == best_y and x[i] == best_x):
            keep[i] = True
            best_x, best_y = x[i], y[i]
    return keep


def _figure() -> tuple[Figure, Any]:
    fig = Figure(figsize=(8.0, 5.0), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.grid(True, alpha=0.3)
    return fig, ax


def _finish(fig: Figure, ax: Any, axes: tuple[str, str], legend: str, title: str) -> Figure:
    """Label the x and y ``axes``, place the legend at ``legend``, title the figure."""
    ax.set_xlabel(axes[0])
    ax.set_ylabel(axes[1])
    ax.legend(fontsize=8, loc=legend)
    fig.suptitle(title)
    return fig


def _values(rows: Sequence[Row], column: str) -> np.ndarray:
    return np.array([float(r[column]) if r.get(column, "") != "" else np.nan for r in rows])


def _groups(rows: Sequence[Row]) -> dict[str, Sequence[Row]]:
    return by_controller(rows) or {"all flights": rows}


def fig_convergence_cdf(rows: Sequence[Row]) -> Figure | None:
    """The share of each controller's flights (feasible or not) converged by time t [s]."""
    if not rows:
        return None
    fig, ax = _figure()
    for name, group in _groups(rows).items():
        t = np.sort(_values([r for r in group if r["converged"] == "true"],
                            "convergence_time_s"))
        share = np.arange(1, len(t) + 1) / len(group)
        ax.step(np.concatenate([[0.0], t]), np.concatenate([[0.0], share]), where="post",
                label=f"{name} ({len(t)}/{len(group)})")
    ax.set_ylim(0.0, 1.02)
    return _finish(fig, ax, ("convergence time [s]", "share of flights converged"),
                   "lower right", "Convergence time, cumulative (per controller)")


def fig_convergence_vs_attitude(rows: Sequence[Row]) -> Figure | None:
    """Convergence time [s] against the initial attitude error [deg]; the flights that did not
    converge as crosses along the top."""
    flown = [r for r in rows if r["feasible"] == "true"]
    if not flown:
        return None
    fig, ax = _figure()
    for name, group in _groups(flown).items():
        done = [r for r in group if r["converged"] == "true"]
        ax.plot(_values(done, "initial_attitude_error_deg"),
                _values(done, "convergence_time_s"), "o", markersize=3, alpha=0.7, label=name)
    failed = [r for r in flown if r["converged"] != "true"]
    if failed:
        ax.plot(_values(failed, "initial_attitude_error_deg"), np.ones(len(failed)), "x",
                color="tab:red", transform=ax.get_xaxis_transform(), clip_on=False,
                label=f"not converged ({len(failed)})")
    ax.set_xlim(0.0, 180.0)
    return _finish(fig, ax, ("initial attitude error 2 acos|eta1| [deg]", "convergence time [s]"),
                   "upper left", "Convergence time against the initial attitude error")


def _grid_points(spec: SweepSpec, rows: Sequence[Row]) -> tuple[np.ndarray, np.ndarray,
                                                                  list[str]]:
    """(chatter [deg/s], tracking [m], label) per grid point (medians over its converged
    flights) or, without a grid, per converged flight."""
    done = [r for r in rows if r["converged"] == "true"]
    if not spec.grid:
        return (_values(done, "rate_cmd_step_rms_deg_s"),
                _values(done, "rms_err_after_convergence_m"), [])
    by_point: dict[int, list[Row]] = {}
    for r in done:
        by_point.setdefault(int(r["flight"]) % spec.grid_size, []).append(r)
    points = sorted(by_point)
    return (np.array([np.nanmedian(_values(by_point[g], "rate_cmd_step_rms_deg_s"))
                      for g in points]),
            np.array([np.nanmedian(_values(by_point[g], "rms_err_after_convergence_m"))
                      for g in points]),
            [", ".join(f"{k.split('.')[-1]}={yaml_value(v)}"
                       for k, v in grid_point(spec, g).items()) for g in points])


def fig_tracking_vs_chatter(spec: SweepSpec, rows: Sequence[Row]) -> Figure | None:
    """Tracking RMS after convergence [mm] against the step-to-step rate command RMS [deg/s],
    the Pareto front marked."""
    x, y, labels = _grid_points(spec, rows)
    ok = np.isfinite(x) & np.isfinite(y)
    if not np.any(ok):
        return None
    x, y = x[ok], 1e3 * y[ok]
    labels = [s for s, k in zip(labels, ok, strict=True) if k] if labels else []
    front = pareto_front(x, y)
    fig, ax = _figure()
    if not np.all(front):
        ax.plot(x[~front], y[~front], "o", color="tab:gray", markersize=4, alpha=0.6,
                label="dominated")
    order = np.argsort(x[front])
    ax.plot(x[front][order], y[front][order], "o-", color="tab:red", markersize=6,
            label=f"Pareto front ({int(np.sum(front))})")
    for i in np.flatnonzero(front) if labels else ():
        ax.annotate(labels[i], (x[i], y[i]), fontsize=7, xytext=(4, 4),
                    textcoords="offset points")
    return _finish(fig, ax, ("rate command step-to-step RMS, roll/pitch [deg/s]",
                             "RMS position error after convergence [mm]"), "upper right",
                   "Tracking against command chatter"
                   + (" (per grid point, medians)" if spec.grid else " (per flight)"))


def fig_wasted_rotation(rows: Sequence[Row]) -> Figure | None:
    """The wasted rotation [deg] against h0 eta1(0), one point per flight flown, per
    controller; None where no flight has the column (results written before it existed)."""
    flown = [r for r in rows if r["feasible"] == "true"]
    if not np.any(np.isfinite(_values(flown, "wasted_rotation_deg"))):
        return None
    fig, ax = _figure()
    for name, group in _groups(flown).items():
        ax.plot(_values(group, "h0_eta1_0"), _values(group, "wasted_rotation_deg"), "o",
                markersize=3, alpha=0.6, label=name)
    return _finish(fig, ax, ("h0 eta1 at the first step", "wasted rotation [deg]"),
                   "upper right", "Rotation about the error axis beyond the shortest way")


def write_sweep_plots(spec: SweepSpec, rows: Sequence[Row], out_dir: Path) -> dict[str, Path]:
    """Write each figure the rows hold data for as ``out_dir/<name>.png``; returns them by
    name."""
    out_dir.mkdir(parents=True, exist_ok=True)
    figures = {"convergence_cdf": fig_convergence_cdf(rows),
               "convergence_vs_attitude": fig_convergence_vs_attitude(rows),
               "tracking_vs_chatter": fig_tracking_vs_chatter(spec, rows),
               "wasted_rotation": fig_wasted_rotation(rows)}
    written = {}
    for name, fig in figures.items():
        if fig is not None:
            written[name] = out_dir / f"{name}.png"
            fig.savefig(written[name])
    return written
