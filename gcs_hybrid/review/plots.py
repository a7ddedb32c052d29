"""The review's figures as PNGs (matplotlib, Agg, explicit Figure objects: no pyplot state).

Each ``fig_*`` function takes the runs to overlay (one line per run, legend by run label, as
h0 = +1 against h0 = -1 in the paper's Figs. 2 and 3) and returns a Figure, or None if no run
holds the data. Angles and rates are shown in degrees; everything else in SI units.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from gcs_hybrid.review import metrics, signals
from gcs_hybrid.review.run_reader import Run
from gcs_hybrid.runlog.summary import PAPER_ERROR_BOUND_M, convergence_time

_REF_STYLE = {"color": "black", "linestyle": "--", "linewidth": 1.0, "label": "reference",
              "zorder": 3}
_LIMIT_STYLE = {"color": "tab:red", "linestyle": ":", "linewidth": 1.2}
DPI = 110


def _figure(rows: int, cols: int = 1, height: float = 2.2) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(9.0 if cols == 1 else 12.0, 0.8 + height * rows), dpi=DPI,
                 layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, squeeze=False)).reshape(rows, cols)
    return fig, axes


def _color(i: int) -> str:
    return f"C{i % 10}"


def _finish(fig: Figure, axes: np.ndarray, title: str, xlabel: str = "t [s]") -> Figure:
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel(xlabel)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    if handles:
        axes.flat[0].legend(fontsize=8, loc="best")
    fig.suptitle(title)
    return fig


def fig_attitude(runs: Sequence[Run]) -> Figure | None:
    """Roll, pitch and yaw [deg] against time, yaw unwrapped (the analogue of Fig. 2)."""
    data = [(i, r, signals.euler_rpy(r)) for i, r in enumerate(runs)]
    if all(s is None for _, _, s in data):
        return None
    fig, axes = _figure(3)
    for i, run, s in data:
        if s is None:
            continue
        for k in range(3):
            axes[k, 0].plot(s.t, np.degrees(s.values[:, k]), color=_color(i), label=run.label)
    for k, name in enumerate(("roll", "pitch", "yaw (unwrapped)")):
        axes[k, 0].set_ylabel(f"{name} [deg]")
    return _finish(fig, axes, "Attitude, ZYX Euler angles (cf. Fig. 2)")


def fig_position(runs: Sequence[Run]) -> Figure | None:
    """x, y, z [m] (NED) against time and against the reference (the analogue of Fig. 3)."""
    data = [(i, r, signals.position(r)) for i, r in enumerate(runs)]
    if all(s is None for _, _, s in data):
        return None
    fig, axes = _figure(3)
    ref = next((x for x in (signals.reference(r) for r in runs) if x is not None), None)
    for k in range(3):
        if ref is not None:
            axes[k, 0].plot(ref.t, ref.values[:, k], **_REF_STYLE)
        for i, run, s in data:
            if s is not None:
                axes[k, 0].plot(s.t, s.values[:, k], color=_color(i), label=run.label)
        axes[k, 0].set_ylabel(f"{'xyz'[k]} [m]" + (" (NED, down)" if k == 2 else ""))
    return _finish(fig, axes, "Position against the reference, NED (cf. Fig. 3)")


def fig_top_view(runs: Sequence[Run]) -> Figure | None:
    """Path seen from above: north (x) up, east (y) to the right [m], with the reference."""
    data = [(i, r, signals.position(r)) for i, r in enumerate(runs)]
    if all(s is None for _, _, s in data):
        return None
    fig = Figure(figsize=(7.0, 7.0), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ref = next((x for x in (signals.reference(r) for r in runs) if x is not None), None)
    if ref is not None:
        ax.plot(ref.values[:, 1], ref.values[:, 0], **_REF_STYLE)
    for i, run, s in data:
        if s is not None:
            ax.plot(s.values[:, 1], s.values[:, 0], color=_color(i), label=run.label)
            ax.plot(s.values[0, 1], s.values[0, 0], "o", color=_color(i), markersize=5)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("y, east [m]")
    ax.set_ylabel("x, north [m]")
    return _finish(fig, np.array([[ax]]), "Top view: path against reference (o: start)",
                   xlabel="y, east [m]")


def fig_error_norm(runs: Sequence[Run]) -> Figure | None:
    """|p - p_d| [m] against time (log scale), the 10 cm bound and each convergence time."""
    data = [(i, r, signals.position_error(r)) for i, r in enumerate(runs)]
    if all(s is None for _, _, s in data):
        return None
    fig, axes = _figure(1, height=3.2)
    ax = axes[0, 0]
    for i, run, s in data:
        if s is None:
            continue
        norm = np.linalg.norm(s.values, axis=1)
        ax.semilogy(s.t, np.maximum(norm, 1e-4), color=_color(i), label=run.label)
        tconv = convergence_time(s.t, norm)
        if tconv is not None:
            ax.axvline(tconv, color=_color(i), linestyle=":", linewidth=1.0)
    ax.axhline(PAPER_ERROR_BOUND_M, label="10 cm (converged below; dotted: when)",
               **_LIMIT_STYLE)
    ax.set_ylabel("|p - p_d| [m]")
    return _finish(fig, axes, "Position error norm")


def _limits(ax: Axes, lower: float | None, upper: float | None, scale: float = 1.0) -> None:
    for v in (lower, upper):
        if v is not None:
            ax.axhline(scale * v, **_LIMIT_STYLE)


def fig_commands(runs: Sequence[Run]) -> Figure | None:
    """Thrust command and body-rate commands against their limits (dotted red)."""
    thrusts = [signals.thrust_command(r) for r in runs]
    rates = [signals.rate_command(r) for r in runs]
    if all(x is None for x in thrusts + rates):
        return None
    fig, axes = _figure(4)
    unit = next((c.unit for c in thrusts if c is not None), "N")
    for i, (run, th, wc) in enumerate(zip(runs, thrusts, rates, strict=True)):
        if th is not None:
            axes[0, 0].plot(th.t, th.values[:, 0], color=_color(i), label=run.label)
            _limits(axes[0, 0], th.lower[0], None if th.upper is None else th.upper[0])
        if wc is not None:
            for k in range(3):
                axes[k + 1, 0].plot(wc.t, np.degrees(wc.values[:, k]), color=_color(i),
                                    label=run.label)
                _limits(axes[k + 1, 0], None if wc.lower is None else wc.lower[k],
                        None if wc.upper is None else wc.upper[k], np.degrees(1.0))
    axes[0, 0].set_ylabel(f"thrust cmd [{unit}]")
    for k, name in enumerate(("roll", "pitch", "yaw")):
        axes[k + 1, 0].set_ylabel(f"{name} rate cmd\n[deg/s]")
    return _finish(fig, axes, "Commands against their limits (red dotted)")


def fig_hybrid(runs: Sequence[Run]) -> Figure | None:
    """The logic variable h and eta1 against time, jumps of h marked (x and a dotted line)."""
    data = [(i, r, signals.columns(r, "h", "eta1")) for i, r in enumerate(runs)]
    if all(s is None for _, _, s in data):
        return None
    fig, axes = _figure(2)
    for i, run, s in data:
        if s is None:
            continue
        axes[0, 0].step(s.t, s.values[:, 0], where="post", color=_color(i), label=run.label)
        axes[1, 0].plot(s.t, s.values[:, 1], color=_color(i), label=run.label)
        jumps = metrics.jump_times(s.t, s.values[:, 0])
        at = np.isin(s.t, jumps)
        for k in range(2):
            axes[k, 0].plot(s.t[at], s.values[at, k], "x", color=_color(i), markersize=8)
            for tj in jumps:
                axes[k, 0].axvline(tj, color=_color(i), linestyle=":", linewidth=1.0)
    axes[0, 0].set_ylabel("h")
    axes[0, 0].set_ylim(-1.4, 1.4)
    axes[0, 0].set_yticks([-1, 1])
    axes[1, 0].set_ylabel("eta1")
    return _finish(fig, axes, "Hybrid logic: h and eta1 (x: jumps of h)")


def fig_estimates(runs: Sequence[Run]) -> Figure | None:
    """The disturbance estimates b1 and b2 [m/s^2] per axis against time."""
    names = tuple(f"{b}_{a}" for b in ("b1", "b2") for a in "xyz")
    data = [(i, r, signals.columns(r, *names)) for i, r in enumerate(runs)]
    if all(s is None for _, _, s in data):
        return None
    fig, axes = _figure(2, 3)
    for i, run, s in data:
        if s is not None:
            for j in range(6):
                axes[j // 3, j % 3].plot(s.t, s.values[:, j], color=_color(i), label=run.label)
    for j, name in enumerate(names):
        axes[j // 3, j % 3].set_ylabel(f"{name} [m/s^2]")
    return _finish(fig, axes, "Disturbance estimates b1 (kinematic level) and b2 (full level)")


def fig_latency(runs: Sequence[Run]) -> Figure | None:
    """Histogram of the loop latency t_send - t_capture [ms], one outline per run."""
    data = [(i, r, signals.latency(r)) for i, r in enumerate(runs)]
    if all(s is None for _, _, s in data):
        return None
    fig, axes = _figure(1, height=3.2)
    ax = axes[0, 0]
    every = np.concatenate([1e3 * s.values[:, 0] for _, _, s in data if s is not None])
    width = max(0.1, float(np.ptp(every)) / 40.0)  # [ms]; bins centred on multiples of it
    k = np.arange(np.floor(np.min(every) / width) - 1, np.ceil(np.max(every) / width) + 2)
    for i, run, s in data:
        if s is not None:
            ax.hist(1e3 * s.values[:, 0], bins=(k - 0.5) * width, histtype="stepfilled",
                    alpha=0.35, edgecolor=_color(i), linewidth=1.5, color=_color(i),
                    label=run.label)
    ax.set_ylabel("control steps")
    return _finish(fig, axes, "Loop latency (mocap capture to command sent)",
                   xlabel="t_send - t_capture [ms]")


#: Every figure: file stem and function, in report order.
PLOTS: tuple[tuple[str, Callable[[Sequence[Run]], Figure | None]], ...] = (
    ("attitude", fig_attitude), ("position", fig_position), ("top_view", fig_top_view),
    ("error_norm", fig_error_norm), ("commands", fig_commands), ("hybrid", fig_hybrid),
    ("estimates", fig_estimates), ("latency", fig_latency),
)


def write_plots(runs: Sequence[Run], out_dir: Path) -> dict[str, Path]:
    """Write every figure the runs hold data for as ``out_dir/<name>.png``; returns them by
    name (a figure without data is left out)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = {}
    for name, make in PLOTS:
        fig = make(runs)
        if fig is not None:
            path = out_dir / f"{name}.png"
            fig.savefig(path)
            written[name] = path
    return written
