"""What the flight knows of its mocap stream when it checks its failsafes, and the mocap failsafe
that it calls for, named by what was measured (pure).

The pose is lost when the newest valid frame is older than ``flight.mocap_timeout_s``: by its
capture time, now or at the moment the flight last took frames (the ground station's own stall
counts: the loop had no newer pose while it did not run, even if fresh frames were waiting for it
when it woke). Then the failsafe is

- ``mocap_disagreement`` when at least :data:`DISAGREEING_FRAMES` frames that arrived in time,
  since the newest valid one, were rejected as disagreeing (with the source's history, their
  arrival, the prediction: :data:`gcs_hybrid.mocap.verdicts.DISAGREEING`);
- ``mocap_timeout`` otherwise, its text saying what was seen instead: the ground station stalled
  (its loop did not run: the frames waited unread), frames that arrived stale (too long after
  their capture), frames that were no poses (not finite, no unit quaternion), or none arrived.
"""

from __future__ import annotations

from dataclasses import dataclass

from gcs_hybrid.mocap.verdicts import Verdicts

#: In-time frames rejected as disagreeing since the newest valid one that make a lost pose a
#: disagreement (fewer: a glitch among frames that were stale or did not come).
DISAGREEING_FRAMES = 5
#: A gap between two of the loop's checks longer than this [s] is a stall of the ground station
#: (the loop checks at least once a control period, 20 ms at 50 Hz).
STALL_S = 0.1


@dataclass(frozen=True)
class MocapHealth:
    """At one check: ``pose_age_s``, how old the loop's pose has got (now minus the newest valid
    frame's capture time, or that age when the newest frames were taken if it was larger; inf:
    no frame yet) [s]; ``since_valid``, the poses rejected since the newest valid frame;
    ``arrival_age_s``, now minus the newest pose's arrival, valid or not [s] (inf: none);
    ``loop_gap_s``, the time since the loop's previous check [s]."""

    pose_age_s: float
    since_valid: Verdicts
    arrival_age_s: float
    loop_gap_s: float = 0.0

    def lost(self, limit_s: float) -> tuple[str, str] | None:
        """(kind, one-line reason) of the failsafe if the pose is lost after ``limit_s`` [s]
        (``flight.mocap_timeout_s``), else None."""
        if self.pose_age_s <= limit_s:
            return None
        lost = f"no valid mocap frame for {self.pose_age_s:.2f} s"
        seen = self.since_valid
        if seen.disagreeing >= DISAGREEING_FRAMES:
            return "mocap_disagreement", (f"{lost}: {seen.disagreeing} frames that arrived in "
                                          f"time disagreed ({seen.text()})")
        causes = []
        if self.loop_gap_s > STALL_S:
            causes.append(f"the ground station stalled for {self.loop_gap_s:.2f} s (its frames "
                          f"waited unread)")
        if seen.stale:
            causes.append(f"{seen.stale} arrived stale (captured more than "
                          f"mocap_input.max_latency_s before they arrived)")
        if seen.disagreeing:
            causes.append(f"{seen.disagreeing} arrived in time and disagreed")
        if broken := sum(seen.reasons.values()) - seen.stale - seen.disagreeing:
            causes.append(f"{broken} were no poses ({seen.text()})")
        if not causes or self.arrival_age_s > limit_s:
            causes.append(f"none arrived for {self.arrival_age_s:.2f} s")
        return "mocap_timeout", f"{lost}: {'; '.join(causes)}"
