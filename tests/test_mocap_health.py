"""The mocap failsafe judges what was measured (issue 19): a pose lost for longer than
``flight.mocap_timeout_s`` (by capture time) is a disagreement only after DISAGREEING_FRAMES
frames that arrived in time disagreed, and its text says what was seen instead (the station
stalled, frames stale, frames that were no poses, none at all); the intake counts each rejected
pose when its frame arrived, clears them with a valid frame, and takes what waits even when its
wait timed out."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from gcs_hybrid.config import load_config
from gcs_hybrid.flight.mocap_health import DISAGREEING_FRAMES, MocapHealth
from gcs_hybrid.flight.mocap_intake import MocapIntake
from gcs_hybrid.mocap.pipeline import PoseFrame
from gcs_hybrid.mocap.verdicts import Verdicts

LIMIT_S = load_config("config/scenarios/sitl_paper.yaml").flight.mocap_timeout_s
EST = load_config("config/scenarios/sitl_paper.yaml").estimator


def rejected(*reasons: str, at: float = 100.0) -> Verdicts:
    seen = Verdicts()
    for reason in reasons:
        seen = seen.add(reason, at)
    return seen


@pytest.mark.parametrize(("health", "kind", "says", "not_says"), [
    (MocapHealth(0.61, Verdicts(), 0.61), "mocap_timeout", "none arrived for 0.61 s",
     ("stale", "disagree", "stalled")),
    (MocapHealth(0.61, rejected(*["stamp_stale"] * 50), 0.0), "mocap_timeout",
     "50 arrived stale", ("none arrived", "disagree")),
    (MocapHealth(0.61, rejected(*["position_jump"] * DISAGREEING_FRAMES), 0.0),
     "mocap_disagreement", f"{DISAGREEING_FRAMES} frames that arrived in time disagreed "
     f"(position_jump {DISAGREEING_FRAMES})", ("stale",)),
    (MocapHealth(0.61, rejected(*["prediction_mismatch"] * 30, *["stamp_stale"] * 20), 0.0),
     "mocap_disagreement", "30 frames that arrived in time disagreed (prediction_mismatch 30, "
     "stamp_stale 20)", ()),
    (MocapHealth(0.61, rejected(*["stamp_stale"] * 40, *["position_jump"] *
                                (DISAGREEING_FRAMES - 1)), 0.0),
     "mocap_timeout", f"40 arrived stale (captured more than mocap_input.max_latency_s before "
     f"they arrived); {DISAGREEING_FRAMES - 1} arrived in time and disagreed", ("none",)),
    (MocapHealth(0.61, rejected(*["non_finite"] * 7), 0.0), "mocap_timeout",
     "7 were no poses (non_finite 7)", ("none", "stale", "disagree")),
    (MocapHealth(1.02, Verdicts(), 0.0, loop_gap_s=1.0), "mocap_timeout",
     "the ground station stalled for 1.00 s", ("none", "stale", "disagree")),
])
def test_a_lost_pose_is_named_by_what_was_measured(health, kind, says, not_says):
    got_kind, text = health.lost(LIMIT_S)
    assert got_kind == kind and says in text and "\n" not in text
    assert text.startswith(f"no valid mocap frame for {health.pose_age_s:.2f} s: ")
    assert not any(word in text for word in not_says), text


@pytest.mark.parametrize("age_s", [0.0, 0.3, LIMIT_S])
def test_a_pose_within_the_timeout_is_no_failsafe_whatever_was_rejected(age_s):
    seen = rejected(*["position_jump"] * 40, *["stamp_stale"] * 10)
    assert MocapHealth(age_s, seen, 0.0, loop_gap_s=0.4).lost(LIMIT_S) is None


def frame(t: float, x: float = 0.0, before: Verdicts | None = None) -> PoseFrame:
    return PoseFrame(t, t + 0.02, np.array([x, 0.0, -1.0]), np.eye(3),
                     np.array([1.0, 0.0, 0.0, 0.0]), rejected_before=before or Verdicts())


def test_rejections_count_from_their_frames_until_a_valid_frame_clears_them():
    """The source's rejections between two accepted frames ride on the later one; the flight's
    own (prediction_mismatch) are added when it takes the frame; a fused frame clears them all;
    those after the source's newest accepted frame come with the check (``pending``)."""
    now = [0.0]
    intake = MocapIntake(EST, lambda *a, **k: None, clock=lambda: now[0])
    for k in range(20):
        assert intake.take(frame(0.01 * k))
    stale = rejected("stamp_stale", "stamp_stale", at=0.215)
    assert not intake.take(frame(0.2, x=0.5, before=stale))  # 0.5 m off the prediction
    health = intake.health(0.23, rejected("position_jump", at=0.225), 0.01)
    assert health.since_valid.reasons == {"stamp_stale": 2, "prediction_mismatch": 1,
                                          "position_jump": 1}
    assert (health.since_valid.disagreeing, health.since_valid.stale) == (2, 2)
    assert health.arrival_age_s == pytest.approx(0.23 - 0.225)
    assert health.pose_age_s == pytest.approx(0.23 - 0.19)
    assert intake.take(frame(0.21))
    assert intake.health(0.24, Verdicts(), 0.01).since_valid == Verdicts()


def test_the_pose_age_counts_from_when_the_newest_frames_were_taken_until_the_takeoff():
    """After a gap in the taking (the station did not run), the age the pose had reached when
    it took the next frames stands; what the intake saw before its watch began does not."""
    now = [0.0]
    intake = MocapIntake(EST, lambda *a, **k: None, clock=lambda: now[0])
    intake.put(frame(0.0))
    intake.take_waiting()
    now[0] = 0.8  # 0.8 s without a take: frames waited
    intake.put(frame(0.77))
    intake.put(frame(0.78))
    assert intake.take_waiting() is intake.frame and intake.late == 1
    assert intake.health(0.81, Verdicts(), 0.0).pose_age_s == pytest.approx(0.8)
    intake.put(frame(0.79))
    intake.watch()  # the takeoff
    assert intake.health(0.81, Verdicts(), 0.0).pose_age_s == pytest.approx(0.81 - 0.79)


def test_a_frame_that_came_as_the_wait_timed_out_is_taken_before_the_checks():
    """The wait for a frame and the frame's arrival at the same loop iteration: the wait ends
    by its timeout, and the frame is taken all the same (not left for after the checks). A
    wait of 0 (the takeoff's first step) does not wait: it takes what is there."""
    intake = MocapIntake(EST, lambda *a, **k: None, clock=lambda: 0.03)
    came = frame(0.01)

    async def main() -> tuple[PoseFrame | None, PoseFrame | None]:
        asyncio.get_running_loop().call_soon(intake.put, came)
        return await intake.receive(0.0), await intake.receive(1e-9)

    first, second = asyncio.run(main())
    assert first is None and second is came and intake.frame is came
