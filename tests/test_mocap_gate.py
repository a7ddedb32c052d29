"""Pose sanity gate (gcs_hybrid.pose_filter)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs_hybrid.pose_filter import Candidate, GateParams, GateState, gate

PARAMS = GateParams(max_speed_m_s=10.0, noise_floor_m=0.05, reanchor_after_s=0.5)
Q = np.array([1.0, 0.0, 0.0, 0.0])


def cand(stamp: float, p=(0.0, 0.0, -1.0), q=Q, t_receive: float | None = None) -> Candidate:
    return Candidate(stamp, stamp if t_receive is None else t_receive, np.array(p, dtype=float),
                     np.array(q, dtype=float))


def run(frames: list[Candidate]) -> list[str | None]:
    state, out = GateState(), []
    for f in frames:
        state, _, reason = gate(PARAMS, state, f)
        out.append(reason)
    return out


def test_accepts_and_normalises() -> None:
    q = np.array([1.0, 0.0, 0.0, 0.0005]) * (1 + 5e-4)
    state, ok, reason = gate(PARAMS, GateState(), cand(1.0, q=q))
    assert reason is None and ok is not None
    assert np.linalg.norm(ok.quaternion) == pytest.approx(1.0, abs=1e-15)
    assert state.last_stamp == 1.0


@pytest.mark.parametrize("bad", [
    cand(1.0, p=(math.nan, 0, 0)), cand(1.0, q=(math.inf, 0, 0, 0)), cand(math.nan),
    cand(1.0, t_receive=math.nan)])
def test_non_finite(bad: Candidate) -> None:
    state, ok, reason = gate(PARAMS, GateState(), bad)
    assert (ok, reason) == (None, "non_finite")
    assert state.last_stamp is None


@pytest.mark.parametrize("q", [(1.0011, 0, 0, 0), (0.5, 0.5, 0, 0), (0, 0, 0, 0)])
def test_non_unit_quaternion(q) -> None:
    assert run([cand(1.0, q=q)]) == ["non_unit_quaternion"]


def test_timestamps_must_increase() -> None:
    assert run([cand(1.0), cand(1.0), cand(0.99), cand(1.01)]) == [
        None, "repeated_timestamp", "backwards_timestamp", None]


def test_position_jump_against_speed_and_noise_floor() -> None:
    # 10 m/s * 0.01 s + 0.05 m = 0.15 m allowed
    assert run([cand(1.0, p=(0, 0, 0)), cand(1.01, p=(0.14, 0, 0)), cand(1.02, p=(10.14, 0, 0)),
                cand(1.03, p=(0.28, 0, 0))]) == [None, None, "position_jump", None]
    # the jump is measured from the last accepted frame: after 1.1 s, 10 m is credible
    assert run([cand(0.0, p=(0, 0, 0), t_receive=0.0), cand(0.1, p=(10, 0, 0), t_receive=0.1),
                cand(1.1, p=(10, 0, 0), t_receive=0.45 + 0.55)]) == [None, "position_jump", None]
    # noise floor at (almost) zero dt
    assert run([cand(1.0), cand(1.000001, p=(0.04, 0, -1.0))]) == [None, None]


def test_reanchors_after_a_gap_so_a_restarted_clock_does_not_lock_the_gate() -> None:
    state, _, _ = gate(PARAMS, GateState(), cand(100.0, t_receive=1.0))
    state, ok, reason = gate(PARAMS, state, cand(0.5, t_receive=1.2))
    assert reason == "stamp_stale"  # 99.7 s behind the anchor's stamp for the receive time
    state, ok, reason = gate(PARAMS, state, cand(0.6, p=(3, 0, 0), t_receive=1.6))
    assert reason is None and ok is not None and state.reanchors == 1
    assert run([cand(0.0), cand(0.01)]) == [None, None]
