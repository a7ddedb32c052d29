"""Fig. 2 and Fig. 3 behaviour on the identified mQX model (lockstep, 50 Hz control, emulated
mocap with 0.5 mm / 0.2 deg noise and 20 ms latency): from about 175 deg and 185 deg of yaw error,
h0 = +1 and h0 = -1 turn the vehicle in opposite directions, and all four runs converge to the
circle of eq. (57) with the paper's 10 cm bound after 10 s."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_hybrid.config import load_config
from gcs_hybrid.runlog.schema import CONTROL
from gcs_hybrid.runlog.summary import table_summary
from gcs_hybrid.sim.lockstep import simulate

DURATION_S = 25.0


def _run(yaw: int, h: str, level: str) -> dict:
    cfg = load_config(f"config/scenarios/paper_yaw{yaw}_h{h}.yaml",
                      {"sim.duration_s": DURATION_S, "controller.level": level})
    res = simulate(cfg)
    return table_summary(CONTROL, res.table, res.jumps)


@pytest.mark.parametrize("level", ["full", "kinematic"])
@pytest.mark.parametrize("yaw", [175, 185])
def test_h0_decides_the_direction_of_the_yaw_correction_and_both_converge(yaw, level):
    pos, neg = _run(yaw, "pos", level), _run(yaw, "neg", level)
    assert pos["converged"] and neg["converged"]
    # Opposite directions, each the short (~175 deg) or the long (~185 deg) way round.
    assert np.sign(pos["yaw_travel_deg"]) == -np.sign(neg["yaw_travel_deg"])
    travels = sorted(abs(s["yaw_travel_deg"]) for s in (pos, neg))
    assert travels == pytest.approx([175.0, 185.0], abs=3.0)
    for s in (pos, neg):
        assert max(s["max_abs_err_after_10s_m"]) < 0.10  # the paper's real-flight bound
        assert s["jumps"] == 0  # |eta1| = 0.044 < delta: h0 decides, no jump is needed
