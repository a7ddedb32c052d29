"""Robust path lifting (Mayhew, Sanfelice, Teel 2013) and the hysteresis of h under noise."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_hybrid.config import config_from_dict
from gcs_hybrid.control.controller import HybridController
from gcs_hybrid.control.path_lifting import lift
from gcs_hybrid.reference.trajectory import Hover
from gcs_hybrid.rotations import quat_from_axis_angle, quat_to_matrix, rot_z

NOISE_RAD = np.radians(0.2)


def _noisy(R: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return R @ quat_to_matrix(quat_from_axis_angle(rng.normal(scale=NOISE_RAD, size=3)))


def test_lift_is_continuous_through_720_degrees_at_50_hz_with_noise():
    rng = np.random.default_rng(3)
    axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    angles = np.linspace(0.0, 4.0 * np.pi, 50 * 8 + 1)  # 90 deg/s for 8 s, sampled at 50 Hz
    q_hat = None
    lifted = []
    for theta in angles:
        q1, q_hat = lift(q_hat, _noisy(quat_to_matrix(quat_from_axis_angle(theta * axis)), rng),
                         alpha=0.5)
        lifted.append(q1)
    lifted = np.array(lifted)
    steps = np.linalg.norm(np.diff(lifted, axis=0), axis=1)
    assert steps.max() < 0.03  # 1.8 deg per sample is 0.016 in quaternion distance
    # The lift follows the rotation's own quaternion path: -q after 360 deg, +q after 720 deg.
    assert lifted[len(angles) // 2] @ lifted[0] == pytest.approx(-1.0, abs=1e-3)
    assert lifted[-1] @ lifted[0] == pytest.approx(1.0, abs=1e-3)


def test_canonical_sign_flips_where_the_lift_does_not():
    """The plain (eta >= 0) quaternion jumps at 180 deg; the lift does not."""
    q_hat = None
    signs = []
    for theta in np.linspace(0.0, 2.0 * np.pi, 101):
        q1, q_hat = lift(q_hat, rot_z(theta), alpha=0.5)
        signs.append(np.sign(q1[0]) if abs(q1[0]) > 1e-9 else 0.0)
    assert signs[0] == 1.0 and signs[-1] == -1.0


@pytest.mark.parametrize("level", ["kinematic", "full"])
@pytest.mark.parametrize("eta_hold", [0.0, 0.3])
def test_h_jumps_at_most_once_with_the_error_held_near_180_deg(level, eta_hold):
    """Hover at the reference with the yaw error held at 180 deg (eta1 = 0) and at the edge of the
    hysteresis (h eta1 = -delta), under 0.2 deg noise, for 20 s at 50 Hz."""
    cfg = config_from_dict({}, {"controller.level": level, "controller.h0": -1})
    ctrl = HybridController(cfg)
    ref = Hover(np.array([0.0, 0.0, -1.0]))
    rng = np.random.default_rng(5)
    yaw = 2.0 * np.arccos(eta_hold)  # the error whose canonical quaternion has eta1 = eta_hold
    for k in range(1000):
        t = k / 50.0
        R = _noisy(rot_z(yaw), rng)
        ctrl.update(t, ref(t).p, np.zeros(3), R, np.zeros(3), ref(t))
    assert ctrl.state.jumps <= 1
