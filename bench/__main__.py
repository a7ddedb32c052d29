"""``python -m bench`` (or ``make bench``): every benchmark, in one table.

``--quick`` shortens the real-time flights (20 s instead of 60 s) and the soak (3 minutes instead
of 30)."""

from __future__ import annotations

import argparse

from bench import (
    bench_batch,
    bench_controller,
    bench_fuzz,
    bench_ground_station,
    bench_link,
    bench_lockstep,
    bench_plant,
    bench_sitl,
    bench_sitl_simulated,
    bench_soak,
    bench_startup,
    bench_sweep,
    bench_vehicle_step,
)
from bench.table import Row, print_table


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m bench")
    ap.add_argument("--quick", action="store_true",
                    help="20 s real-time flights, a 3 minute soak")
    quick = ap.parse_args().quick
    seconds, soak_minutes = (20.0, 3.0) if quick else (60.0, 30.0)
    rows: list[Row] = []
    for section, run in (("controller", bench_controller.run),
                         ("lockstep", bench_lockstep.run),
                         ("batched lockstep", lambda: bench_batch.run(profile=False)),
                         ("sweep", bench_sweep.run),
                         ("plant", bench_plant.run),
                         ("frame reader", bench_link.run),
                         ("cold start", bench_startup.run),
                         ("SITL vehicle step", bench_vehicle_step.run),
                         ("SITL in simulated time", bench_sitl_simulated.run),
                         ("SITL vehicle", lambda: bench_sitl.run(seconds)),
                         ("ground station", lambda: bench_ground_station.run(seconds)),
                         ("fuzz", bench_fuzz.run),
                         ("soak", lambda: bench_soak.run(soak_minutes))):
        rows += [(f"{section}: {row[0]}", *row[1:]) for row in run()]
    print_table(rows)


main()
