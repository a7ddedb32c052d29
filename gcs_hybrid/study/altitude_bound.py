"""The altitude a rate-and-thrust vehicle must lose to recover from a tilted start at rest.

Sweep (d) measures the altitude the hybrid law loses from tilts of 130-180 deg; this module gives
the physics' share of it. The vehicle is the mQX model of :mod:`gcs_hybrid.sim.dynamics`: the
commanded thrust clipped to [0, T_max] and each body-rate command to +-w_max,i, both through the
first-order lag x' = lam (x_cmd - x). Frames: NED (z down); the tilt theta is the angle between
the thrust axis -R e3 and up, -e3 (0: level, pi: upside down); the vertical acceleration is
z'' = g - (T / m) cos(theta).

Assumptions of both figures: at t = 0 the vehicle is at rest (v = 0, w = 0) with thrust T0 (the
simulator starts at hover, T0 = m g); no wind, no drag, thrust efficiency 1; the altitude lost is
the largest downward excursion max_t z(t) - z(0) [m], reached where z' returns to 0.

:func:`altitude_loss_lower_bound` is a lower bound over every admissible command:

- The thrust axis tilts back no faster than the roll/pitch part of w, |(w_x, w_y)|. From rest,
  each lagged rate obeys |w_i(t)| <= w_max,i (1 - e^(-lam t)), so
  theta(t) >= theta_min(t) = max(0, theta0 - W (t - (1 - e^(-lam t)) / lam)) with
  W = |(w_max,x, w_max,y)| (both axes at their limit at once). The bound lets the vehicle stop
  rotating at theta = 0 at once (the real lag needs braking), and ignores the yaw rate, which does
  not tilt the thrust axis.
- With T >= 0 a smaller tilt never accelerates the vehicle downwards more, so theta = theta_min is
  the best tilt at every instant; then z(t) is affine in the thrust command and the best command
  is bang-bang: zero (letting T0 decay, e^(-lam t)) while the thrust axis points down or nearly,
  T_max after one switch time, searched for here (tests/test_altitude_bound.py checks the single
  switch against a linear program over all piecewise-constant commands).

:func:`altitude_loss_single_axis_flip` is what one admissible manoeuvre loses, so an upper bound
on the least loss from a tilt about one roll/pitch axis (the sweep's starts are rolls about x):
the time-optimal bang-bang rate command about that axis through the lag (full rate, then full
reverse rate so that the rate reaches 0 as the tilt does), and the best single thrust switch.
From upside down the flip may turn about the body diagonal, both rates at their limit; it then
loses what the lower bound says, to 1 cm (4.8 m for the mQX): the bound is tight there.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: Time step of the quadrature [s]: the losses converge to about 1 mm at this step.
DT_S = 1e-3


@dataclass(frozen=True)
class Vehicle:
    """What limits the recovery: mass [kg], thrust limit [N], roll and pitch rate limits [rad/s],
    the lag's pole lam [rad/s], gravity [m/s^2] and the thrust at t = 0 [N] (None: hover, m g)."""

    mass_kg: float = 0.08
    max_thrust_N: float = 1.37
    max_rate_rad_s: tuple[float, float] = (math.radians(200.0), math.radians(200.0))
    lag_rad_s: float = 2.0 * math.pi * 1.5
    gravity_m_s2: float = 9.81
    initial_thrust_N: float | None = None

    @property
    def thrust0_N(self) -> float:
        hover = self.mass_kg * self.gravity_m_s2
        return min(hover, self.max_thrust_N) if self.initial_thrust_N is None \
            else self.initial_thrust_N


@dataclass(frozen=True)
class Recovery:
    """One recovery: altitude lost [m], the thrust switch time [s] (command 0 before, T_max
    after), the time the thrust axis is upright [s] and the time of the lowest point [s]."""

    loss_m: float
    switch_s: float
    upright_s: float
    bottom_s: float


