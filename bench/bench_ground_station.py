"""Ground-station loop latency in SITL: mocap frame received -> SET_ATTITUDE_TARGET sent, p50 and
p99; missed frames (received but never processed) and late frames (that waited behind another),
over a 60 s flight of the paper's experiment at 100 Hz and at 500 Hz mocap. ``--seconds S``
shortens the flights."""

from __future__ import annotations

import argparse
import io
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from bench.table import Row, print_table
from gcs_hybrid.config import load_config
from gcs_hybrid.flight.sitl import run_sitl

SCENARIO = "config/scenarios/sitl_paper.yaml"
RATES_HZ = (100.0, 500.0)  #: the mocap rates flown


def fly(rate_hz: float, seconds: float) -> dict:
    """The summary of one real-time SITL flight at mocap ``rate_hz`` with ``seconds`` of
    circle."""
    cfg = load_config(SCENARIO, {"mocap.rate_hz": rate_hz, "flight.duration_s": seconds,
                                 "flight.status_hz": 0.2})
    with tempfile.TemporaryDirectory() as tmp:
        return run_sitl(cfg, Path(tmp), io.StringIO(), realtime=True)


def flight_tag(rate_hz: float, seconds: float) -> str:
    return f"mocap {rate_hz:g} Hz, {seconds:g} s flight"


def run(seconds: float = 60.0, flight: Callable[[float, float], dict] = fly) -> Iterator[Row]:
    """The rows of each rate's flight (``flight(rate, seconds)``: its summary) as it lands."""
    for rate in RATES_HZ:
        s = flight(rate, seconds)
        tag = flight_tag(rate, seconds)
        yield from [(f"{tag}: latency p50", s["latency_p50_ms"], "ms", "<= 1"),
                    (f"{tag}: latency p99", s["latency_p99_ms"], "ms", "<= 2"),
                    (f"{tag}: missed frames", float(s["missed_frames"]), "", "<= 0"),
                    (f"{tag}: late frames", float(s["late_frames"]), ""),
                    (f"{tag}: max |error| after 10 s", 100 * max(s["max_abs_err_after_10s_m"]),
                     "cm")]


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    print_table(run(ap.parse_args().seconds), "ground station in SITL")
