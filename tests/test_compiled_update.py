"""The compiled update (:mod:`gcs_hybrid.control.compiled_update`) is the Python shell's update,
step for step: the zero-order hold, the lifting with memory, every jump rule and the sign switch,
on random gains and on state sequences that jump and re-anchor often; and it refuses bad input
as the shell does, leaving its state as it was."""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from gcs_hybrid.config import Config, load_config
from gcs_hybrid.control.controller import ControllerState, HybridController
from gcs_hybrid.reference.trajectory import reference_from_config
from gcs_hybrid.rotations import quat_to_matrix, random_rotation

STEPS = 120
#: Commands and states agree to this, relative to their size (the two evaluate the same
#: expressions in C and in NumPy / Python floats).
RTOL = 1e-9
RULES = ("v2", "paper", "bounded", "guarded")


def _config(rng: np.random.Generator, level: str, kind: str, rule: str) -> Config:
    """Section 7's gains, each scaled by a random factor in [0.5, 2], with the jump logic's."""
    base = load_config("config/sitl.yaml")
    g = base.gains
    scaled = {f"gains.{name}": getattr(g, name) * float(rng.uniform(0.5, 2.0))
              for name in ("kp", "kv", "kz", "k", "kq", "kw", "kb1", "kb2", "kV0")}
    return base.replace({**scaled, "controller.level": level, "controller.kind": kind,
                         "gains.jump_rule": rule, "gains.jump_v2_bound": float(rng.uniform(0, 2)),
                         "gains.delta": float(rng.uniform(0.05, 0.6)),
                         "gains.alpha": float(rng.uniform(0.2, 1.3)),
                         "controller.compensate_lag": bool(rng.integers(2))})


