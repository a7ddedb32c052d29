"""Ground-station loop latency in SITL: mocap frame received -> SET_ATTITUDE_TARGET sent, p50 and
p99; missed frames (received but never processed) and late frames (that waited behind another),
over a 60 s flight of the paper's experiment at 100 Hz and at 500 Hz mocap. ``--seconds S``
shortens the flights."""

from __future__ import annotations

import argparse
import io
import tempfile
from pathlib import Path

from bench.table import Row, print_table
from gcs_hybrid.config import load_config
from gcs_hybrid.flight.sitl import run_sitl

SCENARIO = "config/scenarios/sitl_paper.yaml"


def run(seconds: float = 60.0) -> list[Row]:
    rows: list[Row] = []
    for rate in (100.0, 500.0):
        cfg = load_config(SCENARIO, {"mocap.rate_hz": rate, "flight.duration_s": seconds,
                                     "flight.status_hz": 0.2})
        with tempfile.TemporaryDirectory() as tmp:
            s = run_sitl(cfg, Path(tmp), io.StringIO(), realtime=True)
        tag = f"mocap {rate:g} Hz, {seconds:g} s flight"
        rows += [(f"{tag}: latency p50", s["latency_p50_ms"], "ms", "<= 1"),
                 (f"{tag}: latency p99", s["latency_p99_ms"], "ms", "<= 2"),
                 (f"{tag}: missed frames", float(s["missed_frames"]), "", "<= 0"),
                 (f"{tag}: late frames", float(s["late_frames"]), ""),
                 (f"{tag}: max |error| after 10 s", 100 * max(s["max_abs_err_after_10s_m"]),
                  "cm")]
    return rows


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    print_table(run(ap.parse_args().seconds), "ground station in SITL")
