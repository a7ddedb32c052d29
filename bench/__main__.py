"""``python -m bench`` (or ``make bench``): every benchmark, one table each."""

from __future__ import annotations

from . import bench_controller, bench_ground_station, bench_lockstep, bench_plant, bench_sitl
from .table import print_table

for title, module in (("paper experiment, lockstep", bench_lockstep),
                      ("controller", bench_controller), ("plant", bench_plant),
                      ("SITL vehicle, real time", bench_sitl),
                      ("ground station in SITL", bench_ground_station)):
    print_table(module.run(), title)
