"""The batched mocap's compiled measurement (:meth:`MocapBatch.capture_quaternion`) is its
NumPy one (:meth:`MocapBatch.capture` of R(q)), to round-off: two batches of the same flights
(seeds, noise levels, pivot heights, random dropouts, a scheduled dropout and a freeze) captured
at the same times from random true poses, subsets of the flights at a time, give the same
deliveries, positions and rotations, block refills of the draws included."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from gcs_hybrid.config import MocapConfig, load_config
from gcs_hybrid.rotations import quat_to_matrix
from gcs_hybrid.sim.mocap import _BLOCK, MocapBatch

#: The compiled and the NumPy measurement agree to this [m] and in the rotation's entries.
TOL = 1e-12


def _configs() -> list[MocapConfig]:
    base = load_config("config/sitl.yaml").mocap
    return [replace(base, seed=11 + i, position_noise_m=1e-3 * (i + 1),
                    attitude_noise_deg=0.0 if i == 1 else 0.1 * (i + 1),
                    pivot_height_m=0.02 * i, dropout_probability=0.1 if i == 2 else 0.0,
                    dropouts_s=((0.5, 0.8),) if i == 3 else (),
                    freezes_s=((1.0, 1.3),) if i == 4 else ()) for i in range(6)]


def test_the_measurement_is_compiled_here() -> None:
    """The comparison below is of the compiled path, not NumPy with itself."""
    assert MocapBatch(_configs())._measure is not None


def test_the_compiled_measurement_is_the_numpy_one() -> None:
    cfgs = _configs()
    compiled, numpy_batch = MocapBatch(cfgs), MocapBatch(cfgs, compiled=False)
    rng = np.random.default_rng(4)
    n = len(cfgs)
    for k in range(_BLOCK + 40):  # past one block of draws
        idx = np.flatnonzero(rng.random(n) < 0.8) if k % 3 else np.arange(n)
        t = np.full(len(idx), k / 100.0)
        q = rng.normal(size=(len(idx), 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        p = rng.normal(size=(len(idx), 3))
        got = compiled.capture_quaternion(idx, t, p, q)
        want = numpy_batch.capture(idx, t, p, quat_to_matrix(q))
        np.testing.assert_array_equal(got[0], want[0])
        for a, b in zip(got[1:], want[1:], strict=True):
            np.testing.assert_allclose(a[want[0]], b[want[0]], rtol=0, atol=TOL)
    assert np.array_equal(compiled.captured, numpy_batch.captured)
    assert compiled.dropped_random.sum() > 0 and compiled.dropped_scheduled.sum() > 0
