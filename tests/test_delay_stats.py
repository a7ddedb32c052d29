"""Delays in constant memory: the histogram's percentiles are the exact ones (nearest rank) to
its bin width, its maximum exact, whatever the delays; the window's running median is the
median of its last delays."""

from __future__ import annotations

import math
import statistics

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

from gcs_hybrid.flight.delay_stats import BIN_S, RANGE_S, DelayStats, WindowMedian

delays = st.lists(st.floats(min_value=0.0, max_value=2 * RANGE_S, allow_nan=False),
                  min_size=1, max_size=300)


@given(delays, st.sampled_from([0.0, 1.0, 50.0, 90.0, 99.0, 100.0]))
@example([RANGE_S], 0.0)  # the edge of the binned range (0.5 / 1e-5 rounds below 50,000)
def test_percentiles_are_the_exact_ones_to_the_bin_width(values, q):
    stats = DelayStats()
    for v in values:
        stats.add(v)
    exact = float(np.percentile(values, q, method="inverted_cdf"))
    got = stats.percentile(q)
    if exact >= RANGE_S:  # beyond the binned range: the maximum stands for it
        assert got == max(values)
    else:
        assert abs(got - exact) <= BIN_S
    assert stats.max_s == max(values) and stats.count == len(values)


def test_no_delays_no_percentile_and_the_recent_ones_are_bounded():
    stats = DelayStats(recent=3)
    assert math.isnan(stats.percentile(50))
    for v in (0.001, 0.002, 0.003, 0.004):
        stats.add(v)
    assert list(stats.recent) == [0.002, 0.003, 0.004]


@settings(max_examples=200, deadline=None)
@given(delays=st.lists(st.floats(0.0, 0.05), max_size=200), size=st.integers(1, 60))
def test_the_window_median_is_the_median_of_the_last_delays(delays, size):
    """As ``statistics.median`` of the last ``size`` delays after each one (0 before any)."""
    window = WindowMedian(size)
    assert window.median() == 0.0
    for i, d in enumerate(delays):
        window.add(d)
        assert window.median() == statistics.median(delays[max(0, i + 1 - size):i + 1])
    assert len(window) == min(size, len(delays))
