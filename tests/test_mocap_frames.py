"""Frame conventions (gcs_hybrid.mocap.frames): properties and known poses."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gcs_hybrid.mocap.frames import FRAMES, frame_conversion
from gcs_hybrid.rotations import quat_from_axis_angle, quat_to_matrix, rot_z

finite = st.floats(-100.0, 100.0, allow_nan=False)
positions = st.tuples(finite, finite, finite).map(np.array)
quaternions = (st.tuples(*[st.floats(-1.0, 1.0)] * 4).map(np.array)
               .filter(lambda q: np.linalg.norm(q) > 0.1).map(lambda q: q / np.linalg.norm(q)))
frames = st.sampled_from(FRAMES)


def assert_rotation(r: np.ndarray) -> None:
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("frame", FRAMES)
def test_change_of_frame_is_a_signed_permutation_rotation(frame: str) -> None:
    conv = frame_conversion(frame)
    assert_rotation(conv.matrix)
    assert set(np.abs(conv.matrix).sum(axis=0)) == {1.0}
    np.testing.assert_allclose(quat_to_matrix(conv.quaternion), conv.matrix, atol=1e-15)


@given(frames, quaternions)
def test_rotation_stays_orthonormal_right_handed(frame: str, q: np.ndarray) -> None:
    conv = frame_conversion(frame)
    assert_rotation(conv.rotation(quat_to_matrix(q)))


@given(frames, quaternions)
def test_quaternion_and_matrix_conversions_agree(frame: str, q: np.ndarray) -> None:
    conv = frame_conversion(frame)
    q_ned = conv.attitude(q)
    assert np.linalg.norm(q_ned) == pytest.approx(1.0, abs=1e-12)
    assert q_ned[0] == pytest.approx(q[0], abs=1e-12)  # conjugation keeps the angle
    np.testing.assert_allclose(quat_to_matrix(q_ned), conv.rotation(quat_to_matrix(q)),
                               atol=1e-12)


@given(frames, positions, quaternions)
def test_round_trip(frame: str, p: np.ndarray, q: np.ndarray) -> None:
    conv = frame_conversion(frame)
    back = conv.inverse()
    np.testing.assert_allclose(back.position(conv.position(p)), p, atol=1e-12)
    np.testing.assert_allclose(back.attitude(conv.attitude(q)), q, atol=1e-12)
    r = quat_to_matrix(q)
    np.testing.assert_allclose(back.rotation(conv.rotation(r)), r, atol=1e-12)


@given(frames, positions, quaternions, st.tuples(finite, finite, finite).map(np.array))
def test_body_vectors_map_consistently(frame: str, p: np.ndarray, q: np.ndarray,
                                       v_body: np.ndarray) -> None:
    """A body point b at world p + R b in the source frame is at p_ned + R_ned (T b) in NED."""
    conv = frame_conversion(frame)
    r = quat_to_matrix(q)
    world_src = p + r @ v_body
    world_ned = conv.position(p) + conv.rotation(r) @ (conv.matrix @ v_body)
    np.testing.assert_allclose(conv.position(world_src), world_ned, atol=1e-9)


def test_ned_is_identity() -> None:
    conv = frame_conversion("ned")
    q = quat_from_axis_angle(np.array([0.3, -0.2, 1.0]))
    np.testing.assert_array_equal(conv.position([1.0, 2.0, 3.0]), [1.0, 2.0, 3.0])
    np.testing.assert_allclose(conv.attitude(q), q, atol=1e-15)


def test_zup_known_pose() -> None:
    """Z-up: 3 m up, 2 m west; a 90 deg turn to the left (about z up) is yaw -90 deg in NED."""
    conv = frame_conversion("zup")
    np.testing.assert_allclose(conv.position([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0])
    q_left = quat_from_axis_angle(np.array([0.0, 0.0, math.pi / 2]))
    np.testing.assert_allclose(quat_to_matrix(conv.attitude(q_left)), rot_z(-math.pi / 2),
                               atol=1e-15)
    # body y (left) -> FRD -y; world z up -> NED -z
    np.testing.assert_allclose(conv.matrix @ [0.0, 1.0, 0.0], [0.0, -1.0, 0.0])


def test_yup_known_pose() -> None:
    """Y-up: 2 m up, 3 m east; a 90 deg turn to the left (about y up) is yaw -90 deg in NED."""
    conv = frame_conversion("yup")
    np.testing.assert_allclose(conv.position([1.0, 2.0, 3.0]), [1.0, 3.0, -2.0])
    q_left = quat_from_axis_angle(np.array([0.0, math.pi / 2, 0.0]))
    np.testing.assert_allclose(quat_to_matrix(conv.attitude(q_left)), rot_z(-math.pi / 2),
                               atol=1e-15)
    # a 30 deg nose-up pitch (about the body z = right axis, right hand: x towards y up)
    q_up = quat_from_axis_angle(np.array([0.0, 0.0, math.radians(30.0)]))
    nose = quat_to_matrix(conv.attitude(q_up)) @ [1.0, 0.0, 0.0]
    np.testing.assert_allclose(nose, [math.cos(math.radians(30)), 0.0, -0.5], atol=1e-15)


def test_unknown_frame() -> None:
    with pytest.raises(ValueError, match="ned, zup, yup"):
        frame_conversion("enu")
