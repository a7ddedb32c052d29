"""The lag compensation (``controller.compensate_lag``, on by default), checked by central
differences with it on.

The mQX's thrust and body rates follow its identified first-order response with a pole at
1.5 Hz (Section 7; ``vehicle.lag_pole_hz``): T_a' = lam (T_cmd - T_a), w' = lam (w_cmd - w),
lam = 2 pi f [rad/s]. For the thrust the vehicle has to stay the law's T = m|mu| (eq. 13) the
command leads it by its rate: T_cmd = T + T'/lam, T' the rate of m|mu| along the closed loop;
then T_a' = lam (T_cmd - T_a) = T' wherever T_a = T. The loop is the vehicle flying that thrust:
p0' = v0, v0' = -R e3 |mu| + g e3 - p_d'' + b (eq. 12b), z' the law's, R' = R S(w), the reference
along its own derivatives, with b1 for b (the estimate mu' is defined with, as w_{0,1} of
eq. 23). At the full level the rate command asks w' = w1dot_{1,2} + u (eq. 43) of the same
response, w1dot_{1,2} along that loop with b2 for b (eq. 42).

On random gains, vehicle constants and states, both levels, both saturations, either h.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as hst

from gcs_hybrid.config import Config, config_from_dict
from gcs_hybrid.control.controller import Evaluation, LawEvaluator
from gcs_hybrid.control.params import ControlParams
from gcs_hybrid.rotations import E3, rotation_from_vector
from tests.randomstates import gain_overrides, random_reference, random_state, reference_through

STEP = 5e-5  #: central-difference step [s]
TOL = 1e-7  #: relative: the differences' error (~ STEP^6, and 1e-11 of round-off) is far below


def _config(gains: dict, level: str, saturation: str, lag: bool) -> Config:
    return config_from_dict({}, {**gains, "controller.level": level,
                                 "gains.saturation": saturation, "controller.compensate_lag": lag})


def _lam(cfg: Config) -> float:
    """The pole of the identified response [rad/s]: 2 pi times vehicle.lag_pole_hz."""
    return 2.0 * math.pi * cfg.vehicle.lag_pole_hz


class Loop:
    """A random state of the closed loop (p, v, R, w; the controller's z, b1, b2 and h; the
    reference through a random sample) and the law along the loop from it."""

    def __init__(self, cfg: Config, rng: np.random.Generator) -> None:
        self.cfg, self.law = cfg, LawEvaluator(ControlParams.from_config(cfg))
        s = random_state(rng)
        self.p, self.v, self.R, self.w = s["p"], s["v"], s["R"], s["w"]
        self.ref = reference_through(random_reference(rng))
        self.zb = rng.normal(scale=0.5, size=9)
        self.h = int(rng.choice([-1, 1]))
        self.now = self._law(0.0, self.p, self.v, self.R, self.zb, None)
        self.memory = self.now.state.q1  # q1 continuous along the loop (eq. 55)

    def _law(self, t: float, p: np.ndarray, v: np.ndarray, R: np.ndarray, zb: np.ndarray,
             memory: np.ndarray | None) -> Evaluation:
        return self.law.evaluate_states(t, p, v, R, self.w, self.ref(t), self.h, zb, memory, 0,
                                        allow_jump=False)

    def moved(self, t: float, b: np.ndarray) -> Evaluation:
        """The law t seconds along the loop flown with the disturbance b and the thrust
        m|mu| (the vehicle's and the controller's states to first order, the reference
        exactly)."""
        v_dot = -self.R[:, 2] * np.linalg.norm(self.now.mu) + self.cfg.vehicle.gravity_m_s2 * E3 \
            + b  # eq. (4b), T = m|mu|
        return self._law(t, self.p + t * self.v, self.v + t * v_dot,
                         self.R @ rotation_from_vector(t * self.w), self.zb + t * self.now.zb_dot,
                         self.memory)

    def rate(self, f, b: np.ndarray) -> np.ndarray:
        """d/dt f(law) along the loop with the disturbance b: central differences,
        Richardson-extrapolated twice (sixth order)."""
        def central(dt: float) -> np.ndarray:
            ahead, behind = np.asarray(f(self.moved(dt, b))), np.asarray(f(self.moved(-dt, b)))
            return (ahead - behind) / (2.0 * dt)

        c1, c2, c4 = central(STEP), central(STEP / 2.0), central(STEP / 4.0)
        return (16.0 * (4.0 * c4 - c2) / 3.0 - (4.0 * c2 - c1) / 3.0) / 15.0

    @property
    def b1(self) -> np.ndarray:
        return self.zb[3:6]

    @property
    def b2(self) -> np.ndarray:
        return self.zb[6:9]


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


CASES = dict(gains=gain_overrides(), level=hst.sampled_from(["kinematic", "full"]),
             saturation=hst.sampled_from(["atan", "tanh"]), seed=hst.integers(0, 2**32 - 1))


@settings(max_examples=40, deadline=None)
@given(**CASES)
def test_the_thrust_command_leads_eq_13_by_its_rate_over_the_lag_pole(gains, level, saturation,
                                                                       seed):
    cfg = _config(gains, level, saturation, lag=True)
    loop = Loop(cfg, np.random.default_rng(seed))
    m = cfg.vehicle.mass_kg

    def eq13(ev: Evaluation) -> float:
        return m * float(np.linalg.norm(ev.mu))  # T = m |mu| (eq. 13)

    T_dot = loop.rate(eq13, loop.b1)
    T_cmd = loop.now.command.thrust
    assert _rel(_lam(cfg) * (T_cmd - eq13(loop.now)), T_dot) < TOL, (
        f"lam (T_cmd - m|mu|) = {_lam(cfg) * (T_cmd - eq13(loop.now))} N/s, the rate of m|mu| "
        f"along the loop {T_dot} N/s")
    # Off, the command is eq. (13) itself (to round-off: the law's |mu| is not numpy's).
    off = _config(gains, level, saturation, lag=False)
    plain = Loop(off, np.random.default_rng(seed))
    assert eq13(plain.now) == eq13(loop.now)
    assert _rel(plain.now.command.thrust, eq13(loop.now)) < 1e-14


@settings(max_examples=25, deadline=None)
@given(**{**CASES, "level": hst.just("full")})
def test_with_lag_compensation_on_the_full_levels_rate_command_asks_w1dot_plus_u(gains, level,
                                                                                 saturation,
                                                                                 seed):
    """lam (w_cmd - w) = w1dot_{1,2} + u, u = -kw w~ - k h R0^T eps1 (eq. 45a), w1dot_{1,2} the
    rate of w1 along the loop flown with the compensated thrust, b2 for b."""
    cfg = _config(gains, level, saturation, lag=True)
    loop = Loop(cfg, np.random.default_rng(seed))
    ev, g = loop.now, cfg.gains
    w1_dot = loop.rate(lambda e: e.w1, loop.b2)
    u = -g.kw * (loop.w - ev.w1) - g.k * loop.h * ev.R0.T @ ev.state.q1[1:]  # eq. (45a)
    asked = _lam(cfg) * (ev.command.body_rates - loop.w)
    assert _rel(asked, w1_dot + u) < 1e-6, (asked, w1_dot + u)
