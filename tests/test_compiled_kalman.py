"""The compiled batch of Kalman filters (:class:`BatchFilters`) updates as the NumPy
:func:`kf_update`, to round-off: on random filters (started, then a few updates), any subset of
them, random capture delays (zero too) and per-flight jerk density and position noise; a capture
before its filter's time is refused, naming it, with no filter changed."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hst

from gcs_hybrid.estimation.compiled_kalman import BatchFilters
from gcs_hybrid.estimation.kalman import EstimatorArrays, KalmanState, kf_init, kf_update

#: The compiled and the NumPy update agree to this (relative to 1 and to the value).
TOL = 1e-12


def _filters(rng: np.random.Generator, n: int, updates: int) -> tuple[BatchFilters, KalmanState]:
    """N random filters as a compiled :class:`BatchFilters` and as the NumPy state (a copy),
    each started at a random position and time and updated ``updates`` times."""
    est = EstimatorArrays(rng.uniform(1.0, 400.0, n), rng.uniform(1e-4, 1e-2, n))
    t = rng.uniform(-1.0, 1.0, n)
    s = kf_init(t, rng.normal(size=(n, 3)), est)
    for _ in range(updates):
        t = t + rng.uniform(0.0, 0.05, n)
        s = kf_update(s, t, rng.normal(size=(n, 3)), est)
    filters = BatchFilters(est)
    filters.state.t[:], filters.state.x[:], filters.state.cov[:] = s.t, s.x, s.cov
    return filters, KalmanState(np.array(s.t), s.x.copy(), s.cov.copy())


def test_the_filters_are_compiled_here() -> None:
    """The property below compares the compiled path, not NumPy with itself."""
    assert BatchFilters(EstimatorArrays(np.ones(2), np.ones(2))).compiled


@settings(max_examples=150, deadline=None)
@given(seed=hst.integers(0, 2**32 - 1), n=hst.integers(1, 10), updates=hst.integers(0, 6))
def test_the_compiled_update_is_kf_update(seed: int, n: int, updates: int) -> None:
    rng = np.random.default_rng(seed)
    filters, s = _filters(rng, n, updates)
    rows = np.flatnonzero(rng.random(n) < 0.7)
    t = s.t[rows] + rng.choice([0.0, 0.001, 0.01, 0.3], len(rows))
    position = rng.normal(size=(len(rows), 3))
    filters.update(rows, t, position)
    fallback = BatchFilters(filters.est, compiled=False)  # where nothing compiles: kf_update
    fallback.table[:] = np.column_stack((s.t, s.x.reshape(n, 9), s.cov.reshape(n, 9)))
    fallback.update(rows, t, position)
    want = kf_update(KalmanState(s.t[rows], s.x[rows], s.cov[rows]), t, position,
                     filters.est.take(rows))
    got = filters.state
    np.testing.assert_array_equal(got.t[rows], want.t)
    np.testing.assert_allclose(got.x[rows], want.x, rtol=TOL, atol=TOL)
    np.testing.assert_allclose(got.cov[rows], want.cov, rtol=TOL, atol=TOL)
    np.testing.assert_array_equal(fallback.state.x[rows], want.x)
    np.testing.assert_array_equal(fallback.state.cov[rows], want.cov)
    others = np.setdiff1d(np.arange(n), rows)
    np.testing.assert_array_equal(got.x[others], s.x[others])  # the other filters untouched


def test_a_capture_before_its_filter_is_refused_and_nothing_changes() -> None:
    filters, s = _filters(np.random.default_rng(2), 3, 2)
    t = s.t + np.array([0.01, -0.001, 0.02])
    with pytest.raises(ValueError, match=r"capture times .* flight\(s\) \[1\]"):
        filters.update(np.arange(3), t, np.zeros((3, 3)))
    np.testing.assert_array_equal(filters.state.x, s.x)
    np.testing.assert_array_equal(filters.state.t, s.t)
