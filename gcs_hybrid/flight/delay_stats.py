"""Delays of a long-running loop in constant memory: a histogram of fixed bins, so that a
30-minute flight keeps no list of 90,000 floats (2.9 MB of Python objects, most of the ground
station's memory growth in the soak), yet gives its percentiles to the bin width; and the
running median of a short window."""

from __future__ import annotations

import bisect
import collections
import math

import numpy as np

#: Bin width [s] and the largest binned delay [s] (longer delays share the last bin; the maximum
#: is kept exactly).
BIN_S = 1e-5
RANGE_S = 0.5


class DelayStats:
    """Delays [s] (e.g. mocap frame received -> setpoint sent): count, percentiles to ``BIN_S``,
    exact maximum, and the ``recent`` last few (for a status line's median)."""

    def __init__(self, recent: int = 50) -> None:
        self._n = int(round(RANGE_S / BIN_S))  #: bins [i, i + 1) BIN_S; bin n: >= RANGE_S
        self._bins = np.zeros(self._n + 1, dtype=np.int64)
        self.count = 0
        self.max_s = -math.inf
        self.recent: collections.deque[float] = collections.deque(maxlen=recent)

    def add(self, delay_s: float) -> None:
        i = self._n if delay_s >= RANGE_S else min(max(int(delay_s / BIN_S), 0), self._n - 1)
        self._bins[i] += 1
        self.count += 1
        self.max_s = max(self.max_s, delay_s)
        self.recent.append(delay_s)

    def percentile(self, q: float) -> float:
        """The q-th percentile [s] (0 <= q <= 100): the middle of its bin (the maximum if it
        falls in the last one); NaN with no delays."""
        if self.count == 0:
            return math.nan
        rank = max(math.ceil(q / 100.0 * self.count), 1)
        i = int(np.searchsorted(np.cumsum(self._bins), rank))
        return self.max_s if i == self._n else min((i + 0.5) * BIN_S, self.max_s)


class WindowMedian:
    """The median of the last ``size`` delays [s] (``statistics.median`` of them), kept as they
    come: a sorted copy updated by bisection, nothing re-sorted per query."""

    def __init__(self, size: int) -> None:
        self._window: collections.deque[float] = collections.deque(maxlen=size)
        self._sorted: list[float] = []

    def __len__(self) -> int:
        return len(self._window)

    def add(self, delay_s: float) -> None:
        window, ordered = self._window, self._sorted
        if len(window) == window.maxlen:
            del ordered[bisect.bisect_left(ordered, window[0])]
        window.append(delay_s)
        bisect.insort(ordered, delay_s)

    def median(self) -> float:
        """The median [s]: the middle delay, or the mean of the two middle ones; 0 with none."""
        ordered = self._sorted
        n = len(ordered)
        if n == 0:
            return 0.0
        if n % 2:
            return ordered[n // 2]
        return (ordered[n // 2 - 1] + ordered[n // 2]) / 2
