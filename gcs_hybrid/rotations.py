"""Rotations and unit quaternions (pure numpy, no state).

Conventions (as the paper and MAVLink): q = [eta, eps] scalar first; R(q) maps body (FRD)
vectors to the inertial (NED) frame; w is the body angular velocity, R' = R S(w),
q' = 1/2 Pi(q) w.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

E3 = np.array([0.0, 0.0, 1.0])
_I3 = np.eye(3)


def skew(w: np.ndarray) -> np.ndarray:
    """S(w), the cross-product matrix: S(a) b = a x b. Works on stacks ``(..., 3)``."""
    w = np.asarray(w)
    if w.shape == (3,):  # the common case, on plain floats
        x, y, z = w.tolist()
        return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    out = np.zeros(w.shape[:-1] + (3, 3), dtype=w.dtype)
    out[..., 0, 1], out[..., 0, 2] = -w[..., 2], w[..., 1]
    out[..., 1, 0], out[..., 1, 2] = w[..., 2], -w[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -w[..., 1], w[..., 0]
    return out


def vee(m: np.ndarray) -> np.ndarray:
    """Inverse of :func:`skew` on the skew-symmetric part of ``m`` (``(..., 3, 3)``; one matrix
    on plain floats, the same arithmetic)."""
    m = np.asarray(m)
    if m.shape == (3, 3):
        (_, m01, m02), (m10, _, m12), (m20, m21, _) = m.tolist()
        return np.array((0.5 * (m21 - m12), 0.5 * (m02 - m20), 0.5 * (m10 - m01)))
    return 0.5 * np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                           m[..., 1, 0] - m[..., 0, 1]], axis=-1)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """R(q) = I + 2 eta S(eps) + 2 S(eps)^2 (eq. 2)."""
    q = np.asarray(q, dtype=float)
    s = skew(q[..., 1:])
    return _I3 + 2.0 * q[..., 0, None, None] * s + 2.0 * s @ s  # eq. (2)


def pi_matrix(q: np.ndarray) -> np.ndarray:
    """Pi(q) = [-eps^T; eta I + S(eps)] (4x3), so that q' = 1/2 Pi(q) w."""
    q = np.asarray(q, dtype=float)
    return np.vstack([-q[1:], q[0] * _I3 + skew(q[1:])])


