"""Motion-capture frame conventions, converted once at the input to NED world / FRD body (pure).

A mocap system reports a pose in its own world frame W_s and body frame B_s. Each convention
below is a signed permutation T (a rotation, det T = +1) that maps the system's coordinates to
NED, and the *same* T maps its body axes to FRD (the systems' body conventions are the world
convention carried by the body: forward along the world's north-pointing axis at zero rotation):

- ``ned``: W_s = NED, B_s = FRD. T = I.
- ``zup``: x north, y west, z up; body x forward, y left, z up (Vicon, Qualisys, OptiTrack
  with Z up). North = x, east = -y, down = -z: T = diag(1, -1, -1), a rotation by pi about north.
- ``yup``: x north, y up, z east; body x forward, y up, z right (OptiTrack Motive's default
  Y-up). North = x, east = z, down = -y::

      T = [[1, 0, 0],
           [0, 0, 1],
           [0, -1, 0]]   = Rx(-pi/2), a rotation by -90 deg about north.

With v_ned = T v_s for world vectors and v_frd = T v_bs for body vectors, a pose (p_s, R_s), R_s
mapping body to world, becomes p_ned = T p_s and R_ned = T R_s T^T; for quaternions
q_ned = q_T (x) q_s (x) q_T^* (q_T the unit quaternion of T), which keeps the scalar part.
Quaternions are scalar first [w, x, y, z] as in :mod:`gcs_hybrid.rotations`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs_hybrid.rotations import quat_conjugate, quat_from_rotation

_MATRICES = {
    "ned": np.eye(3),
    "zup": np.diag([1.0, -1.0, -1.0]),
    "yup": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
}

#: The conventions :func:`frame_conversion` knows (``MocapInputConfig.frame``).
FRAMES = tuple(_MATRICES)


@dataclass(frozen=True, eq=False)
class FrameConversion:
    """The change of frame from a mocap convention to NED/FRD (or back, see :meth:`inverse`).

    ``matrix`` is T (3x3, orthonormal, det +1); ``quaternion`` is its unit quaternion q_T
    [w, x, y, z] with w >= 0.
    """

    name: str
    matrix: np.ndarray
    quaternion: np.ndarray

    def position(self, p: np.ndarray) -> np.ndarray:
        """T p: a position (or any world vector) [m], shape (3,) or (..., 3)."""
        return np.asarray(p, dtype=float) @ self.matrix.T

    def rotation(self, r: np.ndarray) -> np.ndarray:
        """T R T^T: a body-to-world rotation matrix (3, 3) or a stack (..., 3, 3)."""
        return self.matrix @ np.asarray(r, dtype=float) @ self.matrix.T

    def attitude(self, q: np.ndarray) -> np.ndarray:
        """q_T (x) q (x) q_T^*: a body-to-world quaternion [w, x, y, z] (scalar part kept; the
        norm is kept too, so a non-unit input stays visibly non-unit). Conjugation by q_T turns
        the vector part by R(q_T) = T, so this is [w, T (x, y, z)]."""
        q = np.asarray(q, dtype=float)
        return np.concatenate([q[..., :1], q[..., 1:] @ self.matrix.T], axis=-1)

    def inverse(self) -> FrameConversion:
        """The conversion back from NED/FRD to this convention (T^T)."""
        return FrameConversion(f"{self.name}^-1", self.matrix.T.copy(),
                               quat_conjugate(self.quaternion))


def frame_conversion(frame: str) -> FrameConversion:
    """The conversion from convention ``frame`` (one of :data:`FRAMES`) to NED/FRD.

    Raises ValueError naming the known conventions otherwise.
    """
    if frame not in _MATRICES:
        raise ValueError(f"mocap frame: expected one of {', '.join(FRAMES)}, got {frame!r}")
    t = _MATRICES[frame].copy()
    return FrameConversion(frame, t, quat_from_rotation(t))
