"""A frozen tracker (pure): the motion capture goes on sending a pose that no longer follows the
body, its stamps advancing. Every check on a frame alone passes such a stream (stamps in order,
no jump, close to the prediction at first), so the filter fuses it and the controller chases
its reference from a vehicle it believes stuck. Two signs of it, each a mocap fault:

- ``repeated``: the same pose, bit for bit (position and quaternion), over ``hold_s`` of
  capture time: a live tracker's noise changes every frame.
- ``still``: over ``hold_s`` of capture time the pose moved less than ``still_m`` while the
  vehicle's motion predicted from the older pose, its filtered velocity and the commands sent
  (``predict``: the estimator's prediction, :func:`gcs_hybrid.estimation.prediction.predict`)
  moved it more than ``move_m``. A predicted descent is left out (its vertical part taken as
  zero): something below may stop a vehicle that the model sees falling.

Within ``floor_band_m`` of the floor (``floor_z_m``) a body at rest repeats its pose in a
noise-free (simulated) tracker, so a repeated pose is not judged there; and the vehicle is
taken at rest there (the filtered velocity of one that has just hit the floor still says it
moves): only a climb the commands predict from rest makes a still pose there a fault (a tracker
frozen at the takeoff).

:class:`FrozenWatch` takes the frames fused, one at a time, and names the sign that holds.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: A pose is still if it moved less than this many standard deviations of one frame's noise
#: per axis, taken over the three axes (times sqrt(3)): the difference of two frames has
#: sqrt(2) times one frame's deviation, so 6 is 4.2 of the difference's, per axis.
STILL_SIGMAS = 6.0
#: Capture time [s] over which a frozen pose is judged: the failsafe fires within 0.2 s of the
#: freeze with the mocap's latency (20 ms in the SITL) and a control period on top.
HOLD_S = 0.1
#: The least predicted motion over HOLD_S that a still pose is a fault against [m] (0.3 m/s on
#: average: a prediction error that large over 0.1 s is 6 m/s^2 of unmodelled acceleration).
MOVE_M = 0.03
#: Slack [s] on the capture times' differences (on a grid of the frame period, in floats: ten
#: 100 Hz frames span 0.1 s within it).
_GRID_S = 1e-9
#: Height band above the floor [m] in which a repeated pose is a body at rest (the touchdown's,
#: gcs_hybrid.flight.touchdown.LANDED_Z_M).
FLOOR_BAND_M = 0.05


@dataclass(frozen=True)
class FrozenParams:
    """The thresholds: ``hold_s`` [s of capture time], ``still_m`` and ``move_m`` [m], the floor's
    NED ``floor_z_m`` [m] and the band above it ``floor_band_m`` [m] (see the module)."""

    hold_s: float
    still_m: float
    move_m: float
    floor_z_m: float
    floor_band_m: float


@dataclass(frozen=True, eq=False)
class Sample:
    """A fused frame: capture time [s], position [m, NED], quaternion [w, x, y, z], rotation
    (body FRD -> NED) and the filter's velocity [m/s, NED] there."""

    t: float
    position: np.ndarray
    quaternion: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray


#: predict(sample, t) -> the position [m, NED] at capture time t [s] predicted from ``sample``.
Predict = Callable[[Sample, float], np.ndarray]


class FrozenWatch:
    """The fused frames of the last ``hold_s`` and the start of the present run of one pose."""

    def __init__(self, params: FrozenParams) -> None:
        self.params = params
        self._window: deque[Sample] = deque()
        self._same_since: Sample | None = None

    def see(self, sample: Sample, predict: Predict) -> str | None:
        """Take the newest fused frame: the reason the stream is frozen (one line), or None."""
        p = self.params
        same = self._same_since
        if (same is None or not np.array_equal(same.position, sample.position)
                or not np.array_equal(same.quaternion, sample.quaternion)):
            self._same_since = same = sample
        self._window.append(sample)
        hold = p.hold_s - _GRID_S
        while len(self._window) > 2 and sample.t - self._window[1].t >= hold:
            self._window.popleft()
        on_floor = abs(float(sample.position[2]) - p.floor_z_m) <= p.floor_band_m
        if sample.t - same.t >= hold and not on_floor:
            return (f"the same pose {np.round(sample.position, 3)} m repeated for "
                    f"{sample.t - same.t:.2f} s of capture time")
        start = self._window[0]
        if on_floor:
            start = Sample(start.t, start.position, start.quaternion, start.rotation,
                           np.zeros(3))
        if sample.t - start.t < hold:
            return None
        moved = float(np.linalg.norm(sample.position - start.position))
        if moved >= p.still_m:
            return None
        ahead = predict(start, sample.t) - start.position
        ahead[2] = min(float(ahead[2]), 0.0)  # NED: a descent is positive z
        expected = float(np.linalg.norm(ahead))
        if expected <= p.move_m:
            return None
        return (f"the pose moved {1e3 * moved:.1f} mm in {sample.t - start.t:.2f} s while the "
                f"commands sent moved it {1e2 * expected:.1f} cm")


def frozen_params(noise_m: float, floor_z_m: float) -> FrozenParams:
    """The thresholds for a tracker of position noise ``noise_m`` [m, one sigma per axis] over
    a floor at NED ``floor_z_m`` [m]: :data:`HOLD_S`, still within :data:`STILL_SIGMAS` of that
    noise, :data:`MOVE_M`, :data:`FLOOR_BAND_M`."""
    return FrozenParams(HOLD_S, STILL_SIGMAS * math.sqrt(3.0) * noise_m, MOVE_M, floor_z_m,
                        FLOOR_BAND_M)