def _horizon(vehicle: Vehicle, upright_s: float) -> float:
    """A time by which every candidate has stopped falling [s]: upright at ``upright_s``, the
    thrust at T_max within 6 lags, then the fastest fall so far braked at T_max / m - g."""
    net = vehicle.max_thrust_N / vehicle.mass_kg - vehicle.gravity_m_s2
    if net <= 0:
        raise ValueError(f"max_thrust_N: {vehicle.max_thrust_N} N cannot lift {vehicle.mass_kg} kg")
    t_full = upright_s + 6.0 / vehicle.lag_rad_s
    fall = t_full * (vehicle.gravity_m_s2 + vehicle.thrust0_N / vehicle.mass_kg)
    return t_full + fall / net + 1.0


def _thrust(vehicle: Vehicle, t: np.ndarray, switch_s: float) -> np.ndarray:
    """The lagged thrust [N] for the command 0 before ``switch_s`` and T_max after."""
    lam, t_max = vehicle.lag_rad_s, vehicle.max_thrust_N
    at_switch = vehicle.thrust0_N * math.exp(-lam * switch_s)
    after = t_max + (at_switch - t_max) * np.exp(-lam * np.maximum(t - switch_s, 0.0))
    return np.where(t < switch_s, vehicle.thrust0_N * np.exp(-lam * t), after)


def depth(vehicle: Vehicle, t: np.ndarray, cos_tilt: np.ndarray, thrust: np.ndarray) -> np.ndarray:
    """z(t) - z(0) [m, down] from rest for the thrust [N] and cos(tilt) sampled at ``t``
    (trapezoidal rule on z'' = g - T cos(theta) / m)."""
    acc = vehicle.gravity_m_s2 - thrust * cos_tilt / vehicle.mass_kg
    dt = np.diff(t)
    v = np.concatenate(([0.0], np.cumsum(0.5 * (acc[1:] + acc[:-1]) * dt)))
    return np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)))


def _best_switch(vehicle: Vehicle, t: np.ndarray, cos_tilt: np.ndarray,
                 upright_s: float) -> Recovery:
    """The single thrust switch that loses least, by a grid then a golden-section search (the
    loss is unimodal in the switch time: switching earlier pushes down while the thrust axis
    points down, later lets the fall grow)."""
    def loss(s: float) -> float:
        return float(depth(vehicle, t, cos_tilt, _thrust(vehicle, t, s)).max())

    grid = np.linspace(0.0, upright_s, 41)
    i = int(np.argmin([loss(s) for s in grid]))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    s = _golden(loss, lo, hi)
    z = depth(vehicle, t, cos_tilt, _thrust(vehicle, t, s))
    j = int(np.argmax(z))
    return Recovery(float(z[j]), s, upright_s, float(t[j]))


def _golden(f: Callable[[float], float], lo: float, hi: float, tol: float = 1e-4) -> float:
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo + (1 - ratio) * (hi - lo), lo + ratio * (hi - lo)
    fa, fb = f(a), f(b)
    while hi - lo > tol:
        if fa <= fb:
            hi, b, fb = b, a, fa
            a = lo + (1 - ratio) * (hi - lo)
            fa = f(a)
        else:
            lo, a, fa = a, b, fb
            b = lo + ratio * (hi - lo)
            fb = f(b)
    return 0.5 * (lo + hi)


def fastest_tilt(vehicle: Vehicle, tilt_rad: float, t: np.ndarray) -> np.ndarray:
    """theta_min(t) [rad]: no attitude from rest at ``tilt_rad`` is nearer upright at ``t``."""
    lam = vehicle.lag_rad_s
    w = math.hypot(*vehicle.max_rate_rad_s)
    return np.maximum(0.0, tilt_rad - w * (t + np.expm1(-lam * t) / lam))


