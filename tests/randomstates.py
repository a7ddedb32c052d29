"""Random states and reference samples for property tests (shared by several test files)."""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import numpy as np
from hypothesis import strategies as hst

from gcs_hybrid.rotations import euler_zyx_to_matrix, random_rotation, rotation_from_vector


def random_reference(rng: np.random.Generator, moving_attitude: bool = True) -> SimpleNamespace:
    """A reference sample: p_d and four derivatives, R_d tilted at most 30 deg, w_d, wdot_d."""
    R_d = euler_zyx_to_matrix(rng.uniform(-np.pi, np.pi), *rng.uniform(-0.5, 0.5, size=2))
    scale = 1.0 if moving_attitude else 0.0
    return SimpleNamespace(
        t=0.0, p=rng.normal(size=3), v=rng.normal(size=3), a=rng.normal(size=3),
        j=rng.normal(size=3), s=rng.normal(size=3), R=R_d,
        w=scale * rng.normal(size=3), wdot=scale * rng.normal(size=3))


def stacked_reference(ref: SimpleNamespace, n: int) -> SimpleNamespace:
    """The sample ``ref`` for n flights at once, as the batched controllers take it (each field
    stacked (n, ...))."""
    return SimpleNamespace(**{k: np.repeat(np.asarray(val)[None], n, axis=0)
                              for k, val in vars(ref).items() if k != "t"})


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


@hst.composite
def gain_overrides(draw: hst.DrawFn) -> dict[str, Any]:
    """Random gains and vehicle constants of the hybrid law as config overrides, each anywhere in
    a wide range its validation accepts (beta in (0, kv), delta in (0, 1), alpha in (0, sqrt 2)),
    with K at most 2 m/s^2 so that mu (eq. 17) stays away from 0 at the random states above."""
    def f(lo: float, hi: float) -> float:
        return draw(hst.floats(lo, hi))

    kv = f(1.0, 10.0)
    return {"gains.kV0": f(1e-3, 0.1), "gains.kz": f(0.05, 2.0), "gains.kp": f(0.5, 6.0),
            "gains.kv": kv, "gains.beta": kv * f(0.05, 0.95), "gains.k": f(0.3, 8.0),
            "gains.K": f(0.3, 2.0), "gains.kw": f(2.0, 80.0), "gains.kb1": f(0.1, 3.0),
            "gains.kb2": f(0.1, 3.0), "gains.kq": f(0.5, 8.0), "gains.delta": f(0.02, 0.98),
            "gains.alpha": f(0.05, 1.4), "gains.jump_v2_bound": f(0.0, 30.0),
            "vehicle.mass_kg": f(0.03, 1.5), "vehicle.lag_pole_hz": f(0.5, 5.0),
            "vehicle.inertia_kg_m2": [f(1e-5, 1e-2) for _ in range(3)],
            "vehicle.gravity_m_s2": f(9.7, 9.9)}
