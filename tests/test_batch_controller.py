"""Flight i of a BatchHybridController gives the commands of a HybridController of the same
config for the same times and states, with gains, h0, the full level's jump rule and update times
differing per flight."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_hybrid.config import JUMP_RULES, config_from_dict
from gcs_hybrid.control.batch_controller import BatchHybridController
from gcs_hybrid.control.controller import HybridController
from gcs_hybrid.reference.trajectory import ReferenceSample
from gcs_hybrid.rotations import random_rotation
from tests.randomstates import random_reference

N = 6


def _configs(level: str) -> list:
    rng = np.random.default_rng(5)
    return [config_from_dict({}, {
        "controller.level": level, "controller.h0": int(rng.choice([-1, 1])),
        "gains.kq": float(rng.uniform(2, 6)), "gains.kw": float(rng.uniform(10, 40)),
        "gains.delta": float(rng.uniform(0.1, 0.5)),
        "gains.jump_rule": JUMP_RULES[i % 4], "gains.jump_v2_bound": float(rng.uniform(0, 20)),
        "vehicle.mass_kg": float(rng.uniform(0.05, 0.1)),
        "controller.compensate_lag": bool(i % 2)}) for i in range(N)]


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.parametrize("level", ["kinematic", "full"])
def test_each_flight_of_a_batch_is_the_single_controller(level, compiled):
    """Compiled (one call for the batch, one per single update), and on the Python paths."""
    cfgs = _configs(level)
    batch = BatchHybridController(cfgs, compiled=compiled)
    singles = [HybridController(c, compiled=compiled) for c in cfgs]
    assert all(s.compiled == compiled for s in singles)
    rng = np.random.default_rng(6)
    t = np.zeros(N)
    jumps = 0
    for _ in range(40):
        active = rng.uniform(size=N) < 0.7
        t = t + np.where(active, rng.uniform(0.005, 0.03, N), 0.0)
        refs = [random_reference(rng) for _ in range(N)]
        ref = ReferenceSample(t, *(np.array([getattr(r, f) for r in refs])
                               for f in ("p", "v", "a", "j", "s", "R", "w", "wdot")))
        p, v, w = rng.normal(size=(3, N, 3))
        R = np.array([random_rotation(rng) for _ in range(N)])
        cmd = batch.update(t, p, v, R, w, ref, active)
        for i in np.flatnonzero(active):
            one = singles[i].update(t[i], p[i], v[i], R[i], w[i], refs[i])
            assert cmd.thrust[i] == pytest.approx(one.thrust, rel=1e-12)
            np.testing.assert_allclose(cmd.body_rates[i], one.body_rates, rtol=1e-12, atol=1e-12)
            if level == "full":
                np.testing.assert_allclose(cmd.torque[i], one.torque, rtol=1e-12, atol=1e-15)
            st = singles[i].state
            assert batch.h[i] == st.h and batch.jumps[i] == st.jumps
            assert cmd.jumped[i] == singles[i].last.jumped
            np.testing.assert_allclose(batch.zb[i], np.concatenate((st.z, st.b1, st.b2)),
                                       rtol=1e-12, atol=1e-12)
            jumps += int(cmd.jumped[i])
    assert jumps >= 3, "random states should exercise the jump rule"


def test_a_batch_refuses_mixed_levels_and_times_that_do_not_advance():
    cfgs = _configs("full")
    with pytest.raises(ValueError, match="controller.level"):
        BatchHybridController([cfgs[0], _configs("kinematic")[0]])
    batch = BatchHybridController(cfgs[:2])
    ref = ReferenceSample(np.zeros(2), *(np.zeros((2, 3)),) * 5, np.array([np.eye(3)] * 2),
                         np.zeros((2, 3)), np.zeros((2, 3)))
    state = (np.zeros((2, 3)), np.zeros((2, 3)), np.array([np.eye(3)] * 2), np.zeros((2, 3)))
    batch.update(np.array([1.0, 1.0]), *state, ref)
    with pytest.raises(ValueError, match="flight 1: expected a time after"):
        batch.update(np.array([1.1, 1.0]), *state, ref)
