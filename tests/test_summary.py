"""Tracking figures come out exactly on synthetic runs with known errors."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_hybrid.rotations import quat_from_axis_angle
from gcs_hybrid.runlog.summary import tracking_summary


def _run(err_late: np.ndarray, yaw_rate: float = 0.0):
    t = np.arange(0.0, 30.0 + 1e-9, 0.02)
    pd = np.stack([np.sin(t), np.cos(t), -np.ones_like(t)], axis=1)
    err = np.where((t >= 10.0)[:, None], err_late, [[1.0, -2.0, 0.5]])
    q = np.array([quat_from_axis_angle([0.0, 0.0, yaw_rate * ti]) for ti in t])
    eta1 = np.ones_like(t)
    thrust = 0.7 + 0.1 * np.sin(t)
    return t, pd + err, pd, q, eta1, thrust


def test_errors_after_10_s_per_axis_and_rms():
    t, p, pd, q, eta1, thrust = _run(np.array([0.03, -0.04, 0.0]))
    s = tracking_summary(t, p, pd, q, eta1, thrust, jumps=2)
    assert s["max_abs_err_after_10s_m"] == pytest.approx([0.03, 0.04, 0.0])
    assert s["rms_err_after_10s_m"] == pytest.approx(0.05)
    assert s["rms_err_after_10s_xyz_m"] == pytest.approx([0.03, 0.04, 0.0])
    assert s["jumps"] == 2
    assert s["converged"] is True
    assert s["thrust_cmd_min_N"] == pytest.approx(0.6, abs=1e-4)
    assert s["thrust_cmd_max_N"] == pytest.approx(0.8, abs=1e-4)


def test_a_flight_that_ended_before_its_trajectory_is_summarised_not_converged():
    """A failsafe in the takeoff: no sample of the trajectory (its summary must not crash)."""
    none = np.zeros((0, 3))
    s = tracking_summary(np.zeros(0), none, none, np.zeros((0, 4)), np.zeros(0), np.zeros(0), 0)
    assert s["converged"] is False and s["convergence_time_s"] is None
    assert np.isnan(s["rms_err_after_10s_m"]) and np.isnan(s["thrust_cmd_min_N"])
    assert s["duration_s"] == 0.0 and s["yaw_travel_deg"] == 0.0


def test_an_error_over_10_cm_at_the_end_is_not_converged():
    t, p, pd, q, eta1, thrust = _run(np.array([0.0, 0.12, 0.0]))
    assert tracking_summary(t, p, pd, q, eta1, thrust, 0)["converged"] is False
    eta1[-1] = 0.9
    t, p, pd, q, _, thrust = _run(np.zeros(3))
    assert tracking_summary(t, p, pd, q, eta1, thrust, 0)["converged"] is False


@pytest.mark.parametrize("rate", [0.3, -0.25])
def test_yaw_travel_is_the_signed_unwrapped_rotation_over_the_first_10_s(rate):
    t, p, pd, q, eta1, thrust = _run(np.zeros(3), yaw_rate=rate)
    s = tracking_summary(t, p, pd, q, eta1, thrust, 0)
    assert s["yaw_travel_deg"] == pytest.approx(np.degrees(10.0 * rate), abs=1e-6)
