"""One physics step of the rate plant (the identified Blade mQX, NOTES.md) on components.

Written once on plain components so that it runs on floats (the SITL vehicle's one-step chunks,
:class:`gcs_hybrid.sim.dynamics.RatePlant`) and on CasADi symbols (traced and compiled for many
steps or many flights at once, :mod:`gcs_hybrid.sim.compiled_rate`): the arithmetic is the same
expression in both.

Frames and units: NED inertial (z down, gravity +g e3), FRD body, SI units, radians; q = [eta,
eps] scalar first, body (FRD) -> NED.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np


class StepFunctions(NamedTuple):
    """The elementary functions a step uses, for the number type it runs on."""

    sqrt: Callable[[Any], Any]
    sin: Callable[[Any], Any]
    cos: Callable[[Any], Any]
    fmax: Callable[[Any, Any], Any]


FLOAT_OPS = StepFunctions(math.sqrt, math.sin, math.cos, max)


def lag_magnus(dur: Any, lam: float) -> tuple[Any, Any]:
    """The coefficients of d and of (w_cmd x d) in the rotation vector of a step of ``dur`` [s]
    that starts with the lagged rate w(s) = w_cmd + d e^(-lam s) (floats or arrays alike):
    Omega = dur w_cmd + m1 d + m2 (w_cmd x d), two-term Magnus, with
    Omega_2 = -1/2 int_0^dur int_0^s1 w(s1) x w(s2) = m2 (w_cmd x d)."""
    one_minus = -np.expm1(-lam * dur)
    double = dur * (2.0 - one_minus) / lam - 2.0 * one_minus / lam**2
    return one_minus / lam, -0.5 * double


def step_coefficients(h: float, lam: float) -> tuple[float, ...]:
    """What one step of ``h`` [s] of :func:`rate_step` needs of the lag ``lam`` [rad/s] only:
    (m1, m2 of the full step, m1, m2 of the half step, e^(-lam h), e^(-lam h / 2))."""
    (m1, m2), (m1h, m2h) = (tuple(float(m) for m in lag_magnus(dur, lam)) for dur in (h, 0.5 * h))
    return m1, m2, m1h, m2h, math.exp(-lam * h), math.exp(-0.5 * lam * h)


def quat_times(q: Sequence[Any], d: Sequence[Any]) -> tuple[Any, ...]:
    """The Hamilton product q (x) d of two quaternions (w, x, y, z) given as components."""
    w0, x0, y0, z0 = q
    a, b, c, e = d
    return (w0 * a - x0 * b - y0 * c - z0 * e, w0 * b + x0 * a + y0 * e - z0 * c,
            w0 * c + y0 * a + z0 * b - x0 * e, w0 * e + z0 * a + x0 * c - y0 * b)


def thrust_axis(qw: Any, qx: Any, qy: Any, qz: Any) -> tuple[Any, Any, Any]:
    """R(q) e3, the body z axis in NED, from the quaternion's components (floats or arrays)."""
    return (2.0 * (qx * qz + qw * qy), 2.0 * (qy * qz - qw * qx),
            qw * qw - qx * qx - qy * qy + qz * qz)


def rate_step(q: Sequence[Any], w: Sequence[Any], v: Sequence[Any], p: Sequence[Any],
              thrust: Any, rates: Sequence[Any], thrust_cmd: Any, h: Any,
              coefficients: Sequence[Any], accel_per_N: Any, g: Sequence[Any],
              ops: StepFunctions = FLOAT_OPS) -> tuple[tuple[Any, ...], tuple[Any, ...], list[Any],
                                             list[Any], Any]:
    """One step of ``h`` [s] from the state (q, w [rad/s FRD], v [m/s], p [m], thrust [N]) under
    the constant command (``rates`` [rad/s FRD], ``thrust_cmd`` [N]), already clipped.

    The lags' exact solution w(s) = rates + d e^(-lam s), T(s) = thrust_cmd + dT e^(-lam s)
    drives eq. (4c) by the two-term Magnus expansion of the step's rotation, and eq. (4b) by
    Simpson's rule for the thrust along -R e3 (exact for ``g`` = g e3 + b [m/s^2 NED]).
    ``coefficients`` = (m1, m2 of the full step, m1, m2 of the half step, e^(-lam h),
    e^(-lam h / 2)) (:func:`step_coefficients`); ``accel_per_N`` the
    thrust efficiency over the mass [1/kg].

    Returns (q normalised, w, v, p, thrust) at the step's end, in free flight (no floor).
    """
    cx, cy, cz = rates
    dx, dy, dz = w[0] - cx, w[1] - cy, w[2] - cz
    ex, ey, ez = cy * dz - cz * dy, cz * dx - cx * dz, cx * dy - cy * dx
    dthrust = thrust - thrust_cmd
    m1_end, m2_end, m1_mid, m2_mid, e_end, e_mid = coefficients
    points = []  # the quaternions at the end of the step, then at its middle
    for dur, m1, m2 in ((h, m1_end, m2_end), (0.5 * h, m1_mid, m2_mid)):
        # eq. (4c): the step's rotation vector, two-term Magnus.
        ox, oy, oz = (dur * cx + m1 * dx + m2 * ex, dur * cy + m1 * dy + m2 * ey,
                      dur * cz + m1 * dz + m2 * ez)
        theta = ops.sqrt(ox * ox + oy * oy + oz * oz)
        k = ops.sin(0.5 * theta) / ops.fmax(theta, 1e-300)
        points.append(quat_times(q, (ops.cos(0.5 * theta), ox * k, oy * k, oz * k)))
    # eq. (4b): thrust along -R e3, lagged, at the start, end and middle of the step.
    acc = []
    for qi, decay in zip((q, *points), (1.0, e_end, e_mid), strict=True):
        f = -accel_per_N * (thrust_cmd + dthrust * decay)
        acc.append([r * f for r in thrust_axis(*qi)])
    a0, a1, am = acc
    # eqs. (4a), (4b): Simpson's rule for the thrust, exact for g e3 + b.
    v1 = [vi + h / 6.0 * (x0 + x1 + 4.0 * xm) + gi * h
          for vi, x0, x1, xm, gi in zip(v, a0, a1, am, g, strict=True)]
    p1 = [pi + vi * h + h * h / 6.0 * (x0 + 2.0 * xm) + 0.5 * gi * h * h
          for pi, vi, x0, xm, gi in zip(p, v, a0, am, g, strict=True)]
    q_end = points[0]
    norm = ops.sqrt(sum(qi * qi for qi in q_end))
    return (tuple(qi / norm for qi in q_end), (cx + dx * e_end, cy + dy * e_end, cz + dz * e_end),
            v1, p1, thrust_cmd + dthrust * e_end)
