"""The compiled batched latency compensation (:class:`BatchPredictor`) is the NumPy
:func:`predict_batch`, to round-off: on random histories of N flights (some with fewer commands
than the history holds, one command only, full ones that dropped their oldest), for any subset
of the flights, windows before a flight's oldest command, inside, starting on a command, after
the newest, of zero length, whole steps but for the clock's round-off, and flights with
different lag, mass and gravity."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as hst

from gcs_hybrid.estimation.actuator_model import ActuatorState
from gcs_hybrid.estimation.batch_prediction import BatchPredictor
from gcs_hybrid.estimation.prediction import BatchHistory, predict_batch
from gcs_hybrid.rotations import random_rotation

#: The compiled and the NumPy prediction agree to this (relative to 1 and to the value): the
#: same operations in C and in NumPy (as tests/test_compiled_prediction.py's).
TOL = 1e-12
MAX_STEP = 0.01
WINDOWS = ("before", "inside", "on", "after", "empty", "whole_steps")


def _random_states(rng: np.random.Generator, t: np.ndarray) -> ActuatorState:
    n = len(t)
    return ActuatorState(t, rng.uniform(0, 2, n), rng.normal(scale=3, size=(n, 3)),
                         rng.uniform(0, 2, n), rng.normal(scale=3, size=(n, 3)))


def _history(rng: np.random.Generator, n: int, size: int,
             appends: int) -> tuple[BatchHistory, list[list[float]]]:
    """A history of ``n`` flights, each sent a random number (0 .. ``appends``) of commands at
    its own random times after its first; and each flight's command times, oldest first."""
    t = rng.uniform(0.0, 5.0, n)
    history = BatchHistory(_random_states(rng, t.copy()), size)
    times = [[x] for x in t.tolist()]
    for _ in range(appends):
        idx = np.flatnonzero(rng.random(n) < 0.6)
        t[idx] += rng.uniform(1e-3, 0.03, len(idx))
        history.append(idx, _random_states(rng, t[idx].copy()))
        for i in idx.tolist():
            times[i] = (times[i] + [float(t[i])])[-size:]
    return history, times


def _window(rng: np.random.Generator, kind: str, times: list[float]) -> tuple[float, float]:
    """(t_from, t_to) [s] of a window of ``kind`` on a flight's command ``times``."""
    horizon = float(rng.choice([0.004, 0.023, 0.1]))
    if kind == "before":
        t_from = times[0] - float(rng.uniform(1e-3, 0.05))
    elif kind == "inside":
        t_from = float(rng.uniform(times[0], times[-1] + 1e-3))
    elif kind == "on":
        t_from = times[int(rng.integers(len(times)))]
    elif kind == "after":
        t_from = times[-1] + 0.005
    elif kind == "empty":
        return times[-1], times[-1]
    else:  # two steps of MAX_STEP far from the clock's zero: (x + 0.04) - (x + 0.02) > 0.02
        t_from, horizon = times[-1] + 4.02, 0.02
        return t_from, times[-1] + 4.04
    return t_from, t_from + horizon


def test_the_batch_prediction_is_compiled_here() -> None:
    """The property below compares the compiled path, not NumPy with itself."""
    history, _ = _history(np.random.default_rng(0), 2, 4, 1)
    assert BatchPredictor(history, np.ones(2), np.ones(2), np.ones(2)).compiled


@settings(max_examples=150, deadline=None)
@given(seed=hst.integers(0, 2**32 - 1), n=hst.integers(1, 12), size=hst.integers(1, 10),
       appends=hst.integers(0, 25))
def test_the_compiled_batch_prediction_is_predict_batch(seed: int, n: int, size: int,
                                                        appends: int) -> None:
    rng = np.random.default_rng(seed)
    history, times = _history(rng, n, size, appends)
    lam = rng.uniform(5.0, 15.0, n)
    mass, grav = rng.uniform(0.05, 0.2, n), rng.uniform(9.7, 9.9, n)
    idx = np.flatnonzero(rng.random(n) < 0.7)
    if not len(idx):
        idx = np.array([int(rng.integers(n))])
    m = len(idx)
    windows = [_window(rng, str(rng.choice(WINDOWS)), times[i]) for i in idx.tolist()]
    t_from, t_to = (np.array(w) for w in zip(*windows, strict=True))
    p, v = rng.normal(size=(m, 3)), rng.normal(size=(m, 3))
    R = np.array([random_rotation(rng) for _ in range(m)])
    want = predict_batch(p, v, R, t_from, t_to, history, idx, lam[idx], mass[idx], grav[idx],
                         MAX_STEP)
    got = BatchPredictor(history, lam, mass, grav, MAX_STEP).predict(idx, p, v, R, t_from, t_to)
    fallback = BatchPredictor(history, lam, mass, grav, MAX_STEP, compiled=False).predict(
        idx, p, v, R, t_from, t_to)  # where nothing compiles: predict_batch of these flights
    for name in ("p", "v", "R", "w", "thrust"):
        np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=TOL, atol=TOL,
                                   err_msg=name)
        np.testing.assert_array_equal(getattr(fallback, name), getattr(want, name), name)
