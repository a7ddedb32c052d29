"""Random states and reference samples for property tests (shared by several test files)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from gcs_hybrid.rotations import euler_zyx_to_matrix, random_rotation


def random_reference(rng: np.random.Generator, moving_attitude: bool = True) -> SimpleNamespace:
    """A reference sample: p_d and four derivatives, R_d tilted at most 30 deg, w_d, wdot_d."""
    R_d = euler_zyx_to_matrix(rng.uniform(-np.pi, np.pi), *rng.uniform(-0.5, 0.5, size=2))
    scale = 1.0 if moving_attitude else 0.0
    return SimpleNamespace(
        t=0.0, p=rng.normal(size=3), v=rng.normal(size=3), a=rng.normal(size=3),
        j=rng.normal(size=3), s=rng.normal(size=3), R=R_d,
        w=scale * rng.normal(size=3), wdot=scale * rng.normal(size=3))


def random_state(rng: np.random.Generator) -> dict[str, np.ndarray]:
    """A vehicle state anywhere: attitude uniform on SO(3), errors of metres and m/s."""
    return {"p": rng.normal(scale=2.0, size=3), "v": rng.normal(scale=1.5, size=3),
            "R": random_rotation(rng), "w": rng.normal(scale=2.0, size=3)}
