"""Controller update time per level: ``HybridController.update`` on the states of a real flight.

The states are those of a lockstep run of the paper's experiment (first 20 s: the yaw flip and the
convergence), replayed through a fresh controller; each call is timed on its own.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np

from bench.table import Row, print_table
from gcs_hybrid.config import Config, load_config
from gcs_hybrid.control.controller import HybridController
from gcs_hybrid.reference.trajectory import reference_from_config
from gcs_hybrid.rotations import quat_to_matrix
from gcs_hybrid.sim.lockstep import SimResult, simulate

SCENARIO = "config/scenarios/paper_yaw175_hpos.yaml"


def update_times(cfg: Config, res: SimResult) -> np.ndarray:
    """Wall time [s] of each ``HybridController.update`` of a fresh controller of ``cfg``
    replayed on the states the controller saw in the flight ``res`` (est_p, est_v, q, w)."""
    ref = reference_from_config(cfg)
    ctrl = HybridController(cfg)
    t, p, v = res.column("t"), res.quantity("est_p"), res.quantity("est_v")
    q, w = res.quantity("q"), res.quantity("w")
    out = np.empty(len(t))
    clock = time.perf_counter
    for i in range(len(t)):
        R, r = quat_to_matrix(q[i]), ref(t[i])
        start = clock()
        ctrl.update(t[i], p[i], v[i], R, w[i], r)
        out[i] = clock() - start
    return out


def _time_level(level: str) -> np.ndarray:
    cfg = load_config(SCENARIO, {"controller.level": level, "sim.duration_s": 20.0})
    return update_times(cfg, simulate(cfg))


def run() -> Iterator[Row]:
    for level, median, p99 in (("kinematic", 30, 100), ("full", 50, 150)):
        dt = _time_level(level) * 1e6
        yield (f"update ({level}), median", float(np.median(dt)), "us", f"<= {median}")
        yield (f"update ({level}), p99", float(np.percentile(dt, 99)), "us", f"<= {p99}")


if __name__ == "__main__":
    print_table(run(), "controller")
