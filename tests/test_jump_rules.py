"""The full level's jump rules (gains.jump_rule) as sets of states: the V2 rule, the paper's
eq. (44b), the bounded rule (the V2 rule, or the paper's where V2 rises by at most B) and the
guarded rule (the paper's where V2 rises by at most B).

States are (h, eta1, k, delta, w~, dw1) with dV2 = V2(x, -h) - V2(x, h) of eq. (46) at fixed state.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as hst

from gcs_hybrid.config import JUMP_RULES
from gcs_hybrid.control.hybrid_logic import (
    JumpRule,
    full_level_jump,
    kinematic_jump,
    rule_arrays,
    v2_jump_change,
)

_f = hst.floats(-3.0, 3.0, allow_nan=False)
_vec = hst.tuples(_f, _f, _f).map(np.array)
STATES = hst.tuples(hst.sampled_from([-1, 1]), hst.floats(-1.0, 1.0), hst.floats(0.1, 5.0),
                    hst.floats(0.01, 0.99), _vec, _vec)
BOUNDS = hst.floats(0.0, 50.0)


def _jump(rule: JumpRule, state: tuple, bound: float = 0.0) -> bool:
    return bool(full_level_jump(*state, *rule_arrays(rule, bound)))


def _dv2(state: tuple) -> float:
    h, eta1, k, _, w_tilde, dw1 = state
    return float(v2_jump_change(h, eta1, k, w_tilde, dw1))


def test_the_configs_rule_names_are_the_rules():
    assert JUMP_RULES == tuple(r.value for r in JumpRule)


@settings(max_examples=300, deadline=None)
@given(STATES)
def test_the_paper_rule_is_eq_44b_and_the_v2_rule_lowers_v2_by_4_k_delta(state):
    h, eta1, k, delta = state[:4]
    assert _jump(JumpRule.PAPER, state) == bool(kinematic_jump(h, eta1, delta))
    assert _jump(JumpRule.V2, state) == (_dv2(state) <= -4.0 * k * delta)


@settings(max_examples=300, deadline=None)
@given(STATES)
def test_bounded_with_bound_zero_adds_the_paper_jumps_that_do_not_raise_v2(state):
    h, eta1, _, delta = state[:4]
    paper_not_rising = bool(kinematic_jump(h, eta1, delta)) and _dv2(state) <= 0.0
    assert _jump(JumpRule.BOUNDED, state, 0.0) == (_jump(JumpRule.V2, state) or paper_not_rising)


@settings(max_examples=300, deadline=None)
@given(STATES)
def test_bounded_with_an_infinite_bound_is_the_union_of_the_v2_and_paper_rules(state):
    union = _jump(JumpRule.V2, state) or _jump(JumpRule.PAPER, state)
    assert _jump(JumpRule.BOUNDED, state, np.inf) == union


@settings(max_examples=300, deadline=None)
@given(STATES, BOUNDS)
def test_guarded_is_the_paper_rule_cut_by_the_bound_and_bounded_adds_the_v2_rule(state, bound):
    h, eta1, _, delta = state[:4]
    guarded = _jump(JumpRule.GUARDED, state, bound)
    assert guarded == (bool(kinematic_jump(h, eta1, delta)) and _dv2(state) <= bound)
    assert _jump(JumpRule.BOUNDED, state, bound) == (_jump(JumpRule.V2, state) or guarded)
    assert _jump(JumpRule.GUARDED, state, np.inf) == _jump(JumpRule.PAPER, state)


@settings(max_examples=300, deadline=None)
@given(STATES, BOUNDS, BOUNDS)
def test_the_bounded_jump_set_grows_with_the_bound_from_the_v2_rules(state, b1, b2):
    low, high = sorted((b1, b2))
    assert _jump(JumpRule.V2, state) <= _jump(JumpRule.BOUNDED, state, low)
    assert _jump(JumpRule.BOUNDED, state, low) <= _jump(JumpRule.BOUNDED, state, high)
    assert _jump(JumpRule.GUARDED, state, low) <= _jump(JumpRule.GUARDED, state, high)


@settings(max_examples=300, deadline=None)
@given(STATES, BOUNDS)
def test_a_jump_of_either_bounded_rule_raises_v2_by_at_most_the_bound(state, bound):
    for rule in (JumpRule.BOUNDED, JumpRule.GUARDED):
        if _jump(rule, state, bound):
            assert _dv2(state) <= bound


@settings(max_examples=300, deadline=None)
@given(STATES, BOUNDS, hst.sampled_from(list(JumpRule)))
def test_no_rule_jumps_straight_back_below_a_bound_of_4_k_delta(state, bound, rule):
    """Hysteresis: after a flip at a fixed state (h -> -h, w~ -> w~ - dw1, dw1 -> -dw1, so
    dV2 -> -dV2) the state is not in the jump set again, for a bound under 4 k delta."""
    h, eta1, k, delta, w_tilde, dw1 = state
    bound = min(bound, 4.0 * k * delta * 0.999)
    if _jump(rule, state, bound):
        back = (-h, eta1, k, delta, w_tilde - dw1, -dw1)
        assert abs(_dv2(back) + _dv2(state)) <= 1e-9 * (1.0 + abs(_dv2(state)))
        assert not _jump(rule, back, bound)


@settings(max_examples=100, deadline=None)
@given(hst.lists(STATES, min_size=1, max_size=8), hst.lists(BOUNDS, min_size=8, max_size=8),
       hst.lists(hst.sampled_from(list(JumpRule)), min_size=8, max_size=8))
def test_on_stacks_each_row_is_its_own_state_and_rule(states, bounds, rules):
    n = len(states)
    cols = [np.array([s[j] for s in states]) for j in range(6)]
    arrays = [rule_arrays(r, b) for r, b in zip(rules[:n], bounds[:n], strict=True)]
    use_v2, rise = (np.array(c) for c in zip(*arrays, strict=True))
    stacked = full_level_jump(*cols, use_v2, rise)
    assert stacked.shape == (n,)
    expected = [_jump(r, s, b) for r, s, b in zip(rules[:n], states, bounds[:n], strict=True)]
    assert list(stacked) == expected
