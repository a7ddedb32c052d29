"""Review metrics: pure functions over arrays (SI units, radians), and :func:`run_metrics`, which
applies them to a run and names the results with the keys of summary.json where they overlap.

Definitions (t is control.csv's time column, e = p - p_d):

- convergence time: the first sample time after which |e| stays under 10 cm to the end of the
  log (the paper's bound); None if the last sample is not under it;
- errors after convergence / after 10 s: max |e_i| and RMS of e_i per axis over the samples at or
  after that time (after 10 s and the last 10 s: :func:`gcs_hybrid.runlog.summary.tracking_summary`,
  the definitions of summary.json);
- share of time at a limit: each command held until the next row (zero-order hold), the share of
  the logged time a command is at or beyond a limit (within :data:`LIMIT_TOL`);
- jumps of h: the sample times at which h differs from the previous sample (none for the
  baselines, which log h as NaN);
- mocap rate: summary.json's ``mocap_rate_hz`` (a flight), else its mocap_frames / duration_s
  (a simulation);
- link losses: per MAVLink source, the gaps in its 8-bit sequence numbers (a gap of 256 or more
  frames in a row is invisible).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from gcs_hybrid.review import signals
from gcs_hybrid.review.run_reader import Run
from gcs_hybrid.review.tlog import Tlog
from gcs_hybrid.runlog.summary import convergence_time, tracking_summary

#: Tolerance within which a command counts as at its limit [N or rad/s].
LIMIT_TOL = 1e-6
#: The settling time after which the paper reports its errors [s].
SETTLE_S = 10.0


@dataclass(frozen=True)
class PhaseSpan:
    """A phase of the flight from its ``phase`` event to the next (or the end of the log) [s]."""

    name: str
    start_s: float
    end_s: float

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


@dataclass(frozen=True)
class ErrorStats:
    """Per-axis max |e_i| and RMS of e_i [m] over a span of samples."""

    max_abs_m: np.ndarray
    rms_m: np.ndarray


@dataclass(frozen=True)
class LinkLoss:
    """Frames received from one MAVLink source and the frames its sequence numbers say were
    lost (``duplicates``: frames repeating the previous sequence number)."""

    system: int
    component: int
    received: int
    lost: int
    duplicates: int

    @property
    def loss_share(self) -> float:
        return self.lost / (self.received + self.lost)


@dataclass(frozen=True)
class MessageRate:
    """How many frames of one type a source sent, and their mean rate [Hz] (None for fewer
    than two frames)."""

    message: str
    system: int
    component: int
    count: int
    rate_hz: float | None


def phases(events: list[dict], t_end: float) -> list[PhaseSpan]:
    """The ``phase`` events as spans; a phase named ``end`` only closes the one before it; the
    last phase ends at ``t_end`` [s], or where it starts if that is later (a phase entered after
    the last control row, such as ``disarmed``)."""
    marks = sorted((float(e["t"]), str(e.get("phase", "?"))) for e in events
                   if e.get("event") == "phase")
    out = []
    for i, (t, name) in enumerate(marks):
        if name != "end":
            out.append(PhaseSpan(name, t, marks[i + 1][0] if i + 1 < len(marks) else max(t_end, t)))
    return out


def error_stats(err: np.ndarray) -> ErrorStats | None:
    """Max |e_i| and RMS per axis of the (n, 3) errors [m]; None for no samples."""
    if len(err) == 0:
        return None
    return ErrorStats(np.max(np.abs(err), axis=0), np.sqrt(np.mean(err * err, axis=0)))


def jump_times(t: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Times [s] of the samples where h changed (none where h is NaN: a law without h)."""
    return t[1:][(h[1:] != h[:-1]) & np.isfinite(h[1:]) & np.isfinite(h[:-1])]


def hold_durations(t: np.ndarray) -> np.ndarray:
    """How long [s] each sample is held (zero-order hold): until the next; the last, not at all."""
    return np.append(np.diff(t), 0.0)


def share_at_limit(t: np.ndarray, x: np.ndarray, lower: np.ndarray,
                   upper: np.ndarray, tol: float = LIMIT_TOL) -> np.ndarray:
    """Per column of ``x`` (n, k): the share of time at or beyond ``lower`` or ``upper`` (k,),
    commands held until the next sample; then, as the last entry, the share with any column at a
    limit. NaN for fewer than two samples."""
    held = hold_durations(t)
    if held.sum() <= 0:
        return np.full(x.shape[1] + 1, np.nan)
    at = (x <= lower + tol) | (x >= upper - tol)
    per = held @ at / held.sum()
    return np.append(per, held @ at.any(axis=1) / held.sum())