def quat_multiply(q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Hamilton product q (x) p, with R(q (x) p) = R(q) R(p)."""
    q, p = np.asarray(q, dtype=float), np.asarray(p, dtype=float)
    w1, v1 = q[..., 0], q[..., 1:]
    w2, v2 = p[..., 0], p[..., 1:]
    w = w1 * w2 - np.sum(v1 * v2, axis=-1)
    v = w1[..., None] * v2 + w2[..., None] * v1 + np.cross(v1, v2)
    return np.concatenate([w[..., None], v], axis=-1)


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """[eta, -eps]: the inverse of a unit quaternion."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[..., :1], -q[..., 1:]], axis=-1)


def quat_from_axis_angle(axis_angle: np.ndarray) -> np.ndarray:
    """Unit quaternion of the rotation vector ``theta * axis`` [rad] (exact, also near 0)."""
    v = np.asarray(axis_angle, dtype=float)
    theta = np.linalg.norm(v, axis=-1, keepdims=True)
    half = 0.5 * theta
    # sin(x)/x written with np.sinc, which is exact at 0.
    scale = 0.5 * np.sinc(half / np.pi)
    return np.concatenate([np.cos(half), scale * v], axis=-1)


def _rodrigues(x: Any, y: Any, z: Any, a: Any, b: Any) -> tuple[tuple[Any, ...], ...]:
    """The rows of I + a S(v) + b S(v)^2 for v = (x, y, z) (floats or arrays alike)."""
    return ((1.0 - b * (y * y + z * z), b * x * y - a * z, b * x * z + a * y),
            (b * x * y + a * z, 1.0 - b * (x * x + z * z), b * y * z - a * x),
            (b * x * z - a * y, b * y * z + a * x, 1.0 - b * (x * x + y * y)))


def rotation_from_vector(v: np.ndarray) -> np.ndarray:
    """exp(S(v)): the rotation by |v| [rad] about v/|v| (Rodrigues' formula, exact near 0).

    Works on stacks ``(..., 3)`` -> ``(..., 3, 3)``; a single vector is done on plain floats."""
    if v.shape != (3,):
        x, y, z = np.moveaxis(np.asarray(v, dtype=float), -1, 0)
        th2 = x * x + y * y + z * z
        small = th2 < 1e-12
        safe = np.where(small, 1.0, th2)
        th = np.sqrt(safe)
        a = np.where(small, 1.0 - th2 / 6.0, np.sin(th) / th)
        b = np.where(small, 0.5 - th2 / 24.0, (1.0 - np.cos(th)) / safe)
        return np.moveaxis(np.array(_rodrigues(x, y, z, a, b)), (0, 1), (-2, -1))
    x, y, z = v.tolist()
    th2 = x * x + y * y + z * z
    if th2 < 1e-12:  # Taylor terms to the precision of the closed form
        a, b = 1.0 - th2 / 6.0, 0.5 - th2 / 24.0
    else:
        th = math.sqrt(th2)
        a, b = math.sin(th) / th, (1.0 - math.cos(th)) / th2
    return np.array(_rodrigues(x, y, z, a, b))


def quat_from_matrix(r: np.ndarray) -> np.ndarray:
    """A unit quaternion of R (Shepperd's method: well conditioned everywhere), with eta >= 0.

    Raises ValueError if ``r`` is not a finite 3x3 rotation matrix within 1e-6.
    """
    r = np.asarray(r, dtype=float)
    check_rotation(r, "rotation matrix")
    return quat_from_rotation(r)


def quat_from_rotation(r: np.ndarray) -> np.ndarray:
    """:func:`quat_from_matrix` for a matrix already known to be a rotation (no check)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r.tolist()
    tr = r00 + r11 + r22
    i, best = 0, tr  # the largest of (tr, r00, r11, r22), the first one on a tie
    for j, d in ((1, r00), (2, r11), (3, r22)):
        if d > best:
            i, best = j, d
    if i == 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = [0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s]
    elif i == 1:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        q = [(r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s]
    elif i == 2:
        s = 2.0 * math.sqrt(1.0 - r00 + r11 - r22)
        q = [(r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s]
    else:
        s = 2.0 * math.sqrt(1.0 - r00 - r11 + r22)
        q = [(r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s]
    a, b, c, d = q
    scale = (1.0 if a >= 0 else -1.0) / math.sqrt(a * a + b * b + c * c + d * d)
    return np.array((a * scale, b * scale, c * scale, d * scale))


def quat_from_rotation_batch(r: np.ndarray) -> np.ndarray:
    """:func:`quat_from_rotation` on a stack of rotations ``(n, 3, 3)`` -> ``(n, 4)``: the same
    branch (the largest of tr, r00, r11, r22, the first on a tie) and formulas per row."""
    r00, r01, r02 = r[:, 0, 0], r[:, 0, 1], r[:, 0, 2]
    r10, r11, r12 = r[:, 1, 0], r[:, 1, 1], r[:, 1, 2]
    r20, r21, r22 = r[:, 2, 0], r[:, 2, 1], r[:, 2, 2]
    tr = r00 + r11 + r22
    branch = np.argmax(np.stack((tr, r00, r11, r22), axis=1), axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):  # rows of the other branches
        s = 2.0 * np.sqrt(np.stack((1.0 + tr, 1.0 + r00 - r11 - r22, 1.0 - r00 + r11 - r22,
                                    1.0 - r00 - r11 + r22)))
        cand = np.stack((
            (0.25 * s[0], (r21 - r12) / s[0], (r02 - r20) / s[0], (r10 - r01) / s[0]),
            ((r21 - r12) / s[1], 0.25 * s[1], (r01 + r10) / s[1], (r02 + r20) / s[1]),
            ((r02 - r20) / s[2], (r01 + r10) / s[2], 0.25 * s[2], (r12 + r21) / s[2]),
            ((r10 - r01) / s[3], (r02 + r20) / s[3], (r12 + r21) / s[3], 0.25 * s[3])))
    q = cand[branch, :, np.arange(len(branch))]
    sign = np.where(q[:, 0] >= 0, 1.0, -1.0)
    return q * (sign / np.sqrt(np.einsum("ij,ij->i", q, q)))[:, None]


#: How far a matrix may be from a rotation: the largest entry of |R^T R - I|.
ROTATION_TOL = 1e-6


def check_rotation(r: np.ndarray, name: str, tol: float = ROTATION_TOL) -> None:
    """Raise ValueError naming ``name`` unless ``r`` is a finite rotation matrix within ``tol``."""
    if r.shape != (3, 3):
        raise ValueError(f"{name}: expected a 3x3 matrix, got shape {r.shape}")
    (a, b, c), (d, e, f), (g, h, i) = r.tolist()
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if not math.isfinite(det):
        raise ValueError(f"{name}: expected finite entries, got {r.tolist()!r}")
    err = float(np.abs(r.T @ r - _I3).max())
    if err > tol or det < 0:
        raise ValueError(f"{name}: expected an orthonormal matrix with det +1 "
                         f"(|R^T R - I| = {err:.2e}, det = {det:.3f})")


def rot_z(yaw: float) -> np.ndarray:
    """Rotation about the body z (down) axis by ``yaw`` [rad]."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def euler_zyx_to_matrix(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) [rad]."""
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def matrix_to_euler_zyx(r: np.ndarray) -> tuple[float, float, float]:
    """(yaw, pitch, roll) [rad] of R = Rz Ry Rx; for display only (singular at pitch = +-90 deg)."""
    (r00, _, _), (r10, _, _), (r20, r21, r22) = np.asarray(r, dtype=float).tolist()
    return math.atan2(r10, r00), -math.asin(min(max(r20, -1.0), 1.0)), math.atan2(r21, r22)


def quat_to_euler_zyx(q: np.ndarray) -> tuple[float, float, float]:
    """(yaw, pitch, roll) [rad] of a unit quaternion; display only."""
    return matrix_to_euler_zyx(quat_to_matrix(q))


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A rotation matrix drawn uniformly (Haar measure) on SO(3)."""
    q = rng.normal(size=4)
    return quat_to_matrix(q / np.linalg.norm(q))
