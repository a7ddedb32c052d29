"""Soak: one long SITL flight of the paper's circle (default 30 minutes), the ground station in
this process and the vehicle in its own.

Every ``SAMPLE_S`` the resident set size of both processes is read from ``/proc``; after the
flight the ground station's ``control.csv`` gives, per minute of the circle, the RMS tracking
error and the p99 of the frame-to-setpoint delay (``t_send_s - t_receive_s`` of the newest frame).
Reported: RSS at the start and the end of the circle for both processes, and the first and last
minute's RMS error and delay, so that growth of memory, latency or error shows as a difference.

``python -m bench.bench_soak [--minutes M]`` prints the table.
"""

from __future__ import annotations

import argparse
import io
import os
import tempfile
import threading
from pathlib import Path

import numpy as np

from bench.table import Row, print_table
from gcs_hybrid.config import load_config
from gcs_hybrid.flight.sitl import run_sitl
from gcs_hybrid.runlog.schema import CONTROL

SCENARIO = "config/scenarios/sitl_paper.yaml"
SAMPLE_S = 5.0
#: The first minutes after the takeoff are left out of the minute statistics: the paper's
#: experiment converges within them (175 deg of yaw, 1 m of position).
SETTLE_S = 60.0
#: The emulated battery's capacity [mAh] for the soak: the mQX's 200 mAh lasts about 6 min in
#: the air and would end the flight by the low-battery failsafe; this lasts 5 h.
SOAK_BATTERY_MAH = 10000.0


def rss_mb(pid: int) -> float | None:
    """Resident set size of process ``pid`` [MB], None if it is gone."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    for line in text.splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return None


def plant_pid() -> int | None:
    """The pid of this process's ``sitl_plant`` child, if it runs."""
    me = os.getpid()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == me and b"sitl_plant" in cmdline:
            return int(entry.name)
    return None


class RssSampler(threading.Thread):
    """Samples (t [s since start], GS RSS, plant RSS) every ``SAMPLE_S`` until stopped."""

    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.samples: list[tuple[float, float | None, float | None]] = []
        self._done = threading.Event()

    def run(self) -> None:
        t = 0.0
        pid = None
        while not self._done.wait(SAMPLE_S if self.samples else 0.0):
            pid = pid or plant_pid()
            self.samples.append((t, rss_mb(os.getpid()), rss_mb(pid) if pid else None))
            t += SAMPLE_S

    def stop(self) -> None:
        self._done.set()
        self.join()


def minute_figures(table: np.ndarray, t0: float, t1: float) -> list[tuple[float, float]]:
    """Per whole minute in [t0, t1) of run time: (RMS error [m], p99 delay [s])."""
    t = CONTROL.column(table, "t")
    err = np.linalg.norm(CONTROL.quantity(table, "p") - CONTROL.quantity(table, "pd"), axis=1)
    delay = CONTROL.column(table, "t_send_s") - CONTROL.column(table, "t_receive_s")
    out = []
    for start in np.arange(t0, t1 - 60.0 + 1e-9, 60.0):
        m = (t >= start) & (t < start + 60.0)
        out.append((float(np.sqrt(np.mean(err[m] ** 2))), float(np.percentile(delay[m], 99))))
    return out


def _steady_rss(samples: list[tuple[float, float | None, float | None]], t0: float, t1: float,
                which: int) -> tuple[float, float]:
    """RSS [MB] of one process at the start and at the end of [t0, t1] (run time)."""
    inside = [s[which] for s in samples if t0 <= s[0] <= t1 and s[which] is not None]
    return (inside[0], inside[-1]) if inside else (float("nan"), float("nan"))


def run(minutes: float = 30.0) -> list[Row]:
    seconds = 60.0 * minutes
    cfg = load_config(SCENARIO, {"flight.duration_s": seconds, "flight.status_hz": 0.1,
                                 "plant.battery.capacity_mah": SOAK_BATTERY_MAH})
    sampler = RssSampler()
    with tempfile.TemporaryDirectory() as tmp:
        sampler.start()
        try:
            run_sitl(cfg, Path(tmp), io.StringIO(), realtime=True)
        finally:
            sampler.stop()
        table = np.loadtxt(Path(tmp) / "control.csv", delimiter=",", skiprows=1, ndmin=2)
    # The first control row is the takeoff's start; the circle begins one takeoff blend later.
    t_circle = float(CONTROL.column(table, "t")[0]) + cfg.trajectory.takeoff_s
    t0, t1 = t_circle + SETTLE_S, t_circle + seconds
    minutes_ = minute_figures(table, t0, t1)
    tag = f"{minutes:g} min flight"
    rows: list[Row] = []
    for name, which in (("ground station", 1), ("vehicle", 2)):
        start, end = _steady_rss(sampler.samples, t0, t1, which)
        rows += [(f"{tag}: {name} RSS at start", start, "MB"),
                 (f"{tag}: {name} RSS growth to the end", end - start, "MB", "<= 5")]
    if minutes_:
        (e0, d0), (e1, d1) = minutes_[0], minutes_[-1]
        rows += [(f"{tag}: RMS error, first minute", 1e3 * e0, "mm"),
                 (f"{tag}: RMS error, last minute", 1e3 * e1, "mm", "<= 10"),
                 (f"{tag}: p99 frame-to-setpoint delay, first minute", 1e3 * d0, "ms"),
                 (f"{tag}: p99 frame-to-setpoint delay, last minute", 1e3 * d1, "ms",
                  f"<= {1e3 * d0 + 1.0:.1f}")]
    return rows


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=30.0)
    print_table(run(ap.parse_args().minutes), "soak")
