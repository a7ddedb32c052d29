"""Reference trajectories r(t) = (p_d, p_d', p_d'', p_d''', p_d'''', R_d, w_d, w_d') (eq. 5).

Frames and units: positions in the NED inertial frame [m] (z down, so an altitude h0 is z = -h0),
time derivatives in m/s, m/s^2, m/s^3, m/s^4; R_d maps FRD body vectors to NED; w_d is the body
angular velocity [rad/s] with R_d' = R_d S(w_d). The attitude reference is a pure yaw,
R_d = Rz(psi(t)), so w_d = [0, 0, psi'] and w_d' = [0, 0, psi''], and e3^T R_d e3 = 1 >= 0 as
Assumption 1 asks.

A reference is any callable ``ref(t) -> ReferenceSample`` (:class:`Reference`). The classes here
also expose their *jet*: a 5x4 array whose row n holds the n-th time derivative of
[x, y, z, psi]. Blends act on jets with the C4 smoothstep :func:`smoothstep_jet`, so a composed
reference has p_d, its four derivatives, R_d, w_d and w_d' continuous at every switch time.
Everything is pure: small frozen objects, no clock, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import KW_ONLY, dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from gcs_hybrid.config import Config

_TWO_PI = 2.0 * math.pi

#: Degree-9 smoothstep phi(tau) = 126 tau^5 - 420 tau^6 + 540 tau^7 - 315 tau^8 + 70 tau^9,
#: coefficients by increasing power. phi(0) = 0, phi(1) = 1, phi' = 630 tau^4 (1 - tau)^4, so
#: the derivatives of orders 1..4 vanish at both ends.
_PHI = (0.0, 0.0, 0.0, 0.0, 0.0, 126.0, -420.0, 540.0, -315.0, 70.0)


def _derivative(coeffs: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(k * c for k, c in enumerate(coeffs))[1:]


def _phi_derivative_coeffs() -> tuple[tuple[float, ...], ...]:
    out = [_PHI]
    for _ in range(4):
        out.append(_derivative(out[-1]))
    return tuple(out)


_PHI_DERIVATIVES = _phi_derivative_coeffs()
#: Binomial coefficients C(n, m), n, m = 0..4, for Leibniz's rule.
_BINOMIAL = tuple(tuple(float(math.comb(n, m)) for m in range(5)) for n in range(5))


def _horner(coeffs: tuple[float, ...], x: float) -> float:
    acc = 0.0
    for c in reversed(coeffs):
        acc = acc * x + c
    return acc


def smoothstep_jet(tau: float) -> tuple[float, float, float, float, float]:
    """(phi, phi', phi'', phi''', phi'''') at ``tau`` (dimensionless), clamped to [0, 1] outside."""
    if tau <= 0.0:
        return (0.0, 0.0, 0.0, 0.0, 0.0)
    if tau >= 1.0:
        return (1.0, 0.0, 0.0, 0.0, 0.0)
    return tuple(_horner(c, tau) for c in _PHI_DERIVATIVES)  # type: ignore[return-value]


def _blend(a: np.ndarray, b: np.ndarray, t: float, t0: float, duration: float) -> np.ndarray:
    """Jet of a + phi((t - t0)/T) (b - a), by Leibniz's rule.

    d^n/dt^n [phi d] = sum_m C(n, m) phi^(n-m) d^(m), with phi^(k) in time = phi^(k)(tau) / T^k.
    """
    phis = smoothstep_jet((t - t0) / duration)
    scaled = [phis[k] / duration**k for k in range(5)]
    leibniz = np.array([[_BINOMIAL[n][m] * scaled[n - m] if m <= n else 0.0 for m in range(5)]
                        for n in range(5)])
    return a + leibniz @ (b - a)


@dataclass(frozen=True, eq=False)
class ReferenceSample:
    """The reference at time ``t`` [s]: p_d and four derivatives (NED), R_d (body -> NED),
    w_d [rad/s, body] with R_d' = R_d S(w_d), and w_d' [rad/s^2, body]."""

    t: float
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    j: np.ndarray
    s: np.ndarray
    R: np.ndarray
    w: np.ndarray
    wdot: np.ndarray


class Reference(Protocol):
    """Anything that gives the reference at time ``t`` [s]."""

    def __call__(self, t: float) -> ReferenceSample: ...


@runtime_checkable
class JetReference(Reference, Protocol):
    """A reference that also exposes its jet and a bound on |p_d''| (all classes here)."""

    def jet(self, t: float) -> np.ndarray:
        """5x4 array: row n is the n-th time derivative of [x, y, z (NED, m), psi (rad)]."""
        ...

    def acceleration_sup(self, t0: float, t1: float, dt: float) -> float:
        """An upper bound of |p_d''(t)| [m/s^2] over t in [t0, t1] (``dt``: sampling step, s)."""
        ...


class _JetSampler:
    """Turns ``self.jet(t)`` into a :class:`ReferenceSample`."""

    def jet(self, t: float) -> np.ndarray:
        raise NotImplementedError

    def __call__(self, t: float) -> ReferenceSample:
        jet = self.jet(t)
        psi = float(jet[0, 3])
        c, s = math.cos(psi), math.sin(psi)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # Rz(psi)
        return ReferenceSample(t, jet[0, :3], jet[1, :3], jet[2, :3], jet[3, :3], jet[4, :3], rot,
                               np.array([0.0, 0.0, jet[1, 3]]), np.array([0.0, 0.0, jet[2, 3]]))


@dataclass(frozen=True)
class _Trajectory(_JetSampler):
    """Common part of the pure trajectories: the yaw reference and the clock shift.

    psi = yaw + yaw_rate (t - start_s) [rad]; the trajectory's own time is tau = t - start_s [s].
    """

    _: KW_ONLY
    yaw: float = 0.0
    yaw_rate: float = 0.0
    start_s: float = 0.0


@dataclass(frozen=True)
class Hover(_Trajectory):
    """p_d = ``position`` [m, NED] held, with the yaw reference of :class:`_Trajectory`."""

    position: tuple[float, float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", tuple(float(x) for x in self.position))

    def jet(self, t: float) -> np.ndarray:
        x, y, z = self.position
        return np.array([[x, y, z, self.yaw + self.yaw_rate * (t - self.start_s)],
                         [0.0, 0.0, 0.0, self.yaw_rate],
                         [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])

    def acceleration_sup(self, t0: float, t1: float, dt: float) -> float:
        """0: the position is constant."""
        return 0.0


@dataclass(frozen=True)
class _Periodic(_Trajectory):
    """A planar periodic path at a constant altitude: ``radius`` a [m], ``frequency_hz`` nu0
    [Hz], ``altitude`` h0 [m] above the floor z = 0, ``center`` c = (x, y) [m, NED]."""

    radius: float
    frequency_hz: float
    altitude: float
    center: tuple[float, float] = (0.0, 0.0)

    def _harmonics(self, t: float) -> tuple[float, float, tuple[float, float, float, float]]:
        """tau = t - start_s [s], w = 2 pi nu0 [rad/s], and a w^k for k = 1..4 (the amplitudes
        of the path's derivatives)."""
        w = _TWO_PI * self.frequency_hz
        a1 = self.radius * w
        return t - self.start_s, w, (a1, a1 * w, a1 * w * w, a1 * w * w * w)


@dataclass(frozen=True)
class Circle(_Periodic):
    """Eq. (57): p_d = c + [a sin(2 pi nu0 tau), a cos(2 pi nu0 tau), -h0], tau = t - start_s."""

    def jet(self, t: float) -> np.ndarray:
        tau, w, (a1, a2, a3, a4) = self._harmonics(t)
        s, c = math.sin(w * tau), math.cos(w * tau)
        rate = self.yaw_rate
        return np.array([  # eq. (57) and its derivatives
            [self.center[0] + self.radius * s, self.center[1] + self.radius * c, -self.altitude,
             self.yaw + rate * tau],
            [a1 * c, -a1 * s, 0.0, rate],
            [-a2 * s, -a2 * c, 0.0, 0.0],
            [-a3 * c, a3 * s, 0.0, 0.0],
            [a4 * s, a4 * c, 0.0, 0.0]])

    def acceleration_sup(self, t0: float, t1: float, dt: float) -> float:
        """a (2 pi nu0)^2 [m/s^2]: |p_d''| is constant on the circle."""
        return self.radius * (_TWO_PI * self.frequency_hz) ** 2


@dataclass(frozen=True)
class FigureEight(_Periodic):
    """p_d = c + [a sin(w tau), (a/2) sin(2 w tau), -h0], w = 2 pi nu0, tau = t - start_s."""

    def jet(self, t: float) -> np.ndarray:
        tau, w, (a1, a2, a3, a4) = self._harmonics(t)
        s1, c1 = math.sin(w * tau), math.cos(w * tau)
        s2, c2 = math.sin(2.0 * w * tau), math.cos(2.0 * w * tau)
        rate = self.yaw_rate
        return np.array([
            [self.center[0] + self.radius * s1, self.center[1] + 0.5 * self.radius * s2,
             -self.altitude, self.yaw + rate * tau],
            [a1 * c1, a1 * c2, 0.0, rate],
            [-a2 * s1, -2.0 * a2 * s2, 0.0, 0.0],
            [-a3 * c1, -4.0 * a3 * c2, 0.0, 0.0],
            [a4 * s1, 8.0 * a4 * s2, 0.0, 0.0]])

    def acceleration_sup(self, t0: float, t1: float, dt: float) -> float:
        """(17/8) a w^2 [m/s^2].

        |p_d''|^2 = a^2 w^4 (u + 16 u (1 - u)) with u = sin^2(w tau), largest at u = 17/32.
        """
        return 17.0 / 8.0 * self.radius * (_TWO_PI * self.frequency_hz) ** 2


def _sampled_acceleration_sup(ref: Reference, t0: float, t1: float, dt: float) -> float:
    """max |p_d''| on a grid of step <= ``dt`` over [t0, t1], plus the margin h/2 max |p_d'''|.

    Between two grid points |p_d''| exceeds the nearer sample by at most h/2 sup |p_d'''|; the
    sampled max |p_d'''| stands in for that sup, so the bound is first-order conservative.
    """
    if t1 < t0:
        return 0.0
    n = max(2, math.ceil((t1 - t0) / dt) + 1)
    ts = np.linspace(t0, t1, n)
    accel = jerk = 0.0
    for t in ts.tolist():
        if isinstance(ref, _JetSampler):  # p_d'' and p_d''' without the rest of the sample
            jet = ref.jet(t)
            a, j = jet[2, :3], jet[3, :3]
        else:
            sample = ref(t)
            a, j = np.asarray(sample.a, dtype=float), np.asarray(sample.j, dtype=float)
        # |x| as np.linalg.norm computes it, sqrt(x . x), without its argument handling.
        accel = max(accel, math.sqrt(a.dot(a)))
        jerk = max(jerk, math.sqrt(j.dot(j)))
    return accel + 0.5 * (ts[1] - ts[0]) * jerk


@dataclass(frozen=True)
class Takeoff(_JetSampler):
    """C4 blend from ``start_position`` [m, NED] (held for t <= 0) into ``trajectory``.

    p = p_a + phi(t / T) (p_traj(t) - p_a), T = ``duration`` [s]: p = p_a with zero derivatives at
    t = 0, p = p_traj with all four derivatives matched at t = T. The yaw follows the trajectory's.
    """

    trajectory: JetReference
    start_position: tuple[float, float, float]
    duration: float

    def __post_init__(self) -> None:
        if not self.duration > 0:
            raise ValueError(f"Takeoff.duration: expected a duration > 0 s, got {self.duration}")
        object.__setattr__(self, "start_position", tuple(float(x) for x in self.start_position))

    def jet(self, t: float) -> np.ndarray:
        target = self.trajectory.jet(t)
        if t >= self.duration:
            return target
        held = target.copy()
        held[0, :3] = self.start_position
        held[1:, :3] = 0.0
        return _blend(held, target, t, 0.0, self.duration)

    def acceleration_sup(self, t0: float, t1: float, dt: float) -> float:
        """0 while held, sampled (see :func:`acceleration_bound`) during the blend, then the
        trajectory's bound."""
        during = _sampled_acceleration_sup(self, max(t0, 0.0), min(t1, self.duration), dt)
        after = (self.trajectory.acceleration_sup(max(t0, self.duration), t1, dt)
                 if t1 > self.duration else 0.0)
        return max(during, after)


@dataclass(frozen=True, eq=False)
class Landing(_JetSampler):
    """C4 blend from ``trajectory`` at ``start_s`` [s] down to the floor point beneath it.

    Over [start_s, start_s + duration] p goes from p_traj(t) to [x(start_s), y(start_s),
    floor_z_m] (NED: ``floor_z_m`` [m] is where the mocap sees the vehicle resting on the floor,
    0 where its origin is the vehicle's point on the floor) and holds there afterwards,
    derivatives zero. The yaw is blended
    the same way to the constant psi_traj(start_s + duration / 2), the angle a yaw rate ramped
    down by 1 - phi reaches, so the vehicle does not keep turning on the floor.
    """

    trajectory: JetReference
    start_s: float
    duration: float
    floor_z_m: float = 0.0
    floor_jet: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.duration > 0:
            raise ValueError(f"Landing.duration: expected a duration > 0 s, got {self.duration}")
        floor = np.zeros((5, 4))
        floor[0, :2] = self.trajectory.jet(self.start_s)[0, :2]
        floor[0, 2] = self.floor_z_m
        floor[0, 3] = self.trajectory.jet(self.start_s + 0.5 * self.duration)[0, 3]
        floor.setflags(write=False)
        object.__setattr__(self, "floor_jet", floor)

    @property
    def end_s(self) -> float:
        """Time [s] the vehicle reaches the floor."""
        return self.start_s + self.duration

    def jet(self, t: float) -> np.ndarray:
        if t >= self.end_s:
            return self.floor_jet.copy()
        source = self.trajectory.jet(t)
        if t <= self.start_s:
            return source
        return _blend(source, self.floor_jet, t, self.start_s, self.duration)

    def acceleration_sup(self, t0: float, t1: float, dt: float) -> float:
        """The trajectory's bound before the landing, sampled during it, 0 once landed."""
        before = (self.trajectory.acceleration_sup(t0, min(t1, self.start_s), dt)
                  if t0 < self.start_s else 0.0)
        during = _sampled_acceleration_sup(self, max(t0, self.start_s), min(t1, self.end_s), dt)
        return max(before, during)


def acceleration_bound(ref: Reference, t_end: float, dt: float = 1e-3) -> float:
    """sup of |p_d''| [m/s^2] over t in [0, ``t_end``] (the sup|p_d^(2)| of eqs. 7 and 59).

    The references of this module answer analytically for the pure trajectories (circle, figure
    eight: their global sup, hence a bound on any window) and by dense sampling with step ``dt``
    [s] inside blend windows. Any other callable is sampled densely over [0, t_end]; sampled
    values carry a first-order margin (h/2) max |p_d'''| so they do not undershoot.
    """
    if isinstance(ref, JetReference):
        return ref.acceleration_sup(0.0, t_end, dt)
    return _sampled_acceleration_sup(ref, 0.0, t_end, dt)


def reference_from_config(cfg: Config, start_position: np.ndarray | None = None) -> JetReference:
    """The configured reference: ``cfg.trajectory`` kind, with a takeoff blend from
    ``start_position`` [m, NED] when ``takeoff_s > 0`` (no blend when it is None: the reference
    then starts at the trajectory's own start point) and a landing when ``land_at_s`` is set, to
    ``flight.floor_z_m``."""
    tc = cfg.trajectory
    timing = {"yaw": tc.yaw_rad, "yaw_rate": tc.yaw_rate_rad_s, "start_s": tc.start_s}
    ref: JetReference
    if tc.kind == "hover":
        ref = Hover((tc.center_m[0], tc.center_m[1], -tc.altitude_m), **timing)
    else:
        kind = Circle if tc.kind == "circle" else FigureEight
        ref = kind(tc.radius_m, tc.frequency_hz, tc.altitude_m, tuple(tc.center_m), **timing)
    if tc.takeoff_s > 0 and start_position is not None:
        ref = Takeoff(ref, tuple(np.asarray(start_position, dtype=float)), tc.takeoff_s)
    if tc.land_at_s is not None:
        ref = Landing(ref, tc.land_at_s, tc.landing_s, cfg.flight.floor_z_m)
    return ref
