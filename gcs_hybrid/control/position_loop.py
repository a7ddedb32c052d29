"""Position level (Section 4, eqs. 11-18; appendix eqs. 58-64), with L(p, v) = I3.

Functions take the tracking errors p0 = p - p_d, v0 = v - p_d' (eq. 11) in NED [m, m/s] and
work on plain arrays or :class:`~gcs_hybrid.control.autodiff.Jet` values alike.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs_hybrid.control.saturation import Saturation
from gcs_hybrid.rotations import E3


@dataclass(frozen=True)
class PositionGains:
    """kp, kv (eq. 17), kz (integral), beta (the P of eq. 18), K-saturation sigma_K."""

    kp: float
    kv: float
    kz: float
    beta: float
    sat: Saturation

    @property
    def P(self) -> np.ndarray:
        """P = [[kv beta / kp, -beta], [-beta, kp]] (eq. 18)."""
        return np.array([[self.p11, self.p12], [self.p12, self.p22]])

    @property
    def p11(self) -> float:
        return self.kv * self.beta / self.kp

    @property
    def p12(self) -> float:
        return -self.beta

    @property
    def p22(self) -> float:
        return self.kp


def virtual_input(g: PositionGains, p0: Any, v0: Any, z: Any, a_d: Any, grav: float) -> Any:
    """mu = -Sigma_K(kp p0 + kv v0) - Sigma_K(z) - g e3 + p_d'' [m/s^2] (eq. 17)."""
    return -g.sat(g.kp * p0 + g.kv * v0) - g.sat(z) - grav * E3 + a_d  # eq. (17)


def vbar0(g: PositionGains, p0: np.ndarray, v0: np.ndarray) -> float:
    """Vbar0 = sum_i 1/2 [s_i, v0_i] P [s_i, v0_i]^T + int_0^{rt_i} sigma_K (eq. 18)."""
    rt = g.kp * p0 + g.kv * v0
    s = g.sat(rt)
    quad = g.p11 * (s @ s) + 2.0 * g.p12 * (s @ v0) + g.p22 * (v0 @ v0)
    return float(0.5 * quad + np.sum(g.sat.integral(rt)))  # eq. (18)


def grad_v0_vbar0(g: PositionGains, p0: Any, v0: Any) -> Any:
    """D_v0(Vbar0)^T, the gradient of eq. (18) with respect to v0 (3-vector)."""
    rt = g.kp * p0 + g.kv * v0
    return grad_v0_vbar0_from(g, g.sat(rt), g.sat.deriv(rt), v0)


def grad_v0_vbar0_from(g: PositionGains, s: Any, ds: Any, v0: Any) -> Any:
    """:func:`grad_v0_vbar0` from s = Sigma_K(rt) and ds = Sigma_K'(rt), rt = kp p0 + kv v0."""
    return g.kv * ds * (g.p11 * s + g.p12 * v0) + (g.p12 + g.kv) * s + g.p22 * v0


def grad_p0_vbar0(g: PositionGains, p0: np.ndarray, v0: np.ndarray) -> np.ndarray:
    """D_p0(Vbar0)^T (used by the Lyapunov checks)."""
    rt = g.kp * p0 + g.kv * v0
    s = g.sat(rt)
    return g.kp * g.sat.deriv(rt) * (g.p11 * s + g.p12 * v0) + g.kp * s


def integral_rate(g: PositionGains, p0: Any, v0: Any) -> Any:
    """z' = kz L^T D_v0(Vbar0)^T (after eq. 17, L = I)."""
    return g.kz * grad_v0_vbar0(g, p0, v0)


def w0_rate(g: PositionGains, p0: np.ndarray, v0: np.ndarray) -> float:
    """W0 >= 0 with dVbar0/dt = -W0 along v0' = -Sigma_K(rt) (eq. 64, divided by kz):
    W0 = (kv - beta)|s|^2 + (beta/kp) sum_i sigma_K'(rt_i) (kp v0_i - kv s_i)^2."""
    rt = g.kp * p0 + g.kv * v0
    s = g.sat(rt)
    ds = g.sat.deriv(rt)
    return float((g.kv - g.beta) * s @ s
                 + (g.beta / g.kp) * np.sum(ds * (g.kp * v0 - g.kv * s) ** 2))


def v0_lyapunov(g: PositionGains, p0: np.ndarray, v0: np.ndarray, z: np.ndarray,
                b: np.ndarray) -> float:
    """V0 = kz Vbar0 + sum_i (int_0^|z_i| sigma_K + int_0^|b_i| sigma_K^-1) - b^T z (eq. 60).

    Needs |b|_inf < K (Lemma 1)."""
    return float(g.kz * vbar0(g, p0, v0) + np.sum(g.sat.integral(z))
                 + np.sum(g.sat.inverse_integral(b)) - b @ z)  # eq. (60)
