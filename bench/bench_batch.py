"""The batched lockstep simulator: the paper's experiment (paper_yaw175_hpos, full level) flown
as one batch of N flights differing in their mocap seed (0 .. N-1).

``python -m bench.bench_batch [--flights N] [--seconds S] [--level L] [--workers W]`` prints
the wall time, the flights per second, the simulated seconds per wall second and, with one
worker, the simulator's own share (the wall time less the time spent in the batch controller's
``update``, timed around it); then the split of a second run (one worker) under cProfile
(plant, mocap, estimator, view and prediction, reference, controller, the rest: schedule,
command history, table), in seconds and as a share of the profiled run (cProfile inflates
Python-heavy parts more than numpy-heavy ones).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time
from collections.abc import Callable

from bench.table import Row, print_table
from gcs_hybrid.config import Config, load_config
from gcs_hybrid.control import batch_controller
from gcs_hybrid.sim.lockstep import simulate_batch

SCENARIO = "config/scenarios/paper_yaw175_hpos.yaml"
#: The parts of the time: (name, module path ending, function) of the function whose cumulative
#: time is that part's.
PARTS = (
    ("plant", "gcs_hybrid/sim/batch_dynamics.py", "advance"),
    ("mocap", "gcs_hybrid/sim/mocap.py", "capture_quaternion"),
    ("estimator", "gcs_hybrid/sim/lockstep.py", "_receive"),
    ("view and prediction", "gcs_hybrid/sim/lockstep.py", "_controller_views"),
    ("reference", "gcs_hybrid/sim/lockstep.py", "_references"),
    ("controller", "gcs_hybrid/control/batch_controller.py", "update"),
)


def configs(flights: int, seconds: float, level: str) -> list[Config]:
    return [load_config(SCENARIO, {"mocap.seed": seed, "sim.duration_s": seconds,
                                   "controller.level": level}) for seed in range(flights)]


def _split(profile: cProfile.Profile) -> tuple[float, dict[str, float]]:
    """(total [s], cumulative time [s] of each part) of a profiled simulate_batch."""
    stats = pstats.Stats(profile).stats  # type: ignore[attr-defined]
    parts = dict.fromkeys([name for name, _, _ in PARTS], 0.0)
    total = 0.0
    for (path, _, func), (_, _, _, cumtime, _) in stats.items():
        path = path.replace("\\", "/")
        if path.endswith("gcs_hybrid/sim/lockstep.py") and func == "simulate_batch":
            total += cumtime
        for name, module, function in PARTS:
            if path.endswith(module) and func == function:
                parts[name] += cumtime
    return total, parts


def _timed_run(cfgs: list[Config], workers: int) -> tuple[float, float]:
    """(wall time [s] of simulate_batch, of which in BatchHybridController.update [s]; the
    latter counted in this process only)."""
    cls = batch_controller.BatchHybridController
    update: Callable = cls.update
    spent = [0.0]

    def timed(self: object, *args: object) -> object:
        start = time.perf_counter()
        try:
            return update(self, *args)
        finally:
            spent[0] += time.perf_counter() - start

    cls.update = timed  # type: ignore[method-assign]
    try:
        start = time.perf_counter()
        simulate_batch(cfgs, workers=workers)
        return time.perf_counter() - start, spent[0]
    finally:
        cls.update = update  # type: ignore[method-assign]


def run(flights: int = 1000, seconds: float = 60.0, level: str = "full",
        profile: bool = True, workers: int = 1) -> list[Row]:
    cfgs = configs(flights, seconds, level)
    wall, in_controller = _timed_run(cfgs, workers)
    rows: list[Row] = [
        (f"{flights} x {seconds:g} s flights ({level}, {workers} worker(s)): wall", wall, "s",
         "<= 60" if (flights, seconds) == (1000, 60.0) else ""),
        ("flights per wall second", flights / wall, "1/s"),
        ("simulated seconds per wall second", flights * seconds / wall, "s/s"),
    ]
    if workers == 1:
        rows += [("  of the wall time, in the controller", in_controller, "s"),
                 ("  of the wall time, the simulator's own", wall - in_controller, "s")]
    if profile:
        prof = cProfile.Profile()
        prof.runcall(simulate_batch, cfgs)  # one process: the profile sees all of it
        total, parts = _split(prof)
        rest = total - sum(parts.values())
        rows.append(("profiled run: total", total, "s"))
        for name, value in (*parts.items(), ("the rest", rest)):
            rows.append((f"  {name}", value, f"s ({100.0 * value / total:.1f}%)"))
        own = total - parts["controller"]
        rows.append(("  simulator's own share (all but the controller)", own,
                     f"s ({100.0 * own / total:.1f}%)"))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flights", type=int, default=1000)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--level", choices=("full", "kinematic"), default="full")
    ap.add_argument("--workers", type=int, default=1, help="processes (simulate_batch workers)")
    ap.add_argument("--no-profile", action="store_true", help="skip the profiled second run")
    args = ap.parse_args()
    print_table(run(args.flights, args.seconds, args.level, not args.no_profile, args.workers),
                "batched lockstep simulator")


if __name__ == "__main__":
    main()
