"""Pose sanity gate (gcs_hybrid.mocap.gate)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs_hybrid.config import MocapInputConfig
from gcs_hybrid.mocap.gate import Candidate, GateParams, GateState, gate
from gcs_hybrid.mocap.pipeline import PoseFrame, PosePipeline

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


# -- stamps against receive times (finding D5) ---------------------------------------------------
#: The vehicle's clock runs 90 s ahead of the ground station's; poses arrive 20 ms after capture.
OFFSET_S, LATENCY_S = 90.0, 0.02


def pipeline(**kw) -> PosePipeline:
    c = MocapInputConfig(**kw)
    c.validate("mocap_input")
    return PosePipeline(c)


def genuine(k: int) -> tuple[float, float, np.ndarray]:
    """Frame k of a body moving at 1 m/s along x at 100 Hz: (stamp, receive time, position)."""
    stamp = 100.0 + 0.01 * k
    return stamp, stamp - OFFSET_S + LATENCY_S, np.array([0.01 * k, 0.0, -1.0])


def offer(pipe: PosePipeline, stamp: float, t_receive: float, p: np.ndarray,
          mapped: bool) -> PoseFrame | None:
    """One pose through the pipeline: its capture time mapped from the stamp (TIMESYNC known), or
    receive - latency (the source's fallback before the mapping exists)."""
    t_capture = stamp - OFFSET_S if mapped else t_receive - LATENCY_S
    return pipe.process(stamp, t_capture, t_receive, p, Q, time_fallback=not mapped)


@pytest.mark.parametrize("mapped", [True, False], ids=["mapped", "fallback"])
def test_a_pose_stamped_10_s_ahead_is_rejected_and_never_becomes_the_anchor(mapped: bool) -> None:
    """D5: one plausible ATT_POS_MOCAP stamped +10 s was accepted (the allowed jump grew with the
    stamp gap) and the next 500 genuine frames were rejected behind it."""
    pipe = pipeline()
    for k in range(50):
        assert offer(pipe, *genuine(k), mapped) is not None
    stamp, t_receive, p = genuine(49)
    assert offer(pipe, stamp + 10.0, t_receive + 0.005, p + [0.01, 0, 0], mapped) is None
    assert pipe.rejected == {"stamp_future": 1}
    frames = [offer(pipe, *genuine(k), mapped) for k in range(50, 100)]
    assert all(f is not None for f in frames)
    np.testing.assert_allclose([f.position for f in frames],
                               [genuine(k)[2] for k in range(50, 100)])
    assert pipe.state.last_stamp == genuine(99)[0] and pipe.state.reanchors == 0


def test_a_stamp_must_map_between_its_receive_time_and_the_latest_credible_capture() -> None:
    params = GateParams(max_speed_m_s=10.0, max_latency_s=0.25, stamp_tolerance_s=0.02)

    def reason(t_capture: float) -> str | None:
        frame = Candidate(5.0, 10.0, np.zeros(3), Q, t_capture=t_capture)
        return gate(params, GateState(), frame)[2]

    assert [reason(t) for t in (10.01, 10.03, 9.76, 9.74, 10.0 + math.inf)] == [
        None, "stamp_future", None, "stamp_stale", "non_finite"]


def test_a_stamp_gap_longer_than_the_receive_gap_buys_no_larger_jump() -> None:
    # 0.2 s of stamps in 10 ms of receive time (within the latency window): the jump allowed is
    # 0.05 m + 10 m/s x (10 ms + 20 ms tolerance) = 0.35 m, not 2.05 m
    assert run([cand(1.0, p=(0, 0, 0), t_receive=1.0), cand(1.2, p=(1.0, 0, 0), t_receive=1.01),
                cand(1.21, p=(0.3, 0, 0), t_receive=1.02)]) == [None, "position_jump", None]


def test_reanchoring_forgets_the_last_capture_time() -> None:
    """A source restarted while unseen, whose clock (mapped) went back by 0.1 s: after the
    re-anchoring (timeout_s without a frame) it is accepted, and its frames say they start a new
    anchoring (a consumer's filter must not continue across it)."""
    pipe = pipeline(max_latency_s=1.0)
    first = pipe.process(100.0, 10.0, 10.0, np.zeros(3), Q)
    assert first is not None and first.anchor == 0
    restarted = pipe.process(0.5, 9.9, 10.6, np.zeros(3), Q)
    assert restarted is not None and restarted.anchor == 1
    assert pipe.rejected == {} and pipe.state.reanchors == 1
