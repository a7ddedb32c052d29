"""Fuzz in flight at scale: the paper's circle flown through a relay that sends 100,000 bad
datagrams to each of the ground station's link, its mocap port and the vehicle's link
(``tests/fuzz.py``), and among them 400 datagrams of 64 kB to each of the vehicle (3,119
HEARTBEATs each) and the mocap port (1,250 stale ATT_POS_MOCAP each), spread over ``spread``
seconds of the flight.

Reported: whether the flight converged without a failsafe, its RMS error and loop latency under
the fuzz, what each end counted as rejected (or cut short, a 64 kB datagram at the vehicle)
against what was sent, and the vehicle's physics deadline misses.

``python -m bench.bench_fuzz [--frames N] [--floods N] [--spread S]`` prints the table.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from bench.table import Row, print_table
from gcs_hybrid.config import load_config
from tests.fuzz import fly_fuzzed

SCENARIO = "config/scenarios/sitl_paper.yaml"


def run(frames: int = 100_000, spread_s: float = 40.0, floods: int = 400) -> list[Row]:
    cfg = load_config(SCENARIO, {"flight.duration_s": spread_s + 15.0, "flight.status_hz": 0.1})
    with tempfile.TemporaryDirectory() as tmp:
        f = fly_fuzzed(cfg, Path(tmp) / "run", frames, spread_s, timeout_s=spread_s + 90.0,
                       floods=floods)
    s, counts = f.summary, f.vehicle_counts
    ok = f.returncode == 0 and bool(s.get("converged")) and s.get("failsafes") == []
    tag = f"{frames} bad + {floods} 64 kB datagrams per port over {spread_s:g} s"
    rt = counts["realtime"]
    vehicle = counts["input"]
    return [(f"{tag}: flight converged, no failsafe", float(ok), "", ">= 1"),
            (f"{tag}: RMS error after 10 s", 1e3 * s.get("rms_err_after_10s_m", float("nan")),
             "mm", "<= 10"),
            (f"{tag}: GS latency p99", s.get("latency_p99_ms", float("nan")), "ms"),
            (f"{tag}: GS link, taken + rejected / arrived", (s.get("link_messages", 0) + sum(
                s.get("link_rejected", {}).values())) / (f.relay.to_gcs + f.relay.fuzz_to_gcs),
             "", ">= 1"),
            (f"{tag}: GS mocap, rejected / sent", sum(s.get("mocap_rejected", {}).values())
             / f.relay.fuzz_to_mocap, "", ">= 1"),
            (f"{tag}: vehicle, rejected or cut / sent",
             (vehicle["datagrams_rejected"] + vehicle["datagrams_cut"])
             / f.relay.fuzz_to_vehicle, "", ">= 1"),
            (f"{tag}: vehicle physics deadline misses", 100.0 * rt["deadline_misses"]
             / max(rt["steps"], 1), "% of steps", "<= 1")]


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=100_000)
    ap.add_argument("--spread", type=float, default=40.0)
    ap.add_argument("--floods", type=int, default=400)
    args = ap.parse_args()
    print_table(run(args.frames, args.spread, args.floods), "fuzz in flight")
