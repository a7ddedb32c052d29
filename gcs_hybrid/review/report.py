"""The review as text: a terminal table (one column per run), JSON, and one self-contained HTML
file with the figures embedded as base64 PNGs."""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

Metrics = Mapping[str, object]


def _mm(v: object) -> str:
    return ", ".join(f"{1e3 * x:.1f}" for x in v)  # type: ignore[union-attr]


def _pct(v: object) -> str:
    if isinstance(v, list):
        return ", ".join(f"{100 * x:.1f}" for x in v)
    return f"{100 * float(v):.1f}"  # type: ignore[arg-type]


def _jumps(m: Metrics) -> str | None:
    if "jump_times_s" not in m:
        return None
    times = m["jump_times_s"]
    text = str(len(times)) + (" at " + ", ".join(f"{t:.2f}" for t in times) + " s"
                              if times else "")
    if m.get("jump_events") not in (None, len(times)):
        text += f" (events.jsonl: {m['jump_events']})"
    return text


def _phases(m: Metrics) -> str | None:
    if not m.get("phases"):
        return None
    return ", ".join(f"{p['phase']} {p['start_s']:.1f}-{p['end_s']:.1f}"
                     for p in m["phases"])  # type: ignore[union-attr]


def _link(m: Metrics) -> str | None:
    if "link" not in m:
        return None
    return "; ".join(f"{x['system']}:{x['component']} {x['received']} rx, {x['lost']} lost "
                     f"({100 * x['loss_share']:.1f} %)" for x in m["link"])  # type: ignore


def _events(kind: str) -> Callable[[Metrics], str | None]:
    def fmt(m: Metrics) -> str | None:
        events = m.get(f"{kind}_events")
        if events is None:
            return None
        if not events:
            return "none" if kind == "failsafe" else None
        return str(len(events))
    return fmt


def _key(key: str, fmt: Callable[[object], str]) -> Callable[[Metrics], str | None]:
    return lambda m: fmt(m[key]) if m.get(key) is not None else None


def _pair(a: str, b: str, fmt: str) -> Callable[[Metrics], str | None]:
    return lambda m: (f"{m[a]:{fmt}} .. {m[b]:{fmt}}" if a in m and b in m else None)


def _triple(keys: tuple[str, str, str], scale: float) -> Callable[[Metrics], str | None]:
    return lambda m: (" / ".join(f"{scale * m[k]:.1f}" for k in keys)
                      if all(k in m for k in keys) else None)


#: The terminal table: row label and how to format it from a run's metrics (None: no data).
ROWS: tuple[tuple[str, Callable[[Metrics], str | None]], ...] = (
    ("run", lambda m: str(m["label"])),
    ("duration [s]", _key("duration_s", lambda v: f"{v:.2f}")),
    ("attitude from", _key("attitude_source", str)),
    ("position from", _key("position_source", str)),
    ("position range [m]", _key("position_range_m", lambda v: ", ".join(
        f"{a}: {lo:.2f}..{hi:.2f}" for a, (lo, hi) in zip("xyz", v, strict=True)))),
    ("phases [s]", _phases),
    ("converged (last 10 s)", _key("converged", lambda v: "yes" if v else "NO")),
    ("convergence time [s]", lambda m: (None if "convergence_time_s" not in m else
                                        "never" if m["convergence_time_s"] is None
                                        else f"{m['convergence_time_s']:.2f}")),
    ("max |e| after conv. [mm]", _key("max_abs_err_after_convergence_m", _mm)),
    ("rms e after conv. [mm]", _key("rms_err_after_convergence_xyz_m", _mm)),
    ("max |e| after 10 s [mm]", _key("max_abs_err_after_10s_m", _mm)),
    ("rms e after 10 s [mm]", _key("rms_err_after_10s_xyz_m", _mm)),
    ("rms |e| after 10 s [mm]", _key("rms_err_after_10s_m", lambda v: f"{1e3 * v:.1f}")),
    ("jumps of h", _jumps),
    ("yaw travel 0-10 s [deg]", _key("yaw_travel_deg", lambda v: f"{v:+.1f}")),
    ("thrust cmd [N]", _pair("thrust_cmd_min_N", "thrust_cmd_max_N", ".3f")),
    ("thrust setpoint [0..1]", _pair("thrust_setpoint_min", "thrust_setpoint_max", ".3f")),
    ("thrust at a limit [%]", _key("thrust_at_limit_share", _pct)),
    ("max |rate cmd| [deg/s]", _key("rate_cmd_max_abs_deg_s",
                                    lambda v: ", ".join(f"{x:.0f}" for x in v))),
    ("rate cmd at a limit [%]", _key("rate_cmd_at_limit_share_xyz", _pct)),
    ("  any axis [%]", _key("rate_cmd_at_limit_share", _pct)),
    ("setpoints sent / echoed", lambda m: (None if not ({"set_attitude_target_count",
                                                        "attitude_target_count"} & set(m))
                                           else f"{m.get('set_attitude_target_count', 0)} / "
                                                f"{m.get('attitude_target_count', 0)}")),
    ("mocap rate [Hz]", _key("mocap_rate_hz", lambda v: f"{v:.1f}")),
    ("mocap frames / dropped", lambda m: (f"{m['mocap_frames']} / {m['mocap_dropped']}"
                                          if "mocap_frames" in m and "mocap_dropped" in m
                                          else None)),
    ("missed frames", _key("missed_frames", str)),
    ("frames used by control", _key("frames_used", str)),
    ("longest frame gap [ms]", _key("frame_gap_max_s", lambda v: f"{1e3 * v:.1f}")),
    ("steps on a stale frame", _key("stale_steps", str)),
    ("rejected frames", _key("rejected_frames", str)),
    ("latency p50/p99/max [ms]", _triple(("latency_p50_ms", "latency_p99_ms",
                                          "latency_max_ms"), 1.0)),
    ("link (sys:comp)", _link),
    ("failsafe events", _events("failsafe")),
    ("mode changes", _events("mode")),
    ("warnings", _events("warning")),
    ("log cut short", _key("cut", lambda v: "YES" if v else "no")),
)


