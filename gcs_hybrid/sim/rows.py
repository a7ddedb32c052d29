"""Rows of the arrays over a batch of N flights, selected by an index of flights, fast.

Reading the rows ``idx`` of an (N, ...) array is fastest as ``a.take(idx, axis=0)`` (a copy,
some ten times faster than ``a[idx]`` on arrays of rows of a few numbers); writing them, through
:func:`rows` (a slice when ``idx`` is every flight in order, one copy of memory).
"""

from __future__ import annotations

import numpy as np


def rows(idx: np.ndarray, n: int) -> np.ndarray | slice:
    """The distinct flights ``idx`` as an index to write rows of an (n, ...) array with: all of
    it (a slice) when they are 0 .. n-1 in order, else ``idx`` itself."""
    if len(idx) == n and bool(np.all(idx[1:] > idx[:-1])):
        return slice(None)
    return idx
