"""dV/dt along the nominal closed loop equals its prediction, pointwise (NOTES.md, "Checks that
decide"; eqs. 31-34, 46-48):

    kinematic level   dV1/dt = -kV0 kz W0 - k kq |eps1|^2
    full level        dV2/dt = -kV0 kz W0 - k kq |eps1|^2 - kw |w~|^2

with V1, V2 the full functions with the true b (`Loop.lyapunov` in tests/closed_loop.py),
including 1/(2 kb1) |b~1|^2 and 1/(2 kb2) |b~2|^2, b~i = bi - b. Why it holds with b1, b2 != b:

- V0 (eq. 60) along v0' = R1 mu + g e3 - p_d'' + b with z' = kz D_v0(Vbar0)^T: the b and z terms
  cancel, dV0/dt = -kz W0 + D_v0(V0) (R1 - I) mu.
- kV0 D_v0(V0) (R1 - I) mu = k h eps1 . w1* (eq. 30), which w1 (eq. 29) takes out.
- w_{0,1} is R0's rate with b1 for b, so w_{0,1} - w0 = Omega b~1 (eq. 25); the term
  k h eps1 . R0 Omega b~1 it leaves in d/dt 2k(1 - h eta1) is cancelled by b~1 . b1'/kb1 (eq. 27).
- Full level: w1dot_{1,2} is w1's rate with b2 for b, so w~' = u + D_v0(w1) b~2; that term is
  cancelled by b~2 . b2'/kb2 (eq. 45b), k h eps1 . R0 w~ by the -k h R0^T eps1 of u (eq. 45a).

So the prediction does not depend on b, b1, b2 or z; a law that builds v0' with a wrong estimate
(or none) leaves Omega b1 or D_v0(w1) b2 terms that only show when b1, b2 != 0, which is why the
states here have random nonzero z, b1, b2, and random b, R, w, h and reference.

The law's own outputs drive the nominal plant (eqs. 4a-4d, tests/closed_loop.py): p' = v,
v' = -R e3 T/m + g e3 + b with the commanded T, R' = R S(w) with w the rate command (kinematic
level) or J w' = M - w x J w with the commanded torque M (full level); z', b1', b2' are the law's.
dV/dt is the central difference of V over RK4 steps of +-DT along that flow, h held.
"""

from __future__ import annotations

import numpy as np
import pytest

from gcs_hybrid.config import config_from_dict
from gcs_hybrid.control.params import ControlParams
from gcs_hybrid.rotations import quat_from_matrix
from tests.closed_loop import Loop, start
from tests.randomstates import random_reference, random_state, reference_through

N_STATES = 100
#: Step of the central difference [s]: DT, or DT V / |V'| at states whose time scale V / |V'| is
#: shorter than 1 s (large w~ at the full level), so that the truncation error stays that of DT.
DT = 1e-6
#: |numeric - predicted| <= REL max(1, |predicted|). The difference leaves at most 3e-9 here
#: (truncation, and round-off eps |V| / step); the terms a wrong estimate leaves reach 1e-3 to
#: 1e-1 of the prediction.
REL = 1e-7


def _params(level: str, gains: str, rng: np.random.Generator) -> ControlParams:
    """The configured gains (Section 7's, and the config's kq, beta), or gains drawn at random:
    the identity holds for any gains, and a larger kV0 weighs the w1* cancellation more (Section 7
    has kV0 = 0.01). No lag compensation: the nominal plant takes T = m |mu| (eq. 13)."""
    overrides = {"controller.level": level, "controller.compensate_lag": False}
    if gains == "random":
        kv = rng.uniform(0.5, 6.0)
        overrides |= {f"gains.{name}": rng.uniform(lo, hi) for name, lo, hi in (
            ("kV0", 0.01, 0.3), ("kz", 0.1, 3.0), ("kp", 0.5, 5.0), ("k", 1.0, 5.0),
            ("K", 1.0, 3.0), ("kw", 1.0, 40.0), ("kb1", 0.2, 5.0), ("kb2", 0.2, 5.0),
            ("kq", 0.5, 6.0))}
        overrides |= {"gains.kv": kv, "gains.beta": rng.uniform(0.05, 0.95) * kv,
                      "gains.saturation": str(rng.choice(["atan", "tanh"]))}
    return ControlParams.from_config(config_from_dict({}, overrides))


def _random_loop(P: ControlParams, rng: np.random.Generator) -> Loop:
    """The closed loop at a random state with nonzero z, b1, b2, a random h and b (|b|_inf < K,
    Lemma 1), on a reference through a random sample."""
    s = random_state(rng)
    z, b1, b2 = rng.normal(scale=0.5, size=(3, 3))
    return start(P, reference_through(random_reference(rng)), rng.uniform(-0.5, 0.5, 3),
                 p=s["p"], v=s["v"], q=quat_from_matrix(s["R"]), w=s["w"],
                 h0=int(rng.choice([-1, 1])), z=z, b1=b1, b2=b2)


def _predicted_rate(loop: Loop) -> float:
    """-kV0 kz W0 - k kq |eps1|^2 (- kw |w~|^2 at the full level), eqs. (34), (48), (64)."""
    P = loop.P
    ev = loop.anchor()
    r = loop.ref(loop.t)
    p0, v0 = loop.X[0:3] - r.p, loop.X[3:6] - r.v
    g = P.pos
    rt = g.kp * p0 + g.kv * v0
    s, ds = g.sat(rt), g.sat.deriv(rt)
    w0 = (g.kv - g.beta) * s @ s + (g.beta / g.kp) * np.sum(ds * (g.kp * v0 - g.kv * s) ** 2)
    eps1 = ev.state.q1[1:]
    rate = -P.kV0 * g.kz * w0 - P.k * P.kq * eps1 @ eps1
    if P.level == "full":
        w_tilde = loop.X[10:13] - ev.w1
        rate -= P.kw * w_tilde @ w_tilde
    return float(rate)


def _numeric_rate(loop: Loop, dt: float) -> float:
    """(V(t + dt) - V(t - dt)) / (2 dt) along the closed-loop flow with h held."""
    X0, t0, st0 = loop.X.copy(), loop.t, loop.st
    values = []
    for step in (dt, -dt):
        loop.X, loop.t, loop.st = X0.copy(), t0, st0
        loop.step(step, allow_jump=False)
        values.append(loop.lyapunov(loop.t, loop.X, loop.anchor()))
    loop.X, loop.t, loop.st = X0, t0, st0
    return (values[0] - values[1]) / (2.0 * dt)


@pytest.mark.parametrize("gains", ["section7", "random"])
@pytest.mark.parametrize("level", ["kinematic", "full"])
def test_lyapunov_rate_equals_the_prediction_at_random_states(level, gains):
    rng = np.random.default_rng({"kinematic": 31, "full": 32}[level] + 10 * (gains == "random"))
    for i in range(N_STATES):
        loop = _random_loop(_params(level, gains, rng), rng)
        predicted = _predicted_rate(loop)
        v = loop.lyapunov(loop.t, loop.X, loop.anchor())
        numeric = _numeric_rate(loop, DT * v / max(v, abs(predicted)))
        error = abs(numeric - predicted) / max(1.0, abs(predicted))
        assert error <= REL, (
            f"state {i}: dV/dt = {numeric:.9g} along the flow, predicted {predicted:.9g} "
            f"(relative error {error:.1e}); h = {loop.st.h}, eta1 = {loop.st.eta1:.3f}, "
            f"z = {loop.X[13:16].round(3)}, b1 = {loop.X[16:19].round(3)}, "
            f"b2 = {loop.X[19:22].round(3)}, b = {loop.b.round(3)}")