def table_rows(runs: Sequence[Metrics]) -> list[list[str]]:
    """The table's rows (label, then one cell per run); rows no run has data for are left out."""
    rows = []
    for label, fmt in ROWS:
        cells = [fmt(m) for m in runs]
        if any(c is not None for c in cells):
            rows.append([label, *("-" if c is None else c for c in cells)])
    return rows


def _details(m: Metrics) -> list[str]:
    lines = []
    for e in m.get("failsafe_events") or []:
        lines.append(f"  failsafe at {e['t']:.2f} s: {e.get('kind', '?')} -> "
                     f"{e.get('action', '?')}")
    for e in m.get("mode_events") or []:
        lines.append(f"  mode at {e['t']:.2f} s: {e.get('mode', e)}")
    for e in m.get("warning_events") or []:
        lines.append(f"  warning at {e['t']:.2f} s: {e.get('message', e)}")
    for x in m.get("tlog_modes") or []:
        lines.append(f"  tlog mode at {x['t']:.2f} s: system {x['system']} {x['mode']}")
    for reason, n in (m.get("rejected_by_reason") or {}).items():
        lines.append(f"  rejected frames, {reason}: {n}")
    for x in m.get("message_rates") or []:
        rate = "-" if x["rate_hz"] is None else f"{x['rate_hz']:.1f} Hz"
        lines.append(f"  {x['message']} from {x['system']}:{x['component']}: "
                     f"{x['count']} frames, {rate}")
    for note in m.get("notes") or []:
        lines.append(f"  note: {note}")
    return lines


def format_table(runs: Sequence[Metrics]) -> str:
    """The terminal report: the table, then per run its events, message rates and notes."""
    rows = table_rows(runs)
    widths = [max(len(r[j]) for r in rows) for j in range(len(rows[0]))]
    out = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
           for r in rows]
    for m in runs:
        details = _details(m)
        if details:
            out += ["", f"{m['label']}:", *details]
    return "\n".join(out)


def to_json(runs: Sequence[Metrics]) -> str:
    """One run: its metrics object; several: a list of them, in the order given."""
    return json.dumps(runs[0] if len(runs) == 1 else list(runs), indent=2)


def figures_html(plots: Mapping[str, Path]) -> str:
    """The figures as ``<figure>`` elements, each PNG embedded as base64."""
    return "".join(
        f'<figure><img alt="{name}" src="data:image/png;base64,'
        f'{base64.b64encode(p.read_bytes()).decode("ascii")}"><figcaption>{name}'
        "</figcaption></figure>" for name, p in plots.items())


def write_page(path: Path, body: str, plots: Mapping[str, Path], data: str) -> Path:
    """One self-contained HTML file: ``body`` (HTML), the figures (base64 PNG) and ``data``
    (JSON text) at the end."""
    page = (
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>gcs-hybrid review</title>"
        "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:2px 8px;text-align:left}img{max-width:100%}"
        "</style></head><body><h1>gcs-hybrid review</h1>"
        f"{body}<h2>Figures</h2>{figures_html(plots)}"
        f"<h2>Metrics (JSON)</h2><pre>{html.escape(data)}</pre></body></html>\n")
    path.write_text(page)
    return path


def table_html(rows: Sequence[Sequence[str]]) -> str:
    """A table: the first row is the header."""
    head = "".join(f"<th>{html.escape(c)}</th>" for c in rows[0])
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>"
                   for r in rows[1:])
    return f"<table><tr>{head}</tr>{body}</table>"


def write_html(path: Path, runs: Sequence[Metrics], plots: Mapping[str, Path]) -> Path:
    """One self-contained HTML file: the table, the details, the figures (base64 PNG) and the
    metrics as JSON."""
    details = "".join(f"<h3>{html.escape(str(m['label']))}</h3><pre>"
                      f"{html.escape(chr(10).join(_details(m)))}</pre>" for m in runs)
    return write_page(path, table_html(table_rows(runs)) + details, plots, to_json(runs))
