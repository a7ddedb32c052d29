"""The law's discrete parts agree with an oracle written from the paper (tests/discrete_oracle.py,
which shares no code with ``hybrid_logic`` or ``path_lifting``): the lifted error quaternion q1
and the lift's memory (eq. 55), the jumps of h (eqs. 26, 28b, 44b, the V2 rule and its bounded
variants, h = sign(eta1) of the discontinuous baseline), and the jump map G (h <- -h, nothing
else changes, the output is the flow map at the new h). On random gains, random states and
states placed 1e-7 either side of each jump set's edge, at both levels, in both modes; for one
evaluation (the Python shell and the compiled update), along attitude paths through 180 degrees
flown by the controller, and in the batch controller with different gains per flight."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as hst

from gcs_hybrid.config import JUMP_RULES, Config, config_from_dict
from gcs_hybrid.control.batch_controller import BatchHybridController
from gcs_hybrid.control.compiled_update import (
    NO,
    UO,
    batch_inputs,
    bind_step,
    load_update,
    step_library,
    update_gains,
)
from gcs_hybrid.control.controller import HybridController, LawEvaluator
from gcs_hybrid.control.params import ControlParams
from gcs_hybrid.rotations import rotation_from_vector
from tests import discrete_oracle as oracle
from tests.randomstates import (
    gain_overrides,
    random_reference,
    random_state,
    stacked_reference,
)

#: How far [in eta1, or in V2] from a jump set's edge the edge states are put: far above the
#: round-off of R1 = R R0^T (1e-15), far below anything a flight would resolve.
EDGE = 1e-7
TOL = 1e-12  #: q1 and the memory, oracle against law
LEVELS = hst.sampled_from(["kinematic", "full"])
MODES = hst.tuples(hst.sampled_from(["hybrid", "discontinuous"]), LEVELS,
                   hst.sampled_from(JUMP_RULES))
#: Where to put the state, with the modes whose decision that place tests (_place).
PLACES = hst.one_of(
    hst.tuples(hst.just("random"), MODES),
    hst.tuples(hst.just("phi_edge"), MODES),
    hst.tuples(hst.just("eta_edge"), hst.tuples(hst.just("hybrid"), hst.just("kinematic"),
                                                hst.sampled_from(JUMP_RULES))),
    hst.tuples(hst.just("eta_edge"), hst.tuples(hst.just("hybrid"), hst.just("full"),
                                                hst.sampled_from(["paper", "guarded"]))),
    hst.tuples(hst.just("sign_edge"), hst.tuples(hst.just("discontinuous"), LEVELS,
                                                 hst.sampled_from(JUMP_RULES))),
    hst.tuples(hst.just("v2_edge"), hst.tuples(hst.just("hybrid"), hst.just("full"),
                                               hst.sampled_from(["v2", "bounded"]))),
    hst.tuples(hst.just("bound_edge"), hst.tuples(hst.just("hybrid"), hst.just("full"),
                                                  hst.sampled_from(["bounded", "guarded"]))))


def _config(gains: dict, mode: tuple[str, str, str]) -> Config:
    kind, level, rule = mode
    return config_from_dict({}, {**gains, "controller.kind": kind, "controller.level": level,
                                 "gains.jump_rule": rule})


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


class Probe:
    """The law for one config at one vehicle state and reference sample, with the controller's
    states (z, b1, b2) given: its evaluation at any h and memory, and w1 at both h."""

    def __init__(self, cfg: Config, rng: np.random.Generator) -> None:
        self.law = LawEvaluator(ControlParams.from_config(cfg))
        self.logic = oracle.JumpLogic.from_config(cfg)
        self.alpha = cfg.gains.alpha
        s = random_state(rng)
        self.p, self.v, self.w, self.R = s["p"], s["v"], s["w"], s["R"]
        self.ref = random_reference(rng)
        self.zb = rng.normal(scale=0.5, size=9)

    def evaluate(self, h: int, memory: np.ndarray | None, allow_jump: bool = True):
        return self.law.evaluate_states(0.0, self.p, self.v, self.R, self.w, self.ref, h,
                                        self.zb, memory, 0, allow_jump)

    def _row(self, h: int, memory: np.ndarray | None) -> np.ndarray:
        """The compiled update's input at this state, h and memory (a first update: dt = 0)."""
        return batch_inputs(self.p[None], self.v[None], self.R[None], self.w[None],
                            stacked_reference(self.ref, 1), np.arange(1), np.zeros(1),
                            self.zb[None], np.zeros((1, 9)), np.array([h]),
                            np.zeros((1, 4)) if memory is None else memory[None],
                            np.array([memory is not None]))[0]

    def compiled(self, h: int, memory: np.ndarray | None) -> np.ndarray | None:
        """The compiled update (the batch's, one call) at this state, h and memory: its output
        row, None where nothing compiles."""
        entry = load_update(self.law.P.level, self.law.P.pos.sat.name)
        if entry is None:
            return None
        out = np.empty((1, NO))
        entry[0](self._row(h, memory)[None], update_gains(self.law.P)[None], out)
        return out[0]

    def single(self, h: int, memory: np.ndarray | None) -> tuple[int, np.ndarray] | None:
        """HybridController's compiled step (``update_step``: the flow at h, again at -h where
        h jumps) at this state, h and memory, as a first update: its status and output, None
        where nothing compiles."""
        lib = step_library(self.law.P.level, self.law.P.pos.sat.name)
        if lib is None:
            return None
        u, out, first = self._row(h, memory), np.zeros(NO), np.array([0.0, np.nan])
        return bind_step(lib, u, update_gains(self.law.P), out, first)(), out

    def r0(self) -> np.ndarray:
        """R0 (eq. 15): a function of p0, v0, z and the reference only, not of R, w, h, q_hat."""
        return self.evaluate(1, None, allow_jump=False).R0

    def flip_change(self, h: int, memory: np.ndarray | None, eta1: float) -> float | None:
        """V2(x, -h) - V2(x, h) (oracle, from w1 at both h), None where the rule needs none."""
        if not self.logic.uses_w1():
            return None
        w1_h = self.evaluate(h, memory, allow_jump=False).w1
        w1_minus = self.evaluate(-h, memory, allow_jump=False).w1
        return oracle.v2_flip_change(self.logic.k, h, eta1, self.w, w1_h, w1_minus)

    def aim_w(self, h: int, memory: np.ndarray, target: float) -> None:
        """Set w so that V2(x, -h) - V2(x, h) = ``target``: it is affine in w (w1 does not
        depend on w), decreasing along dw1 = w1(-h) - w1(h) at the rate |dw1|^2."""
        at_h = self.evaluate(h, memory, allow_jump=False)
        dw1 = self.evaluate(-h, memory, allow_jump=False).w1 - at_h.w1
        current = self.flip_change(h, memory, at_h.state.eta1)
        self.w = self.w + (current - target) / (dw1 @ dw1) * dw1


