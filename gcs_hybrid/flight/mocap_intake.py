"""The flight's mocap intake: frames queued from the source, each fused into the Kalman filter
unless it lies outside the filter's prediction gate (``prediction_mismatch``); rejections logged
as they are counted, and the time a disagreeing frame was last seen (for the failsafes)."""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable, Mapping
from typing import Any

from gcs_hybrid.config import EstimatorConfig
from gcs_hybrid.errors import FlightError
from gcs_hybrid.estimation.kalman import (
    KalmanState,
    kf_fuse,
    kf_init,
    kf_predict,
    prediction_gate,
)
from gcs_hybrid.mocap.gate import HISTORY_REASONS
from gcs_hybrid.mocap.pipeline import PoseFrame

#: Rejections of frames that arrived but disagreed (with their receive time, the source's
#: history, or the prediction); all frames rejected so for mocap_timeout_s: mocap_disagreement.
DISAGREEMENT = frozenset((*HISTORY_REASONS, "capture_time_backwards", "prediction_mismatch"))


class MocapIntake:
    """The filter ``kf`` and the newest fused ``frame`` (None before the first), fed from a
    queue; ``event(name, **fields)`` logs the rejections."""

    def __init__(self, est: EstimatorConfig, event: Callable[..., None]) -> None:
        self.est, self._event = est, event
        self.kf: KalmanState | None = None
        self.frame: PoseFrame | None = None
        self.first_receive: float | None = None  #: receive time [s] of the first frame
        self.late = 0  #: frames that arrived while the loop was busy with an earlier one
        self.mismatches = 0  #: frames rejected by the prediction gate (prediction_mismatch)
        self.disagreed_at = -math.inf  #: clock time [s] a disagreeing frame was last seen
        self._arrived_at = -math.inf  #: capture time [s] of the last frame taken, fused or not
        self._logged: dict[str, int] = {}
        self._queue: asyncio.Queue[PoseFrame] = asyncio.Queue()

    def put(self, frame: PoseFrame) -> None:
        self._queue.put_nowait(frame)

    async def first(self, timeout_s: float, url: str) -> PoseFrame:
        """Wait for a frame from the source at ``url`` (FlightError after ``timeout_s`` [s]),
        fuse it and all that wait."""
        try:
            frame = await asyncio.wait_for(self._queue.get(), timeout_s)
        except TimeoutError:
            raise FlightError(f"no mocap frames on {url} within {timeout_s:g} s") from None
        self.take(frame)
        self.first_receive = frame.t_receive
        self.take_waiting()
        return frame

    def take_waiting(self) -> None:
        """Fuse every frame waiting in the queue, oldest first (before the flight loop runs)."""
        while not self._queue.empty():
            self.take(self._queue.get_nowait())

    async def receive(self, timeout_s: float) -> PoseFrame | None:
        """The next frame within ``timeout_s`` (those that arrived meanwhile fused first, in
        order, and counted ``late``), if it was fused; None without one."""
        try:
            async with asyncio.timeout(timeout_s):  # no task per wait, unlike wait_for
                frame = await self._queue.get()
        except TimeoutError:
            return None
        if not self._queue.empty():
            self.late += self._queue.qsize()
            while not self._queue.empty():
                self.take(frame)
                frame = self._queue.get_nowait()
        return frame if self.take(frame) else None

    def take(self, frame: PoseFrame) -> bool:
        """Fuse ``frame`` (True), or reject it as ``prediction_mismatch`` (False) if it lies
        outside the filter's prediction gate at its capture time
        (:func:`gcs_hybrid.estimation.kalman.prediction_gate`). The first frame, and the first
        of a new anchoring of the source's gate, have no prediction to meet: they start the
        filter afresh."""
        unseen, self._arrived_at = frame.t_capture - self._arrived_at, frame.t_capture
        if self.kf is None or self.frame is None or frame.anchor != self.frame.anchor:
            self.kf = kf_init(frame.t_capture, frame.position, self.est)
        else:
            predicted = kf_predict(self.kf, frame.t_capture, self.est)
            error, bound = prediction_gate(self.kf, frame.t_capture, frame.position, unseen,
                                           self.est, predicted)
            if error > bound:
                self.mismatches += 1
                return False
            self.kf = kf_fuse(predicted, frame.position, self.est)
        self.frame = frame
        return True

    def rejected(self, source: Mapping[str, int]) -> dict[str, int]:
        """Frames rejected, by reason: the source's (``source``) and the prediction gate's."""
        rejected = dict(source)
        if self.mismatches:
            rejected["prediction_mismatch"] = self.mismatches
        return rejected

    def log_rejections(self, now: float, source: Mapping[str, Any]) -> None:
        """Log the rejections counted since the last call; a disagreeing one marks ``now``."""
        for reason, count in self.rejected(source).items():
            seen = self._logged.get(reason, 0)
            if count > seen:
                self._event("rejected", source="mocap", reason=reason, count=count - seen)
                self._logged[reason] = count
                if reason in DISAGREEMENT:
                    self.disagreed_at = now
