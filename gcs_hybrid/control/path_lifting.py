"""Robust quaternion path lifting with memory (Mayhew, Sanfelice, Teel 2013; eq. 55).

A measured rotation matrix has two quaternions {q, -q}. The lift keeps a memory q_hat and uses
the one closest to it, Phi(q_hat, R) = argmax_{p in Q(R)} q_hat^T p; the memory jumps to that
quaternion when the Euclidean distance |q_hat - q1| reaches alpha (0 < alpha < sqrt 2; NOTES.md:
eq. (55) prints a dot product where a distance is meant). Along any continuous attitude path q1 is
continuous, and the hysteresis makes it robust to measurement noise.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gcs_hybrid.control.autodiff import Jet, vee
from gcs_hybrid.rotations import pi_matrix, quat_from_rotation, quat_from_rotation_batch


def lift(q_hat: np.ndarray | None, R1: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """(q1, new memory) for the rotation R1, given the memory ``q_hat`` (None: first sample,
    which takes the quaternion with eta >= 0). R1 must be a rotation (it is not checked)."""
    q = quat_from_rotation(R1)
    if q_hat is None:
        return q, q
    if q_hat @ q < 0.0:  # Phi(q_hat, R1)
        q = -q
    d = q_hat - q
    if math.sqrt(d @ d) >= alpha:  # memory jump (eq. 55, Euclidean form)
        return q, q
    return q, q_hat


def lift_batch(q_hat: np.ndarray, has_memory: np.ndarray, R1: np.ndarray,
               alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`lift` on stacks: memories ``q_hat`` (n, 4) (rows with ``has_memory`` False are a
    first sample), rotations ``R1`` (n, 3, 3), thresholds ``alpha`` (n,). Returns (q1, new
    memory), both (n, 4)."""
    q = quat_from_rotation_batch(R1)
    flip = has_memory & (np.einsum("ij,ij->i", q_hat, q) < 0.0)  # Phi(q_hat, R1)
    q[flip] *= -1.0
    d = q_hat - q
    anchor = ~has_memory | (np.sqrt(np.einsum("ij,ij->i", d, d)) >= alpha)  # eq. (55)
    return q, np.where(anchor[:, None], q, q_hat)


def error_quaternion(q1: np.ndarray, R: Any, R0: Any) -> Any:
    """q1 as a function of R and R0 for automatic differentiation.

    The value is the lifted ``q1`` of R1 = R R0^T (eq. 21); when R or R0 carry tangents, q1's are
    q1' = 1/2 Pi(q1) R0 (w_R - w_0) with w_R = vee(R^T R'), w_0 = vee(R0^T R0') (eq. 24)."""
    if not isinstance(R, Jet) and not isinstance(R0, Jet):
        return q1
    R0v = R0.val if isinstance(R0, Jet) else np.asarray(R0)
    rel = 0.0
    if isinstance(R, Jet):
        rel = rel + vee(R.val.T @ R.tan)
    if isinstance(R0, Jet):
        rel = rel - vee(R0v.T @ R0.tan)
    tan = 0.5 * (np.asarray(rel) @ R0v.T) @ pi_matrix(q1).T  # eq. (24)
    return Jet(q1, tan)
