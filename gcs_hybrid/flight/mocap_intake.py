"""The flight's mocap intake: frames queued from the source, taken in batches (all that wait, in
capture order), each fused into the Kalman filter unless it lies outside the filter's prediction
gate at its capture time (``prediction_mismatch``); the rejections logged as they are counted;
and what the failsafes judge the stream by (:class:`~gcs_hybrid.flight.mocap_health.MocapHealth`):
the age the loop's pose reached, and the poses rejected since the newest valid one, each counted
when it arrived (never when it was logged), from the takeoff on (:meth:`MocapIntake.watch`)."""

from __future__ import annotations

import asyncio
import collections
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
from gcs_hybrid.flight.mocap_health import MocapHealth
from gcs_hybrid.mocap.pipeline import PoseFrame
from gcs_hybrid.mocap.verdicts import Verdicts


class MocapIntake:
    """The filter ``kf`` and the newest fused ``frame`` (None before the first), fed from a
    queue; ``event(name, **fields)`` logs the rejections; ``clock()`` [s] is when a batch is
    taken."""

    def __init__(self, est: EstimatorConfig, event: Callable[..., None],
                 clock: Callable[[], float]) -> None:
        self.est, self._event, self._clock = est, event, clock
        self.kf: KalmanState | None = None
        self.frame: PoseFrame | None = None
        self.first_receive: float | None = None  #: receive time [s] of the first frame
        self.late = 0  #: frames that arrived while the loop was busy with an earlier one
        self.mismatches = 0  #: frames rejected by the prediction gate (prediction_mismatch)
        self._arrived_at = -math.inf  #: capture time [s] of the last frame taken, fused or not
        self._last_arrival = -math.inf  #: arrival [s] of the newest frame taken
        #: The poses rejected since the newest fused frame (the source's, the prediction's).
        self._since_valid = Verdicts()
        #: The pose's age [s] when the newest batch was taken (0: none since the watch began).
        self._age_at_take = 0.0
        self._logged: dict[str, int] = {}
        self._queue: collections.deque[PoseFrame] = collections.deque()
        self._ready = asyncio.Event()

    def put(self, frame: PoseFrame) -> None:
        self._queue.append(frame)
        self._ready.set()

    async def _arrival(self, timeout_s: float) -> None:
        """Wait until a frame waits in the queue, for at most ``timeout_s`` [s] (<= 0: no
        wait)."""
        if self._queue or timeout_s <= 0:
            return
        self._ready.clear()
        try:
            async with asyncio.timeout(timeout_s):  # no task per wait, unlike wait_for
                await self._ready.wait()
        except TimeoutError:
            pass

    async def first(self, timeout_s: float, url: str) -> PoseFrame:
        """Wait for a frame from the source at ``url`` (FlightError after ``timeout_s`` [s]),
        fuse it and all that wait."""
        await self._arrival(timeout_s)
        if not self._queue:
            raise FlightError(f"no mocap frames on {url} within {timeout_s:g} s")
        frame = self._queue[0]
        self.take_waiting()
        self.first_receive = frame.t_receive
        return frame

    def take_waiting(self) -> PoseFrame | None:
        """Take every frame waiting in the queue, oldest first (those after the first counted
        ``late``); the newest of them fused, or None. The loop's pose age just before is kept
        for the failsafes."""
        if not self._queue:
            return None
        if self.frame is not None:
            self._age_at_take = self._clock() - self.frame.t_capture
        self.late += len(self._queue) - 1
        fresh = None
        while self._queue:
            frame = self._queue.popleft()
            if self.take(frame):
                fresh = frame
        return fresh

    async def receive(self, timeout_s: float) -> PoseFrame | None:
        """Wait for a frame, at most ``timeout_s`` [s] (<= 0: no wait), then take all that
        wait (:meth:`take_waiting`): the newest fused, or None."""
        await self._arrival(timeout_s)
        return self.take_waiting()

    def take(self, frame: PoseFrame) -> bool:
        """Fuse ``frame`` (True), or reject it as ``prediction_mismatch`` (False) if it lies
        outside the filter's prediction gate at its capture time
        (:func:`gcs_hybrid.estimation.kalman.prediction_gate`). The first frame, and the first
        of a new anchoring of the source's gate, have no prediction to meet: they start the
        filter afresh."""
        unseen, self._arrived_at = frame.t_capture - self._arrived_at, frame.t_capture
        self._last_arrival = max(self._last_arrival, frame.t_receive)
        seen = self._since_valid + frame.rejected_before
        if self.kf is None or self.frame is None or frame.anchor != self.frame.anchor:
            self.kf = kf_init(frame.t_capture, frame.position, self.est)
        else:
            predicted = kf_predict(self.kf, frame.t_capture, self.est)
            error, bound = prediction_gate(self.kf, frame.t_capture, frame.position, unseen,
                                           self.est, predicted)
            if error > bound:
                self.mismatches += 1
                self._since_valid = seen.add("prediction_mismatch", frame.t_receive)
                return False
            self.kf = kf_fuse(predicted, frame.position, self.est)
        self.frame, self._since_valid = frame, Verdicts()
        return True

    def watch(self) -> None:
        """Take every frame waiting, then judge the stream from now on (the takeoff): what was
        rejected before, and the pose's age while nothing was flown, is not the flight's."""
        self.take_waiting()
        self._since_valid, self._age_at_take = Verdicts(), 0.0

    def health(self, now: float, pending: Verdicts, loop_gap_s: float) -> MocapHealth:
        """The stream at clock time ``now`` [s]: ``pending``, the poses the source rejected
        since the newest frame it accepted; ``loop_gap_s`` [s] since the loop's last check."""
        seen = self._since_valid + pending
        age = (math.inf if self.frame is None
               else max(now - self.frame.t_capture, self._age_at_take))
        return MocapHealth(age, seen, now - max(self._last_arrival, seen.last_arrival),
                           loop_gap_s)

    def rejected(self, source: Mapping[str, int]) -> dict[str, int]:
        """Frames rejected, by reason: the source's (``source``) and the prediction gate's."""
        rejected = dict(source)
        if self.mismatches:
            rejected["prediction_mismatch"] = self.mismatches
        return rejected

    def log_rejections(self, source: Mapping[str, Any]) -> None:
        """Log the rejections counted since the last call."""
        for reason, count in self.rejected(source).items():
            seen = self._logged.get(reason, 0)
            if count > seen:
                self._event("rejected", source="mocap", reason=reason, count=count - seen)
                self._logged[reason] = count
