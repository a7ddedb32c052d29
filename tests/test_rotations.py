"""Rotations and quaternions: properties on random inputs (hypothesis)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gcs_hybrid.rotations import (
    euler_zyx_to_matrix,
    matrix_to_euler_zyx,
    pi_matrix,
    quat_conjugate,
    quat_from_axis_angle,
    quat_from_matrix,
    quat_multiply,
    quat_to_matrix,
    rotation_from_vector,
    skew,
    vee,
)

finite = st.floats(-10.0, 10.0, allow_nan=False)
vec3 = arrays(float, 3, elements=finite)
quat = arrays(float, 4, elements=finite).filter(lambda q: np.linalg.norm(q) > 1e-3).map(
    lambda q: q / np.linalg.norm(q))


@given(vec3, vec3)
def test_skew_is_the_cross_product_and_vee_inverts_it(a, b):
    np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), atol=1e-12)
    np.testing.assert_allclose(vee(skew(a)), a)


@given(quat)
def test_eq_2_gives_a_rotation_and_the_double_cover(q):
    R = quat_to_matrix(q)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(quat_to_matrix(-q), R, atol=1e-12)


@given(quat)
def test_quaternion_from_matrix_recovers_q_up_to_sign(q):
    p = quat_from_matrix(quat_to_matrix(q))
    assert p[0] >= 0
    assert abs(p @ q) == pytest.approx(1.0, abs=1e-9)


@given(quat, quat)
def test_the_product_composes_rotations(q, p):
    np.testing.assert_allclose(quat_to_matrix(quat_multiply(q, p)),
                               quat_to_matrix(q) @ quat_to_matrix(p), atol=1e-12)
    np.testing.assert_allclose(quat_multiply(q, quat_conjugate(q)), [1.0, 0, 0, 0], atol=1e-12)


@given(quat, vec3)
def test_quaternion_kinematics_match_the_rotation_kinematics(q, w):
    """q' = 1/2 Pi(q) w  <=>  R' = R S(w)."""
    h = 1e-7
    R_dot = (quat_to_matrix(q + h * 0.5 * pi_matrix(q) @ w)
             - quat_to_matrix(q - h * 0.5 * pi_matrix(q) @ w)) / (2 * h)
    np.testing.assert_allclose(R_dot, quat_to_matrix(q) @ skew(w), atol=1e-6)


@given(vec3)
def test_rodrigues_and_the_axis_angle_quaternion_agree(v):
    np.testing.assert_allclose(rotation_from_vector(v), quat_to_matrix(quat_from_axis_angle(v)),
                               atol=1e-12)


@settings(max_examples=200)
@given(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
def test_zyx_euler_angles_round_trip_away_from_the_singularity(yaw, pitch, roll):
    np.testing.assert_allclose(matrix_to_euler_zyx(euler_zyx_to_matrix(yaw, pitch, roll)),
                               (yaw, pitch, roll), atol=1e-9)


@pytest.mark.parametrize("R", [np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]),
                               np.diag([-1.0, -1.0, 1.0])])
def test_half_turns_are_well_conditioned(R):
    np.testing.assert_allclose(quat_to_matrix(quat_from_matrix(R)), R, atol=1e-15)
