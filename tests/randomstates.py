"""Random states and reference samples for property tests (shared by several test files)."""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace

import numpy as np

from gcs_hybrid.rotations import euler_zyx_to_matrix, random_rotation, rotation_from_vector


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


def reference_through(r0: SimpleNamespace) -> Callable[[float], SimpleNamespace]:
    """A reference trajectory t -> sample through the sample ``r0`` at t = 0: p_d is the quartic
    with r0's four derivatives, R_d(t) = R_d exp(S(w_d t + wdot_d t^2 / 2)) and
    w_d(t) = w_d + wdot_d t. At t = 0 every rate the law assumes (p_d^(k)' = p_d^(k+1),
    R_d' = R_d S(w_d), w_d' = wdot_d) is exact, which is all a central difference at 0 needs."""

    def ref(t: float) -> SimpleNamespace:
        theta = r0.w * t + 0.5 * r0.wdot * t * t
        return SimpleNamespace(
            t=t, p=r0.p + t * r0.v + t**2 / 2 * r0.a + t**3 / 6 * r0.j + t**4 / 24 * r0.s,
            v=r0.v + t * r0.a + t**2 / 2 * r0.j + t**3 / 6 * r0.s,
            a=r0.a + t * r0.j + t**2 / 2 * r0.s, j=r0.j + t * r0.s, s=r0.s,
            R=r0.R @ rotation_from_vector(theta), w=r0.w + t * r0.wdot,
            wdot=r0.wdot)

    return ref
