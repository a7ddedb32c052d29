"""What became of the poses of the tracked body that were rejected since the last valid one,
sorted by what they say about the stream (pure):

- *disagreeing*: a pose that arrived in time (its capture within ``mocap_input.max_latency_s``
  of its arrival) but disagrees with the stream's history, its own arrival or the flight's
  prediction (:data:`DISAGREEING`);
- *stale*: a pose that arrived more than ``max_latency_s`` after its capture (``stamp_stale``):
  it says nothing of whether the stream agrees;
- *broken*: a pose that cannot be a pose (``non_finite``, ``non_unit_quaternion``).

A source counts them between the frames it accepts (:class:`Verdicts` on each
:class:`~gcs_hybrid.mocap.pipeline.PoseFrame`, and those since its newest frame); the flight adds
its own prediction gate's and names its mocap failsafe from them (a disagreement, stale frames or
none at all).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from gcs_hybrid.mocap.gate import HISTORY_REASONS

#: The reason of a pose that arrived too long after its capture.
STALE = "stamp_stale"
#: The reasons of poses that arrived in time and disagree: with the source's history or their
#: own arrival (the gate), with the capture order (the clock mapping), with the flight's
#: prediction (its estimator's gate).
DISAGREEING = frozenset(
    (*(r for r in HISTORY_REASONS if r != STALE), "capture_time_backwards", "prediction_mismatch"))


@dataclass(frozen=True)
class Verdicts:
    """Poses rejected since the last valid one: how many ``disagreeing`` and ``stale`` (see the
    module), how many by reason, and when the newest of them arrived (``last_arrival`` [s, the
    ground station's clock]; -inf: none)."""

    disagreeing: int = 0
    stale: int = 0
    reasons: dict[str, int] = field(default_factory=dict)
    last_arrival: float = -math.inf

    def add(self, reason: str, t_receive: float) -> Verdicts:
        """These and one more pose, rejected for ``reason``, arrived at ``t_receive`` [s]."""
        return self + Verdicts(int(reason in DISAGREEING), int(reason == STALE), {reason: 1},
                               t_receive)

    def __add__(self, later: Verdicts) -> Verdicts:
        reasons = dict(self.reasons)
        for reason, count in later.reasons.items():
            reasons[reason] = reasons.get(reason, 0) + count
        return Verdicts(self.disagreeing + later.disagreeing, self.stale + later.stale, reasons,
                        max(self.last_arrival, later.last_arrival))

    def text(self) -> str:
        """The counts by reason, most first ("position_jump 12, stamp_stale 3")."""
        return ", ".join(f"{r} {n}" for r, n in sorted(self.reasons.items(),
                                                         key=lambda kv: (-kv[1], kv[0])))
