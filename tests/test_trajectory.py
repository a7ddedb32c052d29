"""Specification of the reference trajectories (gcs_hybrid.reference.trajectory)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_hybrid.config import config_from_dict
from gcs_hybrid.reference.trajectory import (
    Circle,
    FigureEight,
    Hover,
    Landing,
    Takeoff,
    acceleration_bound,
    reference_from_config,
    smoothstep_jet,
)
from gcs_hybrid.rotations import rot_z, skew

PAPER_CIRCLE = Circle(1.0, 1.0 / (2.0 * math.pi), 1.0)  # eq. (57): a = 1 m, nu0 = 1/(2 pi), h0 = 1
FLOOR = (0.3, -0.2, 0.0)

REFERENCES = {
    "hover": Hover((1.0, -2.0, -1.5), yaw=0.3, yaw_rate=0.2, start_s=1.0),
    "circle": PAPER_CIRCLE,
    "circle_shifted": Circle(0.7, 0.4, 2.0, (0.5, -1.0), yaw=1.0, yaw_rate=-0.5, start_s=2.5),
    "figure8": FigureEight(1.2, 0.25, 1.0, (0.2, 0.1), yaw=-0.4, yaw_rate=0.3),
    "takeoff": Takeoff(PAPER_CIRCLE, FLOOR, 4.0),
    "landing": Landing(PAPER_CIRCLE, 6.0, 3.0),
    "takeoff_landing": Landing(Takeoff(Circle(0.8, 0.2, 1.2, yaw_rate=0.4), FLOOR, 3.0), 7.0, 4.0),
    "landing_floor_up": Landing(PAPER_CIRCLE, 6.0, 3.0, floor_z_m=-0.06),  # a pivot 6 cm up
}
T_RANGE = (-2.0, 14.0)  # covers every switch time of the blends above
H = 1e-4  # central-difference step [s]


def _levels(ref, t):
    sample = ref(t)
    return [sample.p, sample.v, sample.a, sample.j, sample.s]


def _random_times(n=120, seed=0):
    return np.random.default_rng(seed).uniform(*T_RANGE, size=n)


@pytest.mark.parametrize("name", REFERENCES)
def test_each_derivative_is_the_central_difference_of_the_one_below(name):
    ref = REFERENCES[name]
    for t in _random_times():
        lo, mid, hi = _levels(ref, t - H), _levels(ref, t), _levels(ref, t + H)
        for n in range(4):
            numeric = (hi[n] - lo[n]) / (2.0 * H)
            scale = max(1.0, np.abs(mid[n + 1]).max())
            np.testing.assert_allclose(numeric, mid[n + 1], atol=1e-5 * scale,
                                       err_msg=f"{name}: derivative {n + 1} at t = {t}")


@pytest.mark.parametrize("name", REFERENCES)
def test_attitude_reference_obeys_Rdot_equals_R_S_w(name):
    ref = REFERENCES[name]
    for t in _random_times(seed=1):
        lo, mid, hi = ref(t - H), ref(t), ref(t + H)
        np.testing.assert_allclose((hi.R - lo.R) / (2.0 * H), mid.R @ skew(mid.w), atol=1e-6)
        np.testing.assert_allclose((hi.w - lo.w) / (2.0 * H), mid.wdot, atol=1e-6)
        np.testing.assert_allclose(mid.R.T @ mid.R, np.eye(3), atol=1e-12)


@given(a=st.floats(0.1, 3.0), nu0=st.floats(0.01, 1.0), h0=st.floats(0.0, 3.0),
       cx=st.floats(-5, 5), cy=st.floats(-5, 5), t=st.floats(-100, 100))
@settings(max_examples=60, deadline=None)
def test_circle_is_eq_57(a, nu0, h0, cx, cy, t):
    ref = Circle(a, nu0, h0, (cx, cy))
    w = 2.0 * math.pi * nu0
    expected = [cx + a * math.sin(w * t), cy + a * math.cos(w * t), -h0]
    np.testing.assert_allclose(ref(t).p, expected, atol=1e-9)
    np.testing.assert_allclose(ref(t).R, np.eye(3))


@given(a=st.floats(0.1, 3.0), nu0=st.floats(0.01, 1.0), h0=st.floats(0.0, 3.0))
def test_circle_known_points(a, nu0, h0):
    ref = Circle(a, nu0, h0)
    w = 2.0 * math.pi * nu0
    start = ref(0.0)
    np.testing.assert_allclose(start.p, [0.0, a, -h0], atol=1e-12)
    np.testing.assert_allclose(start.v, [a * w, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(start.a, [0.0, -a * w**2, 0.0], atol=1e-12)
    quarter = ref(1.0 / (4.0 * nu0))
    np.testing.assert_allclose(quarter.p, [a, 0.0, -h0], atol=1e-9)


def test_start_s_shifts_the_trajectory_clock():
    shifted = Circle(1.0, 0.3, 1.0, start_s=2.0, yaw=0.1, yaw_rate=0.5)
    plain = Circle(1.0, 0.3, 1.0, yaw=0.1, yaw_rate=0.5)
    for t in (2.0, 3.7, 10.0):
        np.testing.assert_allclose(shifted.jet(t), plain.jet(t - 2.0))


def test_yaw_reference_is_rz_of_psi0_plus_rate_t():
    ref = Circle(1.0, 0.2, 1.0, yaw=0.4, yaw_rate=0.25)
    for t in (0.0, 1.0, 7.5):
        sample = ref(t)
        np.testing.assert_allclose(sample.R, rot_z(0.4 + 0.25 * t), atol=1e-12)
        np.testing.assert_allclose(sample.w, [0.0, 0.0, 0.25])
        np.testing.assert_allclose(sample.wdot, [0.0, 0.0, 0.0])


def test_smoothstep_is_0_to_1_with_four_flat_derivatives_at_both_ends():
    assert smoothstep_jet(0.0) == (0.0, 0.0, 0.0, 0.0, 0.0)
    assert smoothstep_jet(1.0) == (1.0, 0.0, 0.0, 0.0, 0.0)
    for tau in np.linspace(0.01, 0.99, 50):
        phi = smoothstep_jet(tau)
        assert phi[1] == pytest.approx(630.0 * tau**4 * (1.0 - tau) ** 4)
        assert phi[0] == pytest.approx(1.0 - smoothstep_jet(1.0 - tau)[0])


SWITCHES = {
    "takeoff": [0.0, 4.0],
    "landing": [6.0, 9.0],
    "takeoff_landing": [0.0, 3.0, 7.0, 11.0],
    "landing_floor_up": [6.0, 9.0],
}


@pytest.mark.parametrize("name", SWITCHES)
def test_blends_are_continuous_with_four_derivatives_at_every_switch(name):
    ref = REFERENCES[name]
    eps = 1e-9  # the 5th derivative may jump: one-sided limits differ by O(eps) at most
    for ts in SWITCHES[name]:
        left, right = ref.jet(ts - eps), ref.jet(ts + eps)
        np.testing.assert_allclose(left, right, atol=1e-6, err_msg=f"{name} at t = {ts}")
        np.testing.assert_allclose(ref.jet(ts), left, atol=1e-6)
        for attr in ("R", "w", "wdot"):
            np.testing.assert_allclose(getattr(ref(ts - eps), attr), getattr(ref(ts + eps), attr),
                                       atol=1e-6)


def test_takeoff_starts_at_the_start_position_at_rest_and_ends_on_the_trajectory():
    ref = REFERENCES["takeoff"]
    for t in (-3.0, 0.0):
        sample = ref(t)
        np.testing.assert_array_equal(sample.p, FLOOR)
        for derivative in (sample.v, sample.a, sample.j, sample.s):
            np.testing.assert_array_equal(derivative, 0.0)
    for t in (4.0, 5.0, 20.0):
        np.testing.assert_allclose(ref.jet(t), PAPER_CIRCLE.jet(t), atol=1e-12)


@pytest.mark.parametrize(("name", "floor"), [("landing", 0.0), ("landing_floor_up", -0.06)])
def test_landing_ends_on_the_floor_beneath_the_trajectory_and_holds(name, floor):
    ref = REFERENCES[name]
    below = PAPER_CIRCLE(6.0).p
    np.testing.assert_allclose(ref.jet(5.0), PAPER_CIRCLE.jet(5.0))
    for t in (9.0, 9.5, 100.0):
        sample = ref(t)
        np.testing.assert_allclose(sample.p, [below[0], below[1], floor], atol=1e-12)
        for derivative in (sample.v, sample.a, sample.j, sample.s, sample.w, sample.wdot):
            np.testing.assert_array_equal(derivative, 0.0)
    np.testing.assert_array_equal(ref(9.0).R, ref(100.0).R)


def test_reference_from_config_builds_the_paper_circle_by_default():
    ref = reference_from_config(config_from_dict({}))
    for t in (0.0, 1.3, 40.0):
        np.testing.assert_allclose(ref.jet(t), PAPER_CIRCLE.jet(t))


@pytest.mark.parametrize("kind, cls", [("hover", Hover), ("circle", Circle),
                                       ("figure8", FigureEight)])
def test_reference_from_config_kinds(kind, cls):
    cfg = config_from_dict({"trajectory": {"kind": kind, "center_m": [1.0, 2.0], "altitude_m": 1.5,
                                           "yaw_deg": 90.0, "start_s": 1.0}})
    ref = reference_from_config(cfg)
    assert isinstance(ref, cls)
    if kind == "hover":
        np.testing.assert_allclose(ref(3.0).p, [1.0, 2.0, -1.5])
    np.testing.assert_allclose(ref(1.0).R, rot_z(math.pi / 2.0), atol=1e-12)


def test_reference_from_config_takeoff_and_landing():
    cfg = config_from_dict({"trajectory": {"takeoff_s": 3.0, "land_at_s": 30.0, "landing_s": 4.0}})
    ref = reference_from_config(cfg, start_position=np.array([0.0, 0.0, 0.0]))
    np.testing.assert_array_equal(ref(0.0).p, [0.0, 0.0, 0.0])
    np.testing.assert_allclose(ref.jet(3.0), PAPER_CIRCLE.jet(3.0), atol=1e-12)
    assert ref(34.0).p[2] == 0.0
    up = cfg.replace({"flight.floor_z_m": -0.05})  # the landing ends at the configured floor z
    assert reference_from_config(up, start_position=np.zeros(3))(34.0).p[2] == -0.05
    no_start = reference_from_config(cfg)
    np.testing.assert_allclose(no_start.jet(0.0), PAPER_CIRCLE.jet(0.0))


def test_acceleration_bound_is_analytic_for_pure_trajectories():
    assert acceleration_bound(PAPER_CIRCLE, 60.0) == pytest.approx(1.0)
    assert acceleration_bound(Hover((0.0, 0.0, -1.0)), 60.0) == 0.0
    eight = FigureEight(1.2, 0.25, 1.0)
    sampled = max(np.linalg.norm(eight(t).a) for t in np.linspace(0.0, 4.0, 40001))
    assert acceleration_bound(eight, 10.0) == pytest.approx(sampled, rel=1e-6)
    assert acceleration_bound(eight, 10.0) >= sampled


@pytest.mark.parametrize("name", SWITCHES)
def test_acceleration_bound_of_blends_is_a_tight_upper_bound(name):
    ref = REFERENCES[name]
    fine = max(np.linalg.norm(ref(t).a) for t in np.linspace(0.0, 14.0, 28001))
    bound = acceleration_bound(ref, 14.0)
    assert fine <= bound <= fine * 1.01


def test_acceleration_bound_samples_any_callable():
    def ref(t):
        return PAPER_CIRCLE(t)

    assert acceleration_bound(ref, 10.0, dt=1e-2) == pytest.approx(1.0, rel=1e-2)
    assert acceleration_bound(ref, 10.0, dt=1e-2) >= 1.0