def percentiles(x: np.ndarray, qs: tuple[float, ...]) -> list[float]:
    """Percentiles ``qs`` [%] of ``x`` (linear interpolation between order statistics)."""
    return [float(v) for v in np.percentile(x, qs)]


def frame_stats(t_capture: np.ndarray) -> dict[str, float | int]:
    """From the capture time [s] of the mocap frame each control step used: the number of
    distinct frames used, the longest time between them [s] and the steps that reused the
    previous step's frame (a dropout if mocap runs at least as fast as control)."""
    t_capture = t_capture[np.isfinite(t_capture)]
    used = np.unique(t_capture)
    return {"frames_used": len(used),
            "frame_gap_max_s": float(np.max(np.diff(used))) if len(used) > 1 else None,
            "stale_steps": int(np.sum(np.diff(t_capture) == 0))}


def sequence_losses(seq: np.ndarray) -> tuple[int, int]:
    """(lost, duplicates) from one source's 8-bit sequence numbers in arrival order."""
    gaps = np.diff(seq.astype(int)) % 256
    return int(np.sum(gaps[gaps > 0] - 1)), int(np.sum(gaps == 0))


def link_losses(tlog: Tlog) -> list[LinkLoss]:
    """Per (system, component): frames received and lost, in file order."""
    out = []
    for system, component in tlog.sources:
        idx, seq = [], []
        for m in tlog.messages.values():
            mine = (m.src_system == system) & (m.src_component == component)
            idx.append(m.index[mine])
            seq.append(m.seq[mine])
        order = np.argsort(np.concatenate(idx), kind="stable")
        ordered = np.concatenate(seq)[order]
        lost, dup = sequence_losses(ordered)
        out.append(LinkLoss(system, component, len(ordered), lost, dup))
    return out


def message_rates(tlog: Tlog) -> list[MessageRate]:
    """Per message type and source: count and mean rate (count - 1) / span [Hz]."""
    out = []
    for name in sorted(tlog.messages):
        m = tlog.messages[name]
        for system, component in sorted(set(zip(m.src_system.tolist(),
                                                m.src_component.tolist(), strict=True))):
            t = m.t[(m.src_system == system) & (m.src_component == component)]
            span = float(t[-1] - t[0])
            rate = (len(t) - 1) / span if len(t) > 1 and span > 0 else None
            out.append(MessageRate(name, system, component, len(t), rate))
    return out


def _floats(x: np.ndarray) -> list[float]:
    return [float(v) for v in x]


def run_metrics(run: Run) -> dict[str, object]:
    """Every metric of a run, JSON-ready. Keys shared with summary.json mean the same there;
    a metric the run holds no data for is left out (its reason is among ``notes``)."""
    m: dict[str, object] = {"run": str(run.path), "label": run.label}
    for key in ("level", "h0"):
        if key in run.summary:
            m[key] = run.summary[key]
    t = run.table.get("t", np.zeros(0))
    span = _span(run)
    if span is not None:
        m["t_start_s"], m["t_end_s"] = span
        m["duration_s"] = span[1] - span[0]
        m["phases"] = [{"phase": p.name, "start_s": p.start_s, "end_s": p.end_s,
                        "duration_s": p.duration_s} for p in phases(run.events, span[1])]
    m.update(_holdings(run))
    m.update(_tracking(run, t))
    m.update(_commands(run))
    m.update(_mocap(run))
    lat = signals.latency(run)
    if lat is not None:
        p50, p99 = percentiles(lat.values[:, 0], (50.0, 99.0))
        m["latency_p50_ms"], m["latency_p99_ms"] = 1e3 * p50, 1e3 * p99
        m["latency_max_ms"] = 1e3 * float(np.max(lat.values))
    if run.tlog is not None:
        m["link"] = [{"system": x.system, "component": x.component, "received": x.received,
                      "lost": x.lost, "duplicates": x.duplicates, "loss_share": x.loss_share}
                     for x in link_losses(run.tlog)]
        m["message_rates"] = [vars(x) for x in message_rates(run.tlog)]
        m["tlog_modes"] = [vars(x) for x in run.tlog.modes]
    if run.table:
        for kind in ("failsafe", "mode", "warning"):
            m[f"{kind}_events"] = [e for e in run.events if e.get("event") == kind]
    m["cut"] = bool(run.cuts)
    m["notes"] = [str(n) for n in run.notes]
    return m


