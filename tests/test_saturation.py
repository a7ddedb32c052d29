"""K-saturation functions satisfy Definition 1, and their derivative and integral are exact."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gcs_hybrid.control.saturation import AtanSaturation, TanhSaturation

SATS = [AtanSaturation(1.0), AtanSaturation(2.5), TanhSaturation(1.0), TanhSaturation(0.7)]
#: Within +-8 even tanh stays below K in floating point, so strictness can be checked exactly.
s_values = st.floats(-8.0, 8.0, allow_nan=False)


@pytest.mark.parametrize("sat", SATS, ids=repr)
@given(s=s_values, d=st.floats(1e-3, 10.0))
def test_definition_1(sat, s, d):
    assert sat(0.0) == 0.0
    assert np.sign(sat(s)) == np.sign(s)  # s sigma(s) > 0 for s != 0
    assert sat(s + d) > sat(s)  # strictly increasing
    assert abs(sat(s)) < sat.K
    assert sat(-s) == pytest.approx(-sat(s))


@pytest.mark.parametrize("sat", SATS, ids=repr)
def test_limits_are_plus_minus_K(sat):
    assert sat(1e12) == pytest.approx(sat.K, rel=1e-9)
    assert sat(-1e12) == pytest.approx(-sat.K, rel=1e-9)


@pytest.mark.parametrize("sat", SATS, ids=repr)
@given(s=st.floats(-20.0, 20.0))
def test_derivative_and_integral_agree_with_central_differences(sat, s):
    h = 1e-5
    assert sat.deriv(s) == pytest.approx((sat(s + h) - sat(s - h)) / (2 * h), rel=1e-6, abs=1e-9)
    fd = (sat.integral(s + h) - sat.integral(s - h)) / (2 * h)
    assert fd == pytest.approx(sat(s), rel=1e-6, abs=1e-8)


@pytest.mark.parametrize("sat", SATS, ids=repr)
@given(y=st.floats(-0.95, 0.95))
def test_inverse_integral_is_the_integral_of_the_inverse(sat, y):
    """d/dy int_0^|y| sigma^-1 = sigma^-1(|y|) sign(y): sigma of that recovers y."""
    yk = y * sat.K
    h = 1e-6
    slope = (sat.inverse_integral(np.array(yk + h)) - sat.inverse_integral(np.array(yk - h))) / (
        2 * h)
    assert sat(float(slope)) == pytest.approx(yk, abs=1e-5)
