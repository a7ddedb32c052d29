"""The SITL flight in simulated time against ``gcs-hybrid sim``, side by side in one run: the
paper's experiment (config/scenarios/sitl_paper.yaml: takeoff, the 60 s circle, landing) flown
over UDP MAVLink by the ground station in lockstep with the SITL vehicle, and the same scenario
in the in-process lockstep simulation; their wall times, the flight's realtime factor and the
ratio of the two (the issue's targets: >= 10x real time, <= 2x the simulation's wall time)."""

from __future__ import annotations

import io
import tempfile
from pathlib import Path

from bench.table import Row, print_table
from gcs_hybrid.clock.wall import Stopwatch
from gcs_hybrid.config import Config, load_config
from gcs_hybrid.flight.flight import flight_config
from gcs_hybrid.flight.sitl import run_sitl
from gcs_hybrid.sim.lockstep import simulate

SCENARIO = "config/scenarios/sitl_paper.yaml"


def fly(cfg: Config) -> tuple[float, float]:
    """(wall time [s], realtime factor) of one SITL flight of ``cfg`` in simulated time."""
    with tempfile.TemporaryDirectory() as tmp:
        watch = Stopwatch()
        summary = run_sitl(cfg, Path(tmp), io.StringIO())
        return watch.elapsed(), summary["realtime_factor"]


def run(runs: int = 2) -> list[Row]:
    cfg = load_config(SCENARIO)
    flown = flight_config(cfg)
    best_sitl, best_sim, factor, simulated_s = float("inf"), float("inf"), 0.0, 0.0
    for _ in range(runs):  # alternated, the best of each: the machine's load varies
        wall, flight_factor = fly(cfg)
        if wall < best_sitl:
            best_sitl, factor = wall, flight_factor
            simulated_s = wall * factor
        # The simulation flies the same span of trajectory (takeoff blend, circle, landing).
        sim_cfg = flown.replace({"sim.duration_s": flown.trajectory.land_at_s
                                 + flown.trajectory.landing_s})
        watch = Stopwatch()
        simulate(sim_cfg)
        best_sim = min(best_sim, watch.elapsed())
    return [("flight, simulated time", factor, "x real time", ">= 10"),
            ("flight wall time", best_sitl, "s"),
            (f"gcs-hybrid sim wall time ({sim_cfg.sim.duration_s:g} s)", best_sim, "s"),
            ("flight / sim wall time", best_sitl / best_sim, "ratio", "<= 2"),
            ("flight's simulated span", simulated_s, "s")]


if __name__ == "__main__":
    print_table(run(), "SITL in simulated time vs gcs-hybrid sim")