def _inputs(rng: np.random.Generator, i: int, R_prev: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A state near the circle: every other step a new random attitude (large errors: jumps,
    memory re-anchored), else a small rotation from the last (the lifting keeps its memory)."""
    p = np.array([0.0, 1.0, -1.0]) + rng.normal(scale=0.5, size=3)
    v = rng.normal(scale=0.5, size=3)
    w = rng.normal(scale=2.0, size=3)
    if i % 2 == 0:
        R = random_rotation(rng)
    else:
        q = np.concatenate(([1.0], rng.normal(scale=0.05, size=3)))
        R = R_prev @ quat_to_matrix(q / np.linalg.norm(q))
    return p, v, R, w


def _same_state(a: ControllerState, b: ControllerState) -> None:
    assert (a.h, a.jumps) == (b.h, b.jumps)
    for x, y in ((a.z, b.z), (a.b1, b.b1), (a.b2, b.b2), (a.q_hat, b.q_hat), (a.q1, b.q1)):
        np.testing.assert_allclose(x, y, rtol=RTOL, atol=1e-12)
    assert a.eta1 == pytest.approx(b.eta1, rel=RTOL, abs=1e-12)
    assert a.lyapunov == pytest.approx(b.lyapunov, rel=RTOL, abs=1e-12)


@pytest.mark.parametrize("level", ["kinematic", "full"])
@pytest.mark.parametrize(("kind", "rule"), [("hybrid", r) for r in RULES]
                         + [("discontinuous", "v2")])
def test_the_compiled_update_is_the_shells_step_for_step(level: str, kind: str,
                                                        rule: str) -> None:
    rng = np.random.default_rng(zlib.crc32(f"{level} {kind} {rule}".encode()))
    cfg = _config(rng, level, kind, rule)
    ref = reference_from_config(cfg)
    h0 = int(rng.choice([-1, 1]))
    compiled, shell = HybridController(cfg, h0), HybridController(cfg, h0, compiled=False)
    assert compiled.compiled and not shell.compiled
    t, R = 0.0, np.eye(3)
    for i in range(STEPS):
        p, v, R, w = _inputs(rng, i, R)
        a = compiled.update(t, p, v, R, w, ref(t))
        b = shell.update(t, p, v, R, w, ref(t))
        assert a.t == b.t
        assert a.thrust == pytest.approx(b.thrust, rel=RTOL)
        np.testing.assert_allclose(a.body_rates, b.body_rates, rtol=RTOL, atol=1e-12)
        if level == "full":
            np.testing.assert_allclose(a.torque, b.torque, rtol=RTOL, atol=1e-15)
        else:
            assert a.torque is None and b.torque is None
        if i % 3 == 0 or i == STEPS - 1:  # reading the state builds it: not every step
            _same_state(compiled.state, shell.state)
            la, lb = compiled.last, shell.last
            assert la.jumped == lb.jumped
            for x, y in ((la.zb_dot, lb.zb_dot), (la.mu, lb.mu), (la.R0, lb.R0),
                         (la.w1, lb.w1), (la.zb, lb.zb)):
                np.testing.assert_allclose(x, y, rtol=RTOL, atol=1e-12)
        t += float(rng.uniform(0.005, 0.05))
    print(f"{compiled.state.jumps} jumps")
    assert compiled.state.jumps >= 5  # the sequence exercised the jump logic


@pytest.mark.parametrize(("field", "bad", "message"), [
    ("p", np.array([0.0, np.inf, 0.0]), "p: expected 3 finite numbers"),
    ("v", np.array([np.nan, 0.0, 0.0]), "v: expected 3 finite numbers"),
    ("w", np.array([0.0, 0.0, -np.inf]), "w: expected 3 finite numbers"),
    ("R", np.diag([1.0, 1.0, 1.1]), "R: expected an orthonormal matrix"),
    ("R", np.diag([1.0, -1.0, -1.0]) @ np.diag([1.0, 1.0, -1.0]), "det \\+1"),
    ("R", np.full((3, 3), np.nan), "R: expected finite entries"),
])
def test_bad_arrays_are_refused_as_the_shell_refuses_them_and_change_nothing(
        field: str, bad: np.ndarray, message: str) -> None:
    cfg = load_config("config/sitl.yaml")
    ref = reference_from_config(cfg)
    good = {"p": ref(0.0).p, "v": ref(0.0).v, "R": np.eye(3), "w": np.zeros(3)}
    compiled, shell = HybridController(cfg), HybridController(cfg, compiled=False)
    for ctrl in (compiled, shell):
        ctrl.update(0.0, good["p"], good["v"], good["R"], good["w"], ref(0.0))
        args = {**good, field: bad}
        with pytest.raises(ValueError, match=message) as info:
            ctrl.update(0.02, args["p"], args["v"], args["R"], args["w"], ref(0.02))
        assert "\n" not in str(info.value)
    # Both carry on from the last good update, alike.
    a = compiled.update(0.04, good["p"], good["v"], good["R"], good["w"], ref(0.04))
    b = shell.update(0.04, good["p"], good["v"], good["R"], good["w"], ref(0.04))
    assert a.thrust == pytest.approx(b.thrust, rel=RTOL)
    _same_state(compiled.state, shell.state)


def test_a_time_not_after_the_last_or_not_finite_is_refused_by_both_and_changes_nothing(
        ) -> None:
    cfg = load_config("config/sitl.yaml")
    ref = reference_from_config(cfg)
    compiled, shell = HybridController(cfg), HybridController(cfg, compiled=False)
    q = np.array([0.9, 0.3, -0.2, 0.1])
    p, R, w = ref(1.0).p + 0.3, quat_to_matrix(q / np.linalg.norm(q)), np.ones(3)
    for ctrl in (compiled, shell):
        ctrl.update(1.0, p, ref(1.0).v, R, w, ref(1.0))
        for t in (1.0, 0.5):
            with pytest.raises(ValueError, match="t: expected a time after the previous update"):
                ctrl.update(t, p, ref(1.0).v, R, w, ref(1.0))
        for t in (np.nan, np.inf):
            with pytest.raises(ValueError, match="t: expected a finite time"):
                ctrl.update(t, p, ref(1.0).v, R, w, ref(1.0))
    # Both carry on from the update at 1 s, alike (the hold of z, b1, b2 over 0.03 s).
    a = compiled.update(1.03, p, ref(1.03).v, R, w, ref(1.03))
    b = shell.update(1.03, p, ref(1.03).v, R, w, ref(1.03))
    assert a.thrust == pytest.approx(b.thrust, rel=RTOL)
    np.testing.assert_allclose(a.body_rates, b.body_rates, rtol=RTOL, atol=1e-12)
    _same_state(compiled.state, shell.state)
    assert np.any(compiled.state.z != 0.0)
