"""Specification of the feasibility check (Assumption 1, eq. 7; Lemma 5, eq. 59)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_hybrid.config import config_from_dict
from gcs_hybrid.reference.feasibility import (
    InfeasibleConfigError,
    check_feasibility,
    require_feasible,
)
from gcs_hybrid.reference.trajectory import reference_from_config

C_L = 2.0 * math.sqrt(3.0)  # sqrt(3) + sqrt(l) |L|_2 with L = I3: l = 3, |L|_2 = 1


def _checks(report):
    return {c.name: c for c in report.checks}


def test_default_config_is_feasible_with_the_hand_computed_numbers():
    report = check_feasibility(config_from_dict({}))
    # Paper's circle: a = 1 m, 2 pi nu0 = 1 rad/s, so sup|p_d''| = a (2 pi nu0)^2 = 1 m/s^2.
    assert report.accel_sup_m_s2 == pytest.approx(1.0)
    assert report.c_L == pytest.approx(C_L)
    checks = _checks(report)
    assert checks["eq. (7) Assumption 1"].value == pytest.approx(1.0 + C_L * 0.5)  # 2.732 < 9.81
    assert checks["Lemma 5 |mu| > 0"].value == pytest.approx(9.81 - C_L * 1.0 - 1.0)  # 5.346
    # eq. (59): 0.08 kg * (9.81 + 3.464 + 1) m/s^2 = 1.142 N <= 1.37 N
    assert report.thrust_needed_N == pytest.approx(0.08 * (9.81 + C_L + 1.0))
    assert report.thrust_needed_N == pytest.approx(1.1419, abs=1e-4)
    assert report.ok
    assert all(c.passed for c in report.checks)
    assert require_feasible(config_from_dict({})).ok
    assert report.t_end_s == 60.0


def test_format_is_a_table_with_every_check_and_its_verdict():
    text = check_feasibility(config_from_dict({})).format()
    lines = text.splitlines()
    assert len(lines) == 7  # header, column titles, four checks, verdict
    for name in ("eq. (7)", "Lemma 1", "Lemma 5", "eq. (59)"):
        (row,) = [line for line in lines if line.startswith(name)]
        assert row.endswith("PASS")
    assert "1.1419" in text and "1.3700" in text
    assert lines[-1] == "feasible"


def test_heavy_vehicle_fails_the_thrust_bound_naming_max_thrust():
    cfg = config_from_dict({"vehicle": {"mass_kg": 0.12}})
    report = check_feasibility(cfg)
    assert not report.ok
    assert [c.name for c in report.failures] == ["eq. (59) thrust bound"]
    assert report.thrust_needed_N == pytest.approx(0.12 * (9.81 + C_L + 1.0))  # 1.713 N
    with pytest.raises(InfeasibleConfigError) as err:
        require_feasible(cfg)
    message = str(err.value)
    assert "\n" not in message
    assert message == ("infeasible configuration: eq. (59) thrust bound 1.71 N exceeds "
                       "vehicle.max_thrust_N = 1.37 N")
    assert "FAIL" in report.format()


def test_big_disturbance_bound_fails_eq_7_and_K_above_b():
    cfg = config_from_dict({"controller": {"disturbance_bound_m_s2": 4.0}})
    report = check_feasibility(cfg)
    assert {c.name for c in report.failures} == {"eq. (7) Assumption 1", "Lemma 1 K > |b|_inf"}
    assert _checks(report)["eq. (7) Assumption 1"].value == pytest.approx(1.0 + C_L * 4.0)
    with pytest.raises(InfeasibleConfigError, match=r"eq\. \(7\).*gains\.K = 1 does not exceed "
                                                    r"controller\.disturbance_bound_m_s2 = 4"):
        require_feasible(cfg)


def test_fast_circle_fails():
    # 0.6 Hz on a 1 m circle: a (2 pi nu0)^2 = 14.2 m/s^2 > g
    cfg = config_from_dict({"trajectory": {"frequency_hz": 0.6}})
    report = check_feasibility(cfg)
    assert report.accel_sup_m_s2 == pytest.approx((2.0 * math.pi * 0.6) ** 2)
    assert {c.name for c in report.failures} == {"eq. (7) Assumption 1", "Lemma 5 |mu| > 0",
                                                 "eq. (59) thrust bound"}
    with pytest.raises(InfeasibleConfigError, match="infeasible configuration: eq. \\(7\\)"):
        require_feasible(cfg)


def test_a_given_reference_and_horizon_are_used():
    cfg = config_from_dict({"trajectory": {"takeoff_s": 2.0}})
    takeoff = reference_from_config(cfg, start_position=np.array([0.0, 0.0, 0.0]))
    report = check_feasibility(cfg, takeoff, t_end=10.0)
    assert report.t_end_s == 10.0
    assert report.accel_sup_m_s2 > 1.0  # the takeoff blend accelerates harder than the circle


@given(mass=st.floats(0.01, 0.5), K=st.floats(0.05, 5.0), b=st.floats(0.0, 5.0),
       freq=st.floats(0.0, 1.0))
@settings(max_examples=60, deadline=None)
def test_every_check_is_the_stated_inequality(mass, K, b, freq):
    cfg = config_from_dict({"vehicle": {"mass_kg": mass}, "gains": {"K": K},
                            "controller": {"disturbance_bound_m_s2": b},
                            "trajectory": {"frequency_hz": freq}})
    report = check_feasibility(cfg)
    accel = (2.0 * math.pi * freq) ** 2
    thrust = mass * (9.81 + C_L * K + accel)
    expected = {"eq. (7) Assumption 1": accel + C_L * b < 9.81,
                "Lemma 1 K > |b|_inf": K > b,
                "Lemma 5 |mu| > 0": 9.81 - C_L * K - accel > 0,
                "eq. (59) thrust bound": thrust <= 1.37}
    assert {c.name: c.passed for c in report.checks} == expected
    assert report.ok == all(expected.values())
    if not report.ok:
        with pytest.raises(InfeasibleConfigError):
            require_feasible(cfg)
