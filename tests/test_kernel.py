"""The compiled kernel is the law: it agrees with the independent interpreted implementation
(``gcs_hybrid.control.oracle``, forward-mode AD with ``Jet``) on random states, for both levels,
both saturations, both values of h, with and without lag compensation, to 1e-9 relative."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_hybrid.config import config_from_dict
from gcs_hybrid.control import oracle
from gcs_hybrid.control.kernel import NG, NX, NY, load_kernel
from gcs_hybrid.controller import ControllerState, control_law
from gcs_hybrid.params import ControlParams
from gcs_hybrid.rotations import random_rotation
from tests.randomstates import random_reference, random_state

TOL = 1e-9


def _rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def _params(level: str, saturation: str, lag: bool) -> ControlParams:
    return ControlParams.from_config(config_from_dict({}, {
        "controller.level": level, "gains.saturation": saturation,
        "controller.compensate_lag": lag}))


def _controller_state(rng: np.random.Generator) -> ControllerState:
    z, b1, b2 = rng.normal(scale=0.5, size=(3, 3))
    q_hat = None if rng.uniform() < 0.3 else rng.normal(size=4)
    if q_hat is not None:
        q_hat /= np.linalg.norm(q_hat)
    return ControllerState(h=int(rng.choice([-1, 1])), z=z, b1=b1, b2=b2, q_hat=q_hat)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), level=st.sampled_from(["kinematic", "full"]),
       saturation=st.sampled_from(["atan", "tanh"]), lag=st.booleans(),
       allow_jump=st.booleans())
def test_the_kernel_evaluates_the_same_law_as_the_interpreted_oracle(seed, level, saturation, lag,
                                                                     allow_jump):
    rng = np.random.default_rng(seed)
    P = _params(level, saturation, lag)
    ref, s, cs = random_reference(rng), random_state(rng), _controller_state(rng)
    ours = control_law(P, 0.0, s["p"], s["v"], s["R"], s["w"], ref, cs, allow_jump)
    theirs = oracle.control_law(P, 0.0, s["p"], s["v"], s["R"], s["w"], ref, cs, allow_jump)
    assert ours.jumped == theirs.jumped
    assert ours.state.h == theirs.state.h and ours.state.jumps == theirs.state.jumps
    for name in ("q1", "q_hat", "eta1", "lyapunov"):
        assert _rel(getattr(ours.state, name), getattr(theirs.state, name)) < TOL, name
    for name in ("thrust", "body_rates"):
        assert _rel(getattr(ours.command, name), getattr(theirs.command, name)) < TOL, name
    if level == "full":
        assert _rel(ours.command.torque, theirs.command.torque) < TOL
    else:
        assert ours.command.torque is None and theirs.command.torque is None
    for name in ("z_dot", "b1_dot", "b2_dot", "mu", "R0", "w1"):
        assert _rel(getattr(ours, name), getattr(theirs, name)) < TOL, name


def test_jumps_near_180_degrees_agree_with_the_oracle():
    """Starts in and around the jump sets of both levels, where the two paths branch."""
    rng = np.random.default_rng(3)
    jumped = {"kinematic": 0, "full": 0}
    for level in jumped:
        P = _params(level, "atan", True)
        for _ in range(100):
            ref, s = random_reference(rng), random_state(rng)
            cs = ControllerState(h=int(rng.choice([-1, 1])), z=rng.normal(size=3) * 0.2)
            ours = control_law(P, 0.0, s["p"], s["v"], s["R"], s["w"], ref, cs)
            theirs = oracle.control_law(P, 0.0, s["p"], s["v"], s["R"], s["w"], ref, cs)
            assert ours.jumped == theirs.jumped
            assert _rel(ours.command.body_rates, theirs.command.body_rates) < TOL
            jumped[level] += ours.jumped
    assert min(jumped.values()) >= 5, jumped


@pytest.mark.parametrize("level", ["kinematic", "full"])
def test_a_batch_call_equals_single_calls(level):
    """n evaluations in one call, with per-row gains, give the rows of n single calls."""
    kernel = load_kernel(level)
    rng = np.random.default_rng(4)
    x = rng.normal(size=(17, NX))
    for row in x:
        row[15:24] = random_rotation(rng).ravel()
        row[33:42] = random_rotation(rng).ravel()
        row[48:52] /= np.linalg.norm(row[48:52])
        row[52] = rng.choice([-1.0, 1.0])
    g = np.abs(rng.normal(size=(17, NG))) + 0.5
    batch = np.empty((17, NY))
    kernel.flow(x, g, batch)
    for i in range(17):
        one = np.empty(NY)
        kernel.flow(x[i], g[i], one)
        assert np.array_equal(one, batch[i])


def test_a_wrong_buffer_is_refused_with_a_clear_error():
    kernel = load_kernel("full")
    with pytest.raises(ValueError, match="kernel buffer x"):
        kernel.flow(np.zeros(NX, dtype=np.float32), np.zeros(NG), np.zeros(NY))
    with pytest.raises(ValueError, match="kernel buffers"):
        kernel.flow(np.zeros((3, NX)), np.zeros(NG), np.zeros((2, NY)))
