"""The paper's experiment in lockstep simulation on the identified mQX model: 50 Hz control,
mocap at 100 Hz with 0.5 mm / 0.2 deg noise and 20 ms latency, 60 s, both levels; the tracking
error after 10 s (with and without the latency/lag compensation) and the simulation speed."""

from __future__ import annotations

from collections.abc import Iterator

from bench.table import Row, print_table
from gcs_hybrid.config import load_config
from gcs_hybrid.runlog.schema import CONTROL
from gcs_hybrid.runlog.summary import table_summary
from gcs_hybrid.sim.lockstep import simulate

SCENARIOS = ("paper_yaw175_hpos", "paper_yaw185_hneg")


def _flight(name: str, overrides: dict) -> tuple[dict, float]:
    cfg = load_config(f"config/scenarios/{name}.yaml", overrides)
    res = simulate(cfg)
    s = table_summary(CONTROL, res.table, res.jumps)
    return s, cfg.sim.duration_s / res.wall_s


def run() -> Iterator[Row]:
    for level in ("full", "kinematic"):
        for comp in (True, False):
            worst, speed = 0.0, []
            for name in SCENARIOS:
                s, rt = _flight(name, {"controller.level": level,
                                       "controller.compensate_latency": comp,
                                       "controller.compensate_lag": comp})
                worst = max(worst, max(s["max_abs_err_after_10s_m"]))
                speed.append(rt)
            tag = f"{level}, compensation {'on' if comp else 'off'}"
            yield (f"max |error| after 10 s ({tag})", 100.0 * worst, "cm")
            if comp:
                yield (f"speed, 60 s flight ({level})", min(speed), "x real time", ">= 100")


if __name__ == "__main__":
    print_table(run(), "paper experiment, lockstep")