def _span(run: Run) -> tuple[float, float] | None:
    t = run.table.get("t")
    if t is not None and len(t):
        return float(t[0]), float(t[-1])
    if run.tlog is not None and run.tlog.messages:
        ends = [(float(x.t[0]), float(x.t[-1])) for x in run.tlog.messages.values()]
        return min(a for a, _ in ends), max(b for _, b in ends)
    return None


def _tracking(run: Run, t: np.ndarray) -> dict[str, object]:
    m: dict[str, object] = {}
    err = signals.position_error(run)
    if err is None:
        return m
    tconv = convergence_time(t, np.linalg.norm(err.values, axis=1))
    m["convergence_time_s"] = tconv
    after = error_stats(err.values[t >= tconv]) if tconv is not None else None
    if after is not None:
        m["max_abs_err_after_convergence_m"] = _floats(after.max_abs_m)
        m["rms_err_after_convergence_xyz_m"] = _floats(after.rms_m)
    if run.has("h"):
        jumps = jump_times(t, run.table["h"])
        m["jump_times_s"] = _floats(jumps)
        m["jump_events"] = sum(1 for e in run.events if e.get("event") == "jump")
    if run.has("h", "eta1", "thrust_cmd_N", "q_w", "q_x", "q_y", "q_z"):
        q = np.stack([run.table[f"q_{a}"] for a in "wxyz"], axis=1)
        m.update(tracking_summary(t, run.xyz("p"), run.xyz("pd"), q, run.table["eta1"],
                                  run.table["thrust_cmd_N"], len(m["jump_times_s"]), SETTLE_S))
    return m


def _commands(run: Run) -> dict[str, object]:
    m: dict[str, object] = {}
    thrust = signals.thrust_command(run)
    if thrust is not None:
        if thrust.unit == "N":
            m["thrust_cmd_min_N"] = float(np.min(thrust.values))
            m["thrust_cmd_max_N"] = float(np.max(thrust.values))
        else:
            m["thrust_setpoint_min"] = float(np.min(thrust.values))
            m["thrust_setpoint_max"] = float(np.max(thrust.values))
        if thrust.upper is not None:
            m["thrust_at_limit_share"] = float(share_at_limit(
                thrust.t, thrust.values, thrust.lower, thrust.upper)[0])
    rates = signals.rate_command(run)
    if rates is not None:
        m["rate_cmd_max_abs_deg_s"] = _floats(np.degrees(np.max(np.abs(rates.values), axis=0)))
        if rates.upper is not None:
            share = share_at_limit(rates.t, rates.values, rates.lower, rates.upper)
            m["rate_cmd_at_limit_share_xyz"] = _floats(share[:3])
            m["rate_cmd_at_limit_share"] = float(share[3])
    for name in ("SET_ATTITUDE_TARGET", "ATTITUDE_TARGET"):
        if run.tlog is not None and name in run.tlog.messages:
            m[f"{name.lower()}_count"] = len(run.tlog.messages[name].t)
    return m


def _mocap(run: Run) -> dict[str, object]:
    s = run.summary
    m: dict[str, object] = {k: s[k] for k in ("mocap_rate_hz", "mocap_frames", "mocap_dropped",
                                              "missed_frames") if k in s}
    if "mocap_rate_hz" not in m and "mocap_frames" in s and s.get("duration_s"):
        m["mocap_rate_hz"] = s["mocap_frames"] / s["duration_s"]
    if run.has("t_capture_s"):
        m.update(frame_stats(run.table["t_capture_s"]))
    if run.table:
        rejected = [e for e in run.events if e.get("event") == "rejected"]
        m["rejected_frames"] = len(rejected)
        m["rejected_by_reason"] = dict(Counter(str(e.get("reason", "?")) for e in rejected))
    return m


def _holdings(run: Run) -> dict[str, object]:
    """Where attitude and position come from, and the box the position stayed in [m]."""
    m: dict[str, object] = {}
    att, pos = signals.euler_rpy(run), signals.position(run)
    if att is not None:
        m["attitude_source"] = f"{att.source} ({len(att.t)} samples)"
    if pos is not None:
        m["position_source"] = f"{pos.source} ({len(pos.t)} samples)"
        m["position_range_m"] = [[float(lo), float(hi)] for lo, hi in
                                 zip(pos.values.min(axis=0), pos.values.max(axis=0),
                                     strict=True)]
    return m
