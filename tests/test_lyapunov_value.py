"""``state.lyapunov`` is the paper's V1 (eq. 31) at the kinematic level and V2 (eq. 46) at the
full level, both written here from the paper: Vbar0 (eq. 18), V0 (eq. 60), sigma_K of
Section 7 ((2K/pi) atan s) or the project's K tanh(s/K), their integrals by quadrature.

The law does not know b, so ``lyapunov`` is documented as the part of V that does not need it:
V - kV0 [sum_i (int_0^|z_i| sigma_K + int_0^|b_i| sigma_K^-1) - b^T z] - |b~1|^2 / (2 kb1)
(- |b~2|^2 / (2 kb2) at the full level), b~i = bi - b. With z = b1 = b2 = 0 and b = 0 it is V
itself. On random gains, states and b (|b|_inf < K, Lemma 1), both levels, both saturations.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as hst
from scipy.integrate import quad

from gcs_hybrid.config import Config, config_from_dict
from gcs_hybrid.control.batch_controller import BatchHybridController
from gcs_hybrid.control.controller import LawEvaluator
from gcs_hybrid.control.params import ControlParams
from tests.randomstates import gain_overrides, random_reference, random_state, stacked_reference

TOL = 1e-9  #: relative (the quadratures are good to 1e-14)


class Paper:
    """V1 and V2 with the gains of ``cfg`` (L = I, l = 3)."""

    def __init__(self, cfg: Config) -> None:
        self.g, self.level = cfg.gains, cfg.controller.level
        K = self.g.K
        if self.g.saturation == "atan":
            self.sigma = lambda s: 2.0 * K / math.pi * math.atan(s)  # Section 7
            self.sigma_inv = lambda u: math.tan(math.pi * u / (2.0 * K))
        else:
            self.sigma = lambda s: K * math.tanh(s / K)
            self.sigma_inv = lambda u: K * math.atanh(u / K)

    def _int(self, f, x: float) -> float:
        return quad(f, 0.0, x, epsabs=1e-15, epsrel=1e-13)[0]

    def vbar0(self, p0: np.ndarray, v0: np.ndarray) -> float:
        """Eq. (18): sum_i 1/2 [s_i, v0_i] P [s_i, v0_i]^T + int_0^{rt_i} sigma_K, rt = kp p0 +
        kv v0, s = Sigma_K(rt), P = [[kv beta / kp, -beta], [-beta, kp]]."""
        g = self.g
        P = np.array([[g.kv * g.beta / g.kp, -g.beta], [-g.beta, g.kp]])
        total = 0.0
        for rt, v in zip(g.kp * p0 + g.kv * v0, v0, strict=True):
            x = np.array([self.sigma(rt), v])
            total += 0.5 * x @ P @ x + self._int(self.sigma, rt)  # eq. (18)
        return total

    def untold(self, z: np.ndarray, b: np.ndarray) -> float:
        """The terms of V0 (eq. 60) besides kz Vbar0."""
        return sum(self._int(self.sigma, abs(zi)) + self._int(self.sigma_inv, abs(bi))
                   for zi, bi in zip(z, b, strict=True)) - float(b @ z)

    def v0(self, p0: np.ndarray, v0: np.ndarray, z: np.ndarray, b: np.ndarray) -> float:
        return self.g.kz * self.vbar0(p0, v0) + self.untold(z, b)  # eq. (60)

    def v(self, p0, v0, z, b, h, eta1, b1, b2, w_tilde) -> float:
        """V1 (eq. 31), or V2 (eq. 46) at the full level."""
        g = self.g
        value = (g.kV0 * self.v0(p0, v0, z, b) + 2.0 * g.k * (1.0 - h * eta1)
                 + (b1 - b) @ (b1 - b) / (2.0 * g.kb1))  # eq. (31)
        if self.level == "full":
            value += 0.5 * w_tilde @ w_tilde + (b2 - b) @ (b2 - b) / (2.0 * g.kb2)  # eq. (46)
        return float(value)


def _config(gains: dict, level: str, saturation: str, h0: int) -> Config:
    return config_from_dict({}, {**gains, "controller.level": level,
                                 "gains.saturation": saturation, "controller.h0": h0})


CASES = dict(gains=gain_overrides(), level=hst.sampled_from(["kinematic", "full"]),
             saturation=hst.sampled_from(["atan", "tanh"]), seed=hst.integers(0, 2**32 - 1),
             h=hst.sampled_from([-1, 1]))


def _rel(a: float, b: float) -> float:
    return abs(a - b) / max(1.0, abs(b))


@settings(max_examples=60, deadline=None)
@given(**CASES)
def test_lyapunov_is_the_part_of_v1_or_v2_that_does_not_need_b(gains, level, saturation, seed,
                                                               h):
    cfg = _config(gains, level, saturation, h)
    paper, rng = Paper(cfg), np.random.default_rng(seed)
    s, ref = random_state(rng), random_reference(rng)
    z, b1, b2 = rng.normal(scale=0.5, size=(3, 3))
    b = cfg.gains.K * rng.uniform(-0.95, 0.95, size=3)
    ev = LawEvaluator(ControlParams.from_config(cfg)).evaluate_states(
        0.0, s["p"], s["v"], s["R"], s["w"], ref, h, np.concatenate((z, b1, b2)), None, 0)
    st = ev.state
    V = paper.v(s["p"] - ref.p, s["v"] - ref.v, z, b, st.h, st.eta1, b1, b2, s["w"] - ev.w1)
    untold = cfg.gains.kV0 * paper.untold(z, b) + (b1 - b) @ (b1 - b) / (2.0 * cfg.gains.kb1)
    if level == "full":
        untold += (b2 - b) @ (b2 - b) / (2.0 * cfg.gains.kb2)
    assert _rel(st.lyapunov, V - untold) < TOL, (st.lyapunov, V, untold)


@settings(max_examples=40, deadline=None)
@given(**CASES)
def test_with_z_b1_b2_and_b_zero_lyapunov_is_v1_or_v2_in_either_controller(gains, level,
                                                                           saturation, seed, h):
    """The first update of HybridController's evaluator and of BatchHybridController (z, b1,
    b2 start at 0) against V1 / V2 of a vehicle with no disturbance."""
    cfg = _config(gains, level, saturation, h)
    paper, rng = Paper(cfg), np.random.default_rng(seed)
    s, ref = random_state(rng), random_reference(rng)
    zero = np.zeros(3)
    ev = LawEvaluator(ControlParams.from_config(cfg)).evaluate_states(
        0.0, s["p"], s["v"], s["R"], s["w"], ref, h, np.zeros(9), None, 0)
    st = ev.state
    V = paper.v(s["p"] - ref.p, s["v"] - ref.v, zero, zero, st.h, st.eta1, zero, zero,
                s["w"] - ev.w1)
    assert _rel(st.lyapunov, V) < TOL, (st.lyapunov, V)
    batch = BatchHybridController([cfg])
    batch.update(np.zeros(1), s["p"][None], s["v"][None], s["R"][None], s["w"][None],
                 stacked_reference(ref, 1))
    V_batch = paper.v(s["p"] - ref.p, s["v"] - ref.v, zero, zero, batch.h[0], batch.eta1[0],
                      zero, zero, s["w"] - ev.w1)
    assert _rel(batch.lyapunov[0], V_batch) < TOL, (batch.lyapunov[0], V_batch)
