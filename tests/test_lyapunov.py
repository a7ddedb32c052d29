"""Nominal model: V1 (kinematic level) and V2 (full level, torque plant) never increase along
flows beyond integration error, and no jump of h increases them (NOTES.md, "Checks that decide").

Initial states: attitude uniform on SO(3), plus starts with the attitude error near 180 deg and
upside down; the controller's z, b1, b2 random and nonzero (b1, b2 != b, so the estimate errors
count); b constant and nonzero; the reference is the paper's circle with a turning R_d. The
pointwise identity dV/dt = prediction is tests/test_lyapunov_rate.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from gcs_hybrid.config import config_from_dict
from gcs_hybrid.control.params import ControlParams
from gcs_hybrid.reference.trajectory import Circle
from gcs_hybrid.rotations import quat_from_axis_angle, quat_from_matrix, random_rotation
from tests.closed_loop import start

REF = Circle(1.0, 1.0 / (2.0 * np.pi), 1.0, yaw=0.2, yaw_rate=0.3)
N_STATES = 50
DT = 2e-3
STEPS = 150


def _initial_attitudes(rng: np.random.Generator) -> list[tuple[np.ndarray, int]]:
    """(q, h0): uniform ones with a random h0; yaw errors within 10 deg of 180 and upside-down
    starts (roll near 180 deg); and errors under 90 deg with h0 = -1, which start in the jump set
    (h eta1 <= -delta with the lift's eta1 >= 0)."""
    out = [(quat_from_matrix(random_rotation(rng)), int(rng.choice([-1, 1])))
           for _ in range(N_STATES - 30)]
    for _ in range(10):
        yaw = REF.yaw + np.pi + rng.uniform(-0.17, 0.17)
        out.append((quat_from_axis_angle([0.0, 0.0, yaw]), int(rng.choice([-1, 1]))))
    for _ in range(10):
        roll_pitch = [np.pi + rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), 0.0]
        out.append((quat_from_axis_angle(roll_pitch), int(rng.choice([-1, 1]))))
    for _ in range(10):
        axis = rng.normal(size=3)
        out.append((quat_from_axis_angle(axis / np.linalg.norm(axis) * rng.uniform(0, 1.5)), -1))
    return out


@pytest.mark.parametrize("level", ["kinematic", "full"])
def test_lyapunov_function_never_increases(level):
    cfg = config_from_dict({}, {"controller.level": level, "controller.compensate_lag": False})
    P = ControlParams.from_config(cfg)
    rng = np.random.default_rng(7 if level == "full" else 8)
    b = np.array([0.3, -0.2, 0.4])
    jumps = 0
    worst_rise = -np.inf
    for q, h0 in _initial_attitudes(rng):
        z, b1, b2 = rng.normal(scale=0.5, size=(3, 3))
        loop = start(P, REF, b, p=REF(0.0).p + rng.uniform(-2, 2, 3), v=rng.uniform(-1.5, 1.5, 3),
                     q=q, w=rng.normal(scale=1.0, size=3) if level == "full" else np.zeros(3),
                     h0=h0, z=z, b1=b1, b2=b2)
        ev, change = loop.settle()
        v_prev = loop.lyapunov(loop.t, loop.X, ev)
        for _ in range(STEPS):
            if change is not None:
                jumps += 1
                assert change <= -4.0 * P.k * P.delta + 1e-9, "a jump raised V"
            loop.step(DT)
            ev, change = loop.settle()
            v_now = loop.lyapunov(loop.t, loop.X, ev) - (change or 0.0)
            worst_rise = max(worst_rise, (v_now - v_prev) / max(1.0, v_prev))
            v_prev = v_now + (change or 0.0)
    assert worst_rise < 1e-7, f"V rose by {worst_rise:.2e} (relative) along a flow"
    assert jumps >= 10, "the near-180-deg starts should have exercised the jump rule"