def _upright_time(vehicle: Vehicle, tilt_rad: float) -> float:
    """The time theta_min reaches 0 [s] (bisection on the monotone angle turned)."""
    lam, w = vehicle.lag_rad_s, math.hypot(*vehicle.max_rate_rad_s)
    lo, hi = 0.0, tilt_rad / w + 1.0 / lam + 1e-9
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if w * (mid + math.expm1(-lam * mid) / lam) < tilt_rad else (lo, mid)
    return hi


def _check_tilt(tilt_rad: float) -> None:
    if not 0.0 <= tilt_rad <= math.pi:
        raise ValueError(f"tilt_rad: expected an angle in [0, pi], got {tilt_rad!r}")


def altitude_loss_lower_bound(tilt_rad: float, vehicle: Vehicle = Vehicle()) -> Recovery:
    """No admissible command recovers from rest at ``tilt_rad`` [rad] losing less than this
    (see the module docstring for the relaxations)."""
    _check_tilt(tilt_rad)
    upright = _upright_time(vehicle, tilt_rad)
    t = np.arange(0.0, _horizon(vehicle, upright), DT_S)
    return _best_switch(vehicle, t, np.cos(fastest_tilt(vehicle, tilt_rad, t)), upright)


def flip_switch_times(vehicle: Vehicle, tilt_rad: float, axis: int = 0) -> tuple[float, float]:
    """(switch, upright) [s] of the time-optimal rest-to-rest rotation by ``tilt_rad`` about body
    axis ``axis`` (0: x, 1: y) through the lag w' = lam (u - w), |u| <= w_max: u = -w_max until
    the switch, then +w_max until w returns to 0, which it does as the tilt reaches 0."""
    lam, wm = vehicle.lag_rad_s, vehicle.max_rate_rad_s[axis]

    def stop(tau: float) -> tuple[float, float]:
        """(theta where w returns to 0 [rad], that time [s]) for the switch at ``tau``."""
        w_tau = -wm * -math.expm1(-lam * tau)
        th_tau = tilt_rad - wm * (tau + math.expm1(-lam * tau) / lam)
        s = math.log((wm - w_tau) / wm) / lam  # w(tau + s) = wm + (w_tau - wm) e^(-lam s)
        return th_tau + wm * s + (w_tau - wm) * -math.expm1(-lam * s) / lam, tau + s

    lo, hi = 0.0, tilt_rad / wm + 1.0 / lam
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stop(mid)[0] > 0.0 else (lo, mid)
    return hi, stop(hi)[1]


def single_axis_flip(vehicle: Vehicle, tilt_rad: float, t: np.ndarray,
                     axis: int = 0) -> np.ndarray:
    """theta(t) [rad] of the flip of :func:`flip_switch_times`, held upright after."""
    lam, wm = vehicle.lag_rad_s, vehicle.max_rate_rad_s[axis]
    tau, t_up = flip_switch_times(vehicle, tilt_rad, axis)
    w_tau = -wm * -math.expm1(-lam * tau)
    th_tau = tilt_rad - wm * (tau + math.expm1(-lam * tau) / lam)
    s = t - tau
    before = tilt_rad - wm * (t + np.expm1(-lam * t) / lam)
    after = th_tau + wm * s + (w_tau - wm) * -np.expm1(-lam * s) / lam
    return np.maximum(np.where(t < tau, before, np.where(t < t_up, after, 0.0)), 0.0)


def altitude_loss_single_axis_flip(tilt_rad: float, vehicle: Vehicle = Vehicle(),
                                   axis: int = 0) -> Recovery:
    """What the rest-to-rest flip about one body axis with the best single thrust switch loses
    from rest at ``tilt_rad`` [rad] about that axis: admissible, so the least loss is at most
    this."""
    _check_tilt(tilt_rad)
    _, upright = flip_switch_times(vehicle, tilt_rad, axis)
    t = np.arange(0.0, _horizon(vehicle, upright), DT_S)
    return _best_switch(vehicle, t, np.cos(single_axis_flip(vehicle, tilt_rad, t, axis)), upright)