def _edge_quaternion(rng: np.random.Generator, eta: float) -> np.ndarray:
    return np.concatenate(([eta], np.sqrt(1.0 - eta * eta) * _unit(rng.normal(size=3))))


def _place(probe: Probe, rng: np.random.Generator, where: str, side: float,
           h: int) -> np.ndarray | None:
    """Put the attitude error R R0^T where ``where`` says: anywhere (``random``), or at an edge,
    on its jump side (``side`` = -1) or its flow side (+1): h eta1 = -delta -+ EDGE
    (``eta_edge``), h eta1 = -+ EDGE (``sign_edge``), dV2 = -4 k delta -+ EDGE (``v2_edge``), or
    h eta1 <= -delta with dV2 = B -+ EDGE (``bound_edge``, where the bound decides). Return the
    lift's memory: at an edge the placed q itself, so that the lift gives q1 = q; at Phi's edge
    (``phi_edge``) one almost orthogonal to q, on the side of -q (-1) or of q (+1)."""
    logic = probe.logic
    eta = {"eta_edge": h * (side * EDGE - logic.delta), "sign_edge": h * side * EDGE,
           "bound_edge": -h * rng.uniform(logic.delta, 1.0)}.get(where)
    q = _unit(rng.normal(size=4)) if eta is None else _edge_quaternion(rng, eta)
    probe.R = oracle.rotation(q) @ probe.r0()
    if where == "random":
        return [None, q, -q, _unit(q + 0.3 * rng.normal(size=4)),
                _unit(rng.normal(size=4))][int(rng.integers(5))]
    if where == "phi_edge":  # a memory almost orthogonal to q: q_hat^T q = -+ 1e-3
        other = rng.normal(size=4)
        return _unit(_unit(other - (other @ q) * q) - side * 1e-3 * q)
    if where in ("v2_edge", "bound_edge") and logic.uses_w1():
        target = -4.0 * logic.k * logic.delta if where == "v2_edge" else logic.bound
        probe.aim_w(h, q, target + side * EDGE * (1.0 + abs(target)))
    return q


@settings(max_examples=250, deadline=None)
@given(gains=gain_overrides(), place=PLACES, seed=hst.integers(0, 2**32 - 1),
       side=hst.sampled_from([-1.0, 1.0]), h=hst.sampled_from([-1, 1]))
