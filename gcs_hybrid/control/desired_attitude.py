"""The commanded attitude R0 (eqs. 13-16) and its angular velocity (eqs. 22-23).

R0 = Rot(a -> n) R_d with a = R_d e3 and n = -mu/|mu|: the rotation closest to R_d whose thrust
axis -R0 e3 points along mu (eq. 8 with X_mu of eq. 14). Rot(a -> n) has the quaternion
[1 + a.n, a x n] / sqrt(2 (1 + a.n)), which gives its angular velocity in closed form.
Works on plain arrays and on :class:`~gcs_hybrid.control.autodiff.Jet` values.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs_hybrid import rotations
from gcs_hybrid.control.autodiff import column, cross, fn, skew, transpose
from gcs_hybrid.rotations import E3

_I3 = np.eye(3)


def thrust(mass: float, mu: Any) -> Any:
    """T = m |mu| [N] (eq. 13)."""
    return mass * fn(np.sqrt, mu @ mu)  # eq. (13)


@dataclass
class DesiredAttitude:
    """R0 and what its derivatives are built from (all NED / body FRD)."""

    mu_norm: Any  #: |mu| [m/s^2]
    n: Any  #: -mu/|mu|, the desired thrust-axis direction R0 e3
    a: Any  #: R_d e3
    gamma: Any  #: a x n (eq. 16)
    c: Any  #: a . n
    Q: Any  #: Rot(a -> n)
    R0: Any  #: Q R_d (eq. 15)


def desired_attitude(mu: Any, R_d: Any) -> DesiredAttitude:
    """R0(r, X_mu) of eqs. (15)-(16). Singular only where a . n = -1, which eq. (7) excludes."""
    mu_norm = fn(np.sqrt, mu @ mu)
    n = -mu / mu_norm
    a = column(R_d, 2)
    gamma = cross(a, n)  # eq. (16)
    c = a @ n
    S = skew(gamma)
    Q = _I3 + S + (S @ S) / (1.0 + c)  # eq. (15)
    return DesiredAttitude(mu_norm, n, a, gamma, c, Q, Q @ R_d)


def body_rate(d: DesiredAttitude, mu_dot: Any, R_d: Any, w_d: Any) -> Any:
    """w0 = vee(R0^T R0') [rad/s, body] (eq. 23) given mu' and the reference's w_d.

    With R0 = Q R_d: w0 = R_d^T w_Q + w_d, and from Q's quaternion
    w_Q = ((1 + c) gamma' - c' gamma - gamma x gamma') / (1 + c)."""
    n_dot = -(mu_dot - d.n * (d.n @ mu_dot)) / d.mu_norm
    a_dot = R_d @ cross(w_d, E3)
    gamma_dot = cross(a_dot, d.n) + cross(d.a, n_dot)
    c_dot = a_dot @ d.n + d.a @ n_dot
    w_q = ((1.0 + d.c) * gamma_dot - c_dot * d.gamma - cross(d.gamma, gamma_dot)) / (1.0 + d.c)
    return transpose(R_d) @ w_q + w_d  # eq. (23)


def body_rate_jacobian_mu(d: DesiredAttitude, R_d: np.ndarray) -> np.ndarray:
    """d w0 / d mu' (3x3, plain arrays): the linear part of :func:`body_rate` in mu'.

    w_Q = M n' with M = S(a) - (gamma a^T + a gamma^T)/(1 + c) (using S(gamma) S(a) = a gamma^T,
    as gamma is normal to a), and n' = -(I - n n^T) mu' / |mu|."""
    a, n, gamma = d.a, d.n, d.gamma
    M = rotations.skew(a) - (np.outer(gamma, a) + np.outer(a, gamma)) / (1.0 + d.c)
    return R_d.T @ ((np.outer(M @ n, n) - M) / d.mu_norm)
