"""Pose sanity gate for motion-capture frames (pure: every time is an argument).

:func:`gate` takes the gate's state and one candidate frame and returns the new state and either
the accepted frame (quaternion normalised) or the reason it was rejected:

- ``non_finite``: a NaN or infinite position, quaternion or time.
- ``non_unit_quaternion``: | |q| - 1 | > ``quaternion_tolerance`` (the message must carry a unit
  quaternion; small rounding is normalised away, anything larger means a broken sender).
- ``repeated_timestamp`` / ``backwards_timestamp``: the capture stamp equals / precedes the last
  accepted one.
- ``position_jump``: the frame moved more than ``noise_floor_m + max_speed_m_s * dt`` from the
  last accepted frame, dt the difference of the capture stamps.

Stamps are the source's own capture times [s] (the vehicle's clock for MAVLink time stamps,
the ground station's otherwise), so a change of the clock mapping does not disturb the checks.
If no frame was accepted for ``reanchor_after_s`` of receive time, the history is dropped and the
next well-formed frame is accepted (counted in :attr:`GateState.reanchors`): a restarted source
whose clock went back, or a body really moved while unseen, does not lock the gate for good.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

#: Rejection reasons :func:`gate` can return.
GATE_REASONS = ("non_finite", "non_unit_quaternion", "repeated_timestamp", "backwards_timestamp",
                "position_jump")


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


@dataclass(frozen=True, eq=False)
class Candidate:
    """One frame as it arrived, already in NED/FRD.

    ``stamp``: capture time on the source's clock [s]; ``t_receive``: the ground station's
    receive time [s]; ``position`` (3,) NED [m]; ``quaternion`` (4,) [w, x, y, z], FRD -> NED.
    """

    stamp: float
    t_receive: float
    position: np.ndarray
    quaternion: np.ndarray


@dataclass(frozen=True, eq=False)
class GateState:
    """The last accepted frame (None before the first) and the number of re-anchorings."""

    last_stamp: float | None = None
    last_receive: float | None = None
    last_position: np.ndarray | None = None
    reanchors: int = 0


def gate(params: GateParams, state: GateState,
         frame: Candidate) -> tuple[GateState, Candidate | None, str | None]:
    """Check ``frame`` against ``state``: ``(new_state, accepted_frame, None)`` with the
    quaternion normalised, or ``(state, None, reason)`` with a reason of :data:`GATE_REASONS`."""
    p = np.asarray(frame.position, dtype=float)
    q = np.asarray(frame.quaternion, dtype=float)
    if (p.shape != (3,) or q.shape != (4,) or not np.all(np.isfinite(p))
            or not np.all(np.isfinite(q)) or not math.isfinite(frame.stamp)
            or not math.isfinite(frame.t_receive)):
        return state, None, "non_finite"
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > params.quaternion_tolerance:
        return state, None, "non_unit_quaternion"
    if state.last_receive is not None and (
            frame.t_receive - state.last_receive > params.reanchor_after_s):
        state = GateState(reanchors=state.reanchors + 1)
    if state.last_stamp is not None and state.last_position is not None:
        dt = frame.stamp - state.last_stamp
        if dt == 0.0:
            return state, None, "repeated_timestamp"
        if dt < 0.0:
            return state, None, "backwards_timestamp"
        step = float(np.linalg.norm(p - state.last_position))
        if step > params.noise_floor_m + params.max_speed_m_s * dt:
            return state, None, "position_jump"
    accepted = replace(frame, position=p, quaternion=q / norm)
    new_state = GateState(frame.stamp, frame.t_receive, p, state.reanchors)
    return new_state, accepted, None