def test_one_evaluation_lifts_and_jumps_as_the_paper_says(gains, place, seed, side, h):
    where, mode = place
    rng = np.random.default_rng(seed)
    probe = Probe(_config(gains, mode), rng)
    memory = _place(probe, rng, where, side, h)
    ev = probe.evaluate(h, memory)
    q1, new_memory = oracle.lift(memory, probe.R @ ev.R0.T, probe.alpha)
    assert np.max(np.abs(ev.state.q1 - q1)) < TOL, (ev.state.q1, q1)
    assert np.max(np.abs(ev.state.q_hat - new_memory)) < TOL, (ev.state.q_hat, new_memory)
    assert ev.state.eta1 == ev.state.q1[0]
    eta1 = float(q1[0])
    dv2 = probe.flip_change(h, memory, eta1)
    jump = probe.logic.jumps(h, eta1, dv2)
    assert ev.jumped is jump, (h, eta1, dv2, probe.logic)
    h_after = -h if jump else h
    assert (ev.state.h, ev.state.jumps) == (h_after, int(jump))
    # The jump map G: h <- -h, z, b1, b2 unchanged; the output is the flow map at the new h.
    assert np.array_equal(ev.zb, probe.zb)
    flow = probe.evaluate(h_after, memory, allow_jump=False)
    assert ev.command.thrust == flow.command.thrust
    assert np.array_equal(ev.command.body_rates, flow.command.body_rates)
    assert np.array_equal(ev.zb_dot, flow.zb_dot)
    # The compiled update, the same step as one call.
    out = probe.compiled(h, memory)
    if out is not None:
        assert np.max(np.abs(out[UO["q1"]] - q1)) < TOL, (out[UO["q1"]], q1)
        assert np.max(np.abs(out[UO["q_hat"]] - new_memory)) < TOL
        assert (out[UO["h"].start], bool(out[UO["jumped"].start])) == (h_after, jump)
        assert np.array_equal(out[UO["zb"]], probe.zb)
        # HybridController's step: the same outputs, the flow at the new h among them.
        status, single = probe.single(h, memory)
        assert status == int(jump)
        assert np.array_equal(single, out), np.max(np.abs(single - out))


def _path(rng: np.random.Generator, n: int, R0: np.ndarray) -> list[np.ndarray]:
    """Rotations R(t) = exp(S(theta(t) a)) R0 (a random axis a): the error R R0^T turns through
    0..4 pi and back (eta1 sweeps [-1, 1] four times) at up to 0.2 rad a sample, with 0.2 deg
    noise and, one sample in 30, a glitch of 120-170 deg."""
    axis = _unit(rng.normal(size=3))
    theta = rng.uniform(0.0, 2.0 * np.pi) + 4.0 * np.pi * np.sin(np.linspace(0.0, np.pi, n)) ** 2
    out = []
    for th in theta:
        noise = rng.normal(scale=np.radians(0.2), size=3)
        if rng.uniform() < 0.03:
            noise = _unit(rng.normal(size=3)) * np.radians(rng.uniform(120.0, 170.0))
        out.append(rotation_from_vector(noise) @ rotation_from_vector(th * axis) @ R0)
    return out


class Follower:
    """The oracle's own h and memory along a sequence of the law's evaluations."""

    def __init__(self, cfg: Config) -> None:
        self.logic = oracle.JumpLogic.from_config(cfg)
        self.law = LawEvaluator(ControlParams.from_config(cfg))
        self.alpha = cfg.gains.alpha
        self.h, self.memory, self.jumps = cfg.controller.h0, None, 0

    def r0(self, p, v, ref, zb) -> np.ndarray:
        """R0 (eq. 15) at (p, v) and (z, b1, b2): R, w, h and the memory do not change it."""
        return self.law.evaluate_states(0.0, p, v, np.eye(3), np.zeros(3), ref, 1, zb, None, 0,
                                        False).R0

    def step(self, p, v, R, w, ref, zb) -> tuple[np.ndarray, np.ndarray, int, int]:
        """(q1, memory, h, jumps) after the sample (p, v, R, w) with the law's (z, b1, b2)."""
        at = self.law.evaluate_states(0.0, p, v, R, w, ref, self.h, zb, self.memory, 0, False)
        q1, memory = oracle.lift(self.memory, R @ at.R0.T, self.alpha)
        dv2 = None
        if self.logic.uses_w1():
            minus = self.law.evaluate_states(0.0, p, v, R, w, ref, -self.h, zb, self.memory, 0,
                                             False)
            dv2 = oracle.v2_flip_change(self.logic.k, self.h, float(q1[0]), w, at.w1, minus.w1)
        if self.logic.jumps(self.h, float(q1[0]), dv2):
            self.h, self.jumps = -self.h, self.jumps + 1
        self.memory = memory
        return q1, memory, self.h, self.jumps


def _hover(rng: np.random.Generator) -> SimpleNamespace:
    ref = random_reference(rng, moving_attitude=False)
    ref.v, ref.a, ref.j, ref.s = (np.zeros(3) for _ in range(4))
    return ref


