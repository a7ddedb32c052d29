"""Specification of the emulated motion capture (gcs_hybrid.sim.mocap)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs_hybrid.config import MocapConfig
from gcs_hybrid.rotations import (
    euler_zyx_to_matrix,
    quat_from_axis_angle,
    quat_to_matrix,
    random_rotation,
    vee,
)
from gcs_hybrid.sim.mocap import MocapBatch, MocapEmulator

P_TRUE = np.array([0.5, -1.0, -1.2])
R_TRUE = euler_zyx_to_matrix(0.7, -0.2, 0.3)


def run(mocap: MocapEmulator, times: np.ndarray) -> list:
    return [mocap.capture(float(t), P_TRUE, R_TRUE) for t in times]


def body_rotation_vector(rotation: np.ndarray) -> np.ndarray:
    """dtheta with rotation = R_TRUE exp(S(dtheta)), for small angles."""
    d = R_TRUE.T @ rotation
    angle = math.acos(max(-1.0, min(1.0, 0.5 * (np.trace(d) - 1.0))))
    return vee(d) * (angle / math.sin(angle) if angle > 0 else 1.0)


def test_capture_grid_is_periodic_in_the_half_open_interval() -> None:
    mocap = MocapEmulator(MocapConfig(rate_hz=100.0))
    np.testing.assert_allclose(mocap.capture_times(0.0, 0.05), [0.0, 0.01, 0.02, 0.03, 0.04])
    np.testing.assert_allclose(mocap.capture_times(0.005, 0.03), [0.01, 0.02])
    assert len(mocap.capture_times(0.0, 60.0)) == 6000
    assert len(mocap.capture_times(1.0, 1.0)) == 0


def test_noise_statistics_match_the_configuration() -> None:
    cfg = MocapConfig(position_noise_m=0.001, attitude_noise_deg=0.5, seed=3)
    frames = run(MocapEmulator(cfg), np.arange(20000) / cfg.rate_hz)
    pos_err = np.array([f.position for f in frames]) - P_TRUE
    att_err = np.array([body_rotation_vector(f.rotation) for f in frames])
    np.testing.assert_allclose(pos_err.std(axis=0), cfg.position_noise_m, rtol=0.1)
    np.testing.assert_allclose(att_err.std(axis=0), cfg.attitude_noise_rad, rtol=0.1)
    assert np.all(np.abs(pos_err.mean(axis=0)) < 4 * cfg.position_noise_m / math.sqrt(20000))
    assert np.all(np.abs(att_err.mean(axis=0)) < 4 * cfg.attitude_noise_rad / math.sqrt(20000))


def test_noise_is_drawn_in_the_documented_order_and_applied_in_the_body_frame() -> None:
    cfg = MocapConfig(position_noise_m=0.01, attitude_noise_deg=10.0, seed=9)
    frame = MocapEmulator(cfg).capture(0.0, P_TRUE, R_TRUE)
    dropout_seed, noise_seed = np.random.SeedSequence(9).spawn(2)
    assert np.random.default_rng(dropout_seed).random() >= 0.0  # the dropout stream's draw
    noise = np.random.default_rng(noise_seed).standard_normal(6)
    np.testing.assert_allclose(frame.position, P_TRUE + 0.01 * noise[:3], atol=1e-15)
    body = R_TRUE @ quat_to_matrix(quat_from_axis_angle(cfg.attitude_noise_rad * noise[3:]))
    inertial = quat_to_matrix(quat_from_axis_angle(cfg.attitude_noise_rad * noise[3:])) @ R_TRUE
    np.testing.assert_allclose(frame.rotation, body, atol=1e-15)
    assert not np.allclose(frame.rotation, inertial, atol=1e-3)


def test_measured_rotation_stays_orthonormal() -> None:
    cfg = MocapConfig(attitude_noise_deg=5.0)
    mocap = MocapEmulator(cfg)
    rng = np.random.default_rng(1)
    for k in range(500):
        frame = mocap.capture(k / cfg.rate_hz, P_TRUE, random_rotation(rng))
        r = frame.rotation
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(quat_to_matrix(frame.quaternion), r, atol=1e-12)


def test_noise_free_mocap_returns_the_true_pose() -> None:
    cfg = MocapConfig(position_noise_m=0.0, attitude_noise_deg=0.0)
    frame = MocapEmulator(cfg).capture(0.3, P_TRUE, R_TRUE)
    np.testing.assert_array_equal(frame.position, P_TRUE)
    np.testing.assert_allclose(frame.rotation, R_TRUE, atol=1e-15)


def test_the_point_measured_is_the_pivot_above_the_centre_along_the_body_up_axis() -> None:
    cfg = MocapConfig(position_noise_m=0.0, attitude_noise_deg=0.0, pivot_height_m=0.06)
    level = MocapEmulator(cfg).capture(0.3, np.zeros(3), np.eye(3))
    np.testing.assert_allclose(level.position, [0.0, 0.0, -0.06], atol=1e-15)  # 6 cm up (NED)
    tilted = MocapEmulator(cfg).capture(0.3, P_TRUE, R_TRUE)
    np.testing.assert_allclose(tilted.position, P_TRUE + R_TRUE @ [0.0, 0.0, -0.06], atol=1e-15)
    np.testing.assert_allclose(tilted.rotation, R_TRUE, atol=1e-15)


def test_latency_is_exactly_the_configured_one() -> None:
    cfg = MocapConfig(latency_s=0.035)
    mocap = MocapEmulator(cfg)
    for t in mocap.capture_times(0.0, 1.0):
        frame = mocap.capture(float(t), P_TRUE, R_TRUE)
        assert frame.t_capture == t
        assert frame.t_available == t + 0.035


def test_scheduled_dropouts_drop_exactly_the_frames_inside_the_window() -> None:
    cfg = MocapConfig(dropouts_s=((0.5, 0.8), (1.2, 1.25)))
    mocap = MocapEmulator(cfg)
    times = mocap.capture_times(0.0, 2.0)
    frames = run(mocap, times)
    inside = ((times >= 0.5) & (times < 0.8)) | ((times >= 1.2) & (times < 1.25))
    assert [f is None for f in frames] == inside.tolist()
    assert inside.sum() == 30 + 5
    assert mocap.stats.dropped_scheduled == 35 and mocap.stats.dropped_random == 0
    assert mocap.stats.captured == 200 - 35
    assert mocap.stats.dropped == 35


def test_a_freeze_repeats_the_last_pose_delivered_and_leaves_later_noise_as_it_was() -> None:
    cfg = MocapConfig(freezes_s=((0.5, 0.8),), dropouts_s=((0.45, 0.5),))
    frozen, plain = MocapEmulator(cfg), MocapEmulator(MocapConfig(dropouts_s=cfg.dropouts_s))
    times = frozen.capture_times(0.0, 1.0)
    moving = [np.array([t, 0.0, -1.0]) for t in times]  # the vehicle moves 1 m/s north
    got = [frozen.capture(float(t), p, R_TRUE) for t, p in zip(times, moving, strict=True)]
    ref = [plain.capture(float(t), p, R_TRUE) for t, p in zip(times, moving, strict=True)]
    inside = (times >= 0.5) & (times < 0.8)
    last_before = ref[44]  # the frame at 0.44 s: the dropout takes 0.45-0.49
    for frame, t, is_frozen, r in zip(got, times, inside, ref, strict=True):
        if is_frozen:
            assert frame.t_capture == t and frame.t_available == t + cfg.latency_s
            np.testing.assert_array_equal(frame.position, last_before.position)
            np.testing.assert_array_equal(frame.rotation, last_before.rotation)
        elif r is None:
            assert frame is None
        else:  # the same noise as without the freeze: every capture drew its numbers
            np.testing.assert_array_equal(frame.position, r.position)
    assert frozen.stats == plain.stats  # a frozen frame is delivered, not dropped


def test_random_dropout_rate_matches_the_probability() -> None:
    cfg = MocapConfig(dropout_probability=0.1, seed=11)
    mocap = MocapEmulator(cfg)
    frames = run(mocap, np.arange(20000) / cfg.rate_hz)
    rate = sum(f is None for f in frames) / len(frames)
    assert rate == pytest.approx(0.1, abs=4 * math.sqrt(0.1 * 0.9 / 20000))
    assert mocap.stats.dropped_random + mocap.stats.captured == 20000


def test_same_seed_gives_identical_frames_and_different_seeds_differ() -> None:
    times = np.arange(100) / 100.0
    cfg = MocapConfig(dropout_probability=0.2, seed=5)
    a = run(MocapEmulator(cfg), times)
    b = run(MocapEmulator(cfg), times)
    c = run(MocapEmulator(MocapConfig(dropout_probability=0.2, seed=6)), times)
    assert [f is None for f in a] == [f is None for f in b]
    for fa, fb in zip(a, b, strict=True):
        if fa is not None:
            np.testing.assert_array_equal(fa.position, fb.position)
            np.testing.assert_array_equal(fa.rotation, fb.rotation)
    both = [(fa, fc) for fa, fc in zip(a, c, strict=True) if fa is not None and fc is not None]
    assert not any(np.array_equal(fa.position, fc.position) for fa, fc in both)


def test_an_explicit_generator_is_used() -> None:
    cfg = MocapConfig(seed=0)
    a = MocapEmulator(cfg, np.random.default_rng(42)).capture(0.0, P_TRUE, R_TRUE)
    b = MocapEmulator(cfg, np.random.default_rng(42)).capture(0.0, P_TRUE, R_TRUE)
    c = MocapEmulator(cfg).capture(0.0, P_TRUE, R_TRUE)
    np.testing.assert_array_equal(a.position, b.position)
    assert not np.array_equal(a.position, c.position)


def test_a_dropped_frame_does_not_shift_the_noise_of_later_frames() -> None:
    times = np.arange(20) / 100.0
    plain = run(MocapEmulator(MocapConfig()), times)
    gapped = run(MocapEmulator(MocapConfig(dropouts_s=((0.05, 0.1),))), times)
    np.testing.assert_array_equal(plain[15].position, gapped[15].position)


def test_bad_inputs_are_rejected_naming_the_argument() -> None:
    mocap = MocapEmulator(MocapConfig())
    with pytest.raises(ValueError, match="p_true"):
        mocap.capture(0.0, np.array([0.0, math.nan, 0.0]), R_TRUE)
    with pytest.raises(ValueError, match="R_true"):
        mocap.capture(0.0, P_TRUE, 2.0 * R_TRUE)
    with pytest.raises(ValueError, match="t"):
        mocap.capture(math.inf, P_TRUE, R_TRUE)


def test_a_batch_captures_exactly_what_each_emulator_captures() -> None:
    cfgs = [MocapConfig(seed=3), MocapConfig(seed=4, dropout_probability=0.3),
            MocapConfig(seed=3, position_noise_m=0.01, attitude_noise_deg=20.0,
                        dropouts_s=((0.5, 1.5),), pivot_height_m=0.05),
            MocapConfig(seed=5, dropouts_s=((0.3, 0.4),), freezes_s=((0.35, 0.6), (2.0, 2.5)))]
    times = np.arange(700) / 100.0  # more than two blocks of draws
    batch = MocapBatch(cfgs)
    idx = np.arange(len(cfgs))
    n = len(cfgs)
    got = [batch.capture(idx, np.full(n, t), np.tile(P_TRUE, (n, 1)) + t,
                         np.tile(R_TRUE, (n, 1, 1))) for t in times]
    for i, cfg in enumerate(cfgs):
        single = MocapEmulator(cfg)
        for (delivered, position, rotation), t in zip(got, times, strict=True):
            frame = single.capture(float(t), P_TRUE + t, R_TRUE)
            assert delivered[i] == (frame is not None)
            if frame is not None:
                np.testing.assert_array_equal(position[i], frame.position)
                np.testing.assert_allclose(rotation[i], frame.rotation, rtol=0, atol=1e-15)
        stats = single.stats
        assert (batch.captured[i], batch.dropped_random[i], batch.dropped_scheduled[i]) == (
            stats.captured, stats.dropped_random, stats.dropped_scheduled)
