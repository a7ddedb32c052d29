"""The velocity estimator (constant-acceleration Kalman filter on mocap positions), as tuned for
0.5 mm mocap noise: exact on its own model, consistent with its covariance, and accurate on the
paper's circle."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_hybrid.config import EstimatorConfig
from gcs_hybrid.estimation.kalman import kf_init, kf_predict, kf_update, transition

CFG = EstimatorConfig()
RATE_HZ = 100.0
vec3 = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3).map(np.array)


def _run(positions: np.ndarray, times: np.ndarray, cfg: EstimatorConfig = CFG):
    s = kf_init(times[0], positions[0], cfg)
    out = [s]
    for t, p in zip(times[1:], positions[1:], strict=True):
        s = kf_update(s, t, p, cfg)
        out.append(s)
    return out


@settings(max_examples=30, deadline=None)
@given(p0=vec3, v0=vec3, a=vec3)
def test_noise_free_constant_acceleration_is_tracked_exactly(p0, v0, a) -> None:
    t = np.arange(300) / RATE_HZ
    p = p0 + np.outer(t, v0) + 0.5 * np.outer(t * t, a)
    last = _run(p, t)[-1]
    v_true = v0 + a * t[-1]
    np.testing.assert_allclose(last.position, p[-1], atol=1e-6)
    np.testing.assert_allclose(last.velocity, v_true, atol=1e-4)
    np.testing.assert_allclose(last.x[2], a, atol=2e-3)


def test_on_its_own_model_the_errors_are_what_the_covariance_says() -> None:
    """A target that moves as the filter assumes (white jerk of the configured density) and is
    measured with the configured noise: the estimation errors have the filter's covariance."""
    rng = np.random.default_rng(1)
    dt, n = 1.0 / RATE_HZ, 10_000
    F, Q = transition(dt, CFG.jerk_psd)
    x = np.zeros((3, 3))
    truth, meas = [], []
    for _ in range(n):
        x = F @ x + np.linalg.cholesky(Q) @ rng.standard_normal((3, 3))
        truth.append(x.copy())
        meas.append(x[0] + CFG.position_noise_m * rng.standard_normal(3))
    states = _run(np.array(meas), np.arange(n) * dt)
    err = np.array([s.x - tx for s, tx in zip(states, truth, strict=True)])[1000:]
    predicted = np.sqrt(np.diag(states[-1].cov))
    for row, name in enumerate(("position", "velocity", "acceleration")):
        assert err[:, row].std(axis=0) == pytest.approx([predicted[row]] * 3, rel=0.1), name


def test_at_rest_the_velocity_noise_is_about_two_centimetres_per_second() -> None:
    rng = np.random.default_rng(4)
    t = np.arange(10_000) / RATE_HZ
    p = CFG.position_noise_m * rng.standard_normal((len(t), 3))
    v = np.array([s.velocity for s in _run(p, t)][1000:])
    assert 0.01 < v.std() < 0.03


def test_on_the_papers_circle_the_velocity_error_is_a_few_centimetres_per_second() -> None:
    """Eq. (57): radius 1 m at 1 rad/s, so |jerk| = 1 m/s^3, with 0.5 mm noise at 100 Hz."""
    rng = np.random.default_rng(2)
    t = np.arange(3000) / RATE_HZ
    p = np.stack((np.cos(t), np.sin(t), -np.ones_like(t)), axis=1)
    v = np.stack((-np.sin(t), np.cos(t), np.zeros_like(t)), axis=1)
    noisy = p + CFG.position_noise_m * rng.standard_normal(p.shape)
    est = np.array([s.velocity for s in _run(noisy, t)])[500:]
    err = est - v[500:]
    assert np.abs(err.mean(axis=0)).max() < 0.005  # no lag worth the name
    assert np.sqrt(np.mean(err ** 2)) < 0.02


def test_a_wider_filter_passes_more_noise() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(5000) / RATE_HZ
    p = CFG.position_noise_m * rng.standard_normal((len(t), 3))
    stds = [np.array([s.velocity for s in _run(p, t, EstimatorConfig(jerk_psd=q))][500:]).std()
            for q in (10.0, 30.0, 400.0)]
    assert stds[0] < stds[1] < stds[2]


def test_going_back_in_time_is_refused() -> None:
    s = kf_init(1.0, np.zeros(3), CFG)
    with pytest.raises(ValueError, match="t: expected a time >= 1.0 s"):
        kf_predict(s, 0.99, CFG)