@settings(max_examples=12, deadline=None)
@given(gains=gain_overrides(), mode=MODES, seed=hst.integers(0, 2**32 - 1),
       h0=hst.sampled_from([-1, 1]))
def test_the_controller_along_attitude_paths_through_180_degrees(gains, mode, seed, h0):
    """HybridController.update, sample after sample, against the oracle's own h and memory."""
    rng = np.random.default_rng(seed)
    cfg = _config({**gains, "controller.h0": h0}, mode)
    ctrl, follower = HybridController(cfg), Follower(cfg)
    ref = _hover(rng)
    p, v, w = ref.p + rng.normal(scale=0.2, size=3), rng.normal(scale=0.2, size=3), np.zeros(3)
    for i, R in enumerate(_path(rng, 200, follower.r0(p, v, ref, np.zeros(9)))):
        ctrl.update(0.02 * i, p, v, R, w, ref)
        q1, memory, h, jumps = follower.step(p, v, R, w, ref, ctrl.last.zb)
        st = ctrl.state
        assert np.max(np.abs(st.q1 - q1)) < TOL and np.max(np.abs(st.q_hat - memory)) < TOL, i
        assert (st.h, st.jumps) == (h, jumps), (i, st.eta1)
    # A path whose eta1 swept [-1, 1] without a jump (a delta near 1 among the random gains)
    # checked nothing of the jumps: not counted as an example.
    assume(follower.jumps > 0 or follower.logic.uses_w1())


@settings(max_examples=6, deadline=None)
@given(gains=hst.lists(gain_overrides(), min_size=4, max_size=4), mode=MODES,
       seed=hst.integers(0, 2**32 - 1))
def test_the_batch_controller_with_different_gains_per_flight(gains, mode, seed):
    """BatchHybridController's own lift and jump logic (on arrays), each flight against the
    oracle with that flight's gains."""
    rng = np.random.default_rng(seed)
    kind, level, _ = mode
    cfgs = [_config(g, (kind, level, str(rule))) for g, rule in
            zip(gains, rng.permutation(JUMP_RULES), strict=True)]
    n, ref = len(cfgs), _hover(rng)
    batch, followers = BatchHybridController(cfgs), [Follower(c) for c in cfgs]
    p = ref.p + rng.normal(scale=0.2, size=(n, 3))
    v, w = rng.normal(scale=0.2, size=(n, 3)), rng.normal(scale=0.5, size=(n, 3))
    paths = [_path(rng, 120, f.r0(p[i], v[i], ref, np.zeros(9)))
             for i, f in enumerate(followers)]
    for k in range(120):
        R = np.array([path[k] for path in paths])
        batch.update(np.full(n, 0.02 * k), p, v, R, w, stacked_reference(ref, n))
        for i, f in enumerate(followers):
            q1, memory, h, jumps = f.step(p[i], v[i], R[i], w[i], ref, batch.zb[i])
            assert np.max(np.abs(batch.q_hat[i] - memory)) < TOL, (k, i)
            assert abs(batch.eta1[i] - q1[0]) < TOL, (k, i)
            assert (batch.h[i], batch.jumps[i]) == (h, jumps), (k, i, batch.eta1[i])


# -- the oracle itself ------------------------------------------------------------------------

@settings(max_examples=100, deadline=None)
@given(hst.lists(hst.floats(-1.0, 1.0), min_size=4, max_size=4).filter(
    lambda x: np.linalg.norm(x) > 0.1))
def test_the_oracles_quaternion_of_a_rotation_is_the_pair_that_gives_it(x):
    q = _unit(np.array(x))
    got = oracle.quaternion(oracle.rotation(q))
    assert min(np.max(np.abs(got - q)), np.max(np.abs(got + q))) < 1e-12
    assert np.max(np.abs(oracle.rotation(got) - oracle.rotation(q))) < 1e-12


@settings(max_examples=300, deadline=None)
@given(mode=MODES, h=hst.sampled_from([-1, 1]), eta1=hst.floats(-1.0, 1.0),
       delta=hst.floats(0.01, 0.99), k=hst.floats(0.1, 10.0), bound=hst.floats(0.0, 30.0),
       dv2=hst.floats(-100.0, 100.0))
def test_after_a_jump_of_the_oracle_the_state_is_in_the_flow_set(mode, h, eta1, delta, k, bound,
                                                                dv2):
    """G(D) in C (Theorems 2 and 3): flipped at a fixed state (dV2 -> -dV2) the state does not
    jump again, for every rule whose bound is below the 4 k delta of hysteresis."""
    kind, level, rule = mode
    logic = oracle.JumpLogic(level, rule, min(bound, 3.99 * k * delta), delta, k,
                             kind == "discontinuous")
    if logic.jumps(h, eta1, dv2):
        assert not logic.jumps(-h, eta1, -dv2)
