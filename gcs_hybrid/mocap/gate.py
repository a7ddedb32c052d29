"""Pose sanity gate for motion-capture frames (pure: every time is an argument).

:func:`gate` takes the gate's state and one candidate frame and returns the new state and either
the accepted frame (quaternion normalised) or the reason it was rejected:

- ``non_finite``: a NaN or infinite position, quaternion or time.
- ``non_unit_quaternion``: | |q| - 1 | > ``quaternion_tolerance`` (the message must carry a unit
  quaternion; small rounding is normalised away, anything larger means a broken sender).
- ``stamp_future`` / ``stamp_stale``: the stamp does not fit the receive time. With a clock
  mapping (``Candidate.t_capture`` given): the capture time is after the receive time by more
  than ``stamp_tolerance_s``, or before it by more than ``max_latency_s``. Without one (the
  source's fallback before TIMESYNC): ``stamp - t_receive`` differs from the anchor frame's by
  more than ``max_latency_s + stamp_tolerance_s``.
- ``repeated_timestamp`` / ``backwards_timestamp``: the capture stamp equals / precedes the last
  accepted one.
- ``position_jump``: the frame moved more than ``noise_floor_m + max_speed_m_s * dt`` from the
  last accepted frame, dt the smaller of the stamp gap and the receive-time gap plus
  ``stamp_tolerance_s``: a stamp forged far ahead buys no larger jump.

The stamp checks live here, not in the sources, because the gate is where both times meet; the
sources only map the stamp to the ground station's clock (see :class:`Candidate`).

Stamps are the source's own capture times [s] (the vehicle's clock for MAVLink time stamps,
the ground station's otherwise), so a change of the clock mapping does not disturb the order and
speed checks. If no frame was accepted for ``reanchor_after_s`` of receive time, the history is
dropped and the next well-formed frame is accepted (counted in :attr:`GateState.reanchors`): a
restarted source whose clock went back, or a body really moved while unseen, does not lock the
gate for good.

What a forged frame (a well-formed pose from whoever can reach the port as the source) can still
pass: the first frame after the start or a re-anchor, if no clock mapping is known, cannot be
judged against anything; a far-future stamp on it can hold the gate (``backwards_timestamp``
for the genuine frames) until the next re-anchor, ``reanchor_after_s`` later. Later forged frames
pass only with a stamp within ``stamp_tolerance_s`` ahead of their receive time (with a mapping)
and a position within the allowed jump of the last accepted frame; the flight's prediction gate
(:func:`gcs_hybrid.estimation.kalman.innovation`) bounds those.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Rejection reasons that judge a well-formed pose against its receive time or the accepted
#: history (a stream that disagrees, as opposed to one that is broken).
HISTORY_REASONS = ("stamp_future", "stamp_stale", "repeated_timestamp", "backwards_timestamp",
                   "position_jump")
#: Rejection reasons :func:`gate` can return.
GATE_REASONS = ("non_finite", "non_unit_quaternion", *HISTORY_REASONS)


@dataclass(frozen=True)
class GateParams:
    """Thresholds of the gate."""

    #: Fastest credible motion between two accepted frames [m/s].
    max_speed_m_s: float
    #: Displacement always allowed, whatever dt [m] (mocap noise, marker swaps).
    noise_floor_m: float = 0.05
    #: Largest accepted | |q| - 1 | before normalisation.
    quaternion_tolerance: float = 1e-3
    #: Receive-time gap [s] without an accepted frame after which the gate re-anchors.
    reanchor_after_s: float = 0.5
    #: Oldest credible capture, before its receive time [s].
    max_latency_s: float = 0.25
    #: Slack [s] of the clock mapping and of the receive times (event-loop jitter).
    stamp_tolerance_s: float = 0.02


@dataclass(frozen=True, eq=False)
class Candidate:
    """One frame as it arrived, already in NED/FRD.

    ``stamp``: capture time on the source's clock [s]; ``t_receive``: the ground station's
    receive time [s]; ``position`` (3,) NED [m]; ``quaternion`` (4,) [w, x, y, z], FRD -> NED;
    ``t_capture``: the stamp mapped to the ground station's clock [s] when a clock mapping is
    known, else None (then only the stamp's agreement with the anchor frame is checked).
    """

    stamp: float
    t_receive: float
    position: np.ndarray
    quaternion: np.ndarray
    t_capture: float | None = None


@dataclass(frozen=True, eq=False)
class GateState:
    """The last accepted frame (None before the first), ``stamp - t_receive`` of the first frame
    since the (re-)anchoring [s], and the number of re-anchorings."""

    last_stamp: float | None = None
    last_receive: float | None = None
    last_position: np.ndarray | None = None
    anchor_offset: float | None = None
    reanchors: int = 0


def _norm(v: np.ndarray) -> float:
    """|v| of a float vector: what ``np.linalg.norm`` computes (sqrt(v . v)), without its
    argument handling."""
    return math.sqrt(v.dot(v))


def _stamp_reason(params: GateParams, state: GateState, frame: Candidate) -> str | None:
    """``stamp_future`` / ``stamp_stale`` if the stamp does not fit the receive time."""
    if frame.t_capture is not None:
        if frame.t_capture - frame.t_receive > params.stamp_tolerance_s:
            return "stamp_future"
        if frame.t_receive - frame.t_capture > params.max_latency_s:
            return "stamp_stale"
    elif state.anchor_offset is not None:
        drift = (frame.stamp - frame.t_receive) - state.anchor_offset
        if drift > params.max_latency_s + params.stamp_tolerance_s:
            return "stamp_future"
        if drift < -(params.max_latency_s + params.stamp_tolerance_s):
            return "stamp_stale"
    return None


def gate(params: GateParams, state: GateState,
         frame: Candidate) -> tuple[GateState, Candidate | None, str | None]:
    """Check ``frame`` against ``state``: ``(new_state, accepted_frame, None)`` with the
    quaternion normalised, or ``(state, None, reason)`` with a reason of :data:`GATE_REASONS`."""
    p = np.asarray(frame.position, dtype=float)
    q = np.asarray(frame.quaternion, dtype=float)
    if p.shape != (3,) or q.shape != (4,) or not all(map(math.isfinite, (
            *p.tolist(), *q.tolist(), frame.stamp, frame.t_receive,
            0.0 if frame.t_capture is None else frame.t_capture))):
        return state, None, "non_finite"
    norm = _norm(q)
    if abs(norm - 1.0) > params.quaternion_tolerance:
        return state, None, "non_unit_quaternion"
    if state.last_receive is not None and (
            frame.t_receive - state.last_receive > params.reanchor_after_s):
        state = GateState(reanchors=state.reanchors + 1)
    reason = _stamp_reason(params, state, frame)
    if reason is not None:
        return state, None, reason
    if state.last_stamp is not None and state.last_position is not None:
        dt = frame.stamp - state.last_stamp
        if dt == 0.0:
            return state, None, "repeated_timestamp"
        if dt < 0.0:
            return state, None, "backwards_timestamp"
        dt = min(dt, frame.t_receive - state.last_receive + params.stamp_tolerance_s)
        step = _norm(p - state.last_position)
        if step > params.noise_floor_m + params.max_speed_m_s * max(dt, 0.0):
            return state, None, "position_jump"
    offset = (frame.stamp - frame.t_receive if state.anchor_offset is None
              else state.anchor_offset)
    accepted = Candidate(frame.stamp, frame.t_receive, p, q / norm, frame.t_capture)
    new_state = GateState(frame.stamp, frame.t_receive, p, offset, state.reanchors)
    return new_state, accepted, None
