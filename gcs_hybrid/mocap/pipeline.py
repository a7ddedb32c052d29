"""What every mocap source shares: the accepted frame (:class:`PoseFrame`), the counters
(:class:`MocapStats`) and the path of each pose, from the source's convention to NED/FRD
(:mod:`gcs_hybrid.mocap.frames`) through the sanity gate (:mod:`gcs_hybrid.mocap.gate`), with
explicit times (:class:`PosePipeline`). Times are on the ground station's clock [s]."""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field

import numpy as np

from gcs_hybrid.config import MocapInputConfig
from gcs_hybrid.mocap.frames import frame_conversion
from gcs_hybrid.mocap.gate import Candidate, GateParams, GateState, gate
from gcs_hybrid.mocap.verdicts import Verdicts
from gcs_hybrid.rotations import quat_to_matrix

#: Window of the rate estimate [s].
RATE_WINDOW_S = 1.0


@dataclass(frozen=True, eq=False)
class PoseFrame:
    """One accepted mocap pose.

    ``t_capture``: when the pose was captured, ``t_receive``: when it arrived at the ground
    station (the kernel's stamp where there is one: not when it was read), both on the ground
    station's clock [s]. ``position`` (3,) NED [m]; ``rotation`` (3, 3)
    body FRD -> NED; ``quaternion`` (4,) [w, x, y, z] of ``rotation`` (unit). ``anchor``: the
    gate's anchoring it was accepted under (0 from the start, +1 per re-anchoring): frames of
    different anchors do not continue each other. ``stamp``: the capture time on the source's
    own clock [s] (the gate's, see :class:`~gcs_hybrid.mocap.gate.Candidate`), untouched by the
    clock mapping's steps; None where no source gave one. ``rejected_before``: the poses the
    source rejected since the frame it accepted before this one.
    """

    t_capture: float
    t_receive: float
    position: np.ndarray
    rotation: np.ndarray
    quaternion: np.ndarray
    anchor: int = 0
    stamp: float | None = None
    rejected_before: Verdicts = field(default_factory=Verdicts)


@dataclass(frozen=True)
class MocapStats:
    """What a source has seen.

    ``received``: input items (each decoded message or undecodable chunk, each library frame);
    ``accepted`` + sum(``rejected``) == ``received``; ``rejected`` by reason: the gate's
    (``pose_filter.GATE_REASONS``), ``capture_time_backwards``, and the source's own (MAVLink:
    ``other_source`` (a datagram from an address not in ``source_hosts``, not decoded),
    ``other_system`` (a message from another system id), ``bad_crc``, ``bad_length``,
    ``bad_bytes``, ``unknown_message``, ``truncated``, ``other_message``, ``odometry_frame``,
    ``odometry_failed``, ``backlog`` (a datagram dropped undecoded, the oldest of a backlog
    deeper than a wake-up takes: the ground station was behind); motioncapture:
    ``rigid_body_missing``). ``time_fallbacks``: accepted frames whose capture time was taken as
    receive - latency because the vehicle-clock mapping was not available.
    ``dropped``: accepted frames discarded unread (consumer too slow). ``timeouts``: waits for a
    frame that exceeded ``timeout_s`` (motioncapture). ``reanchors``: gate re-anchorings.
    ``rate_hz``: accepted frames that arrived over the last second. ``since_accepted``: the
    poses rejected since the newest accepted frame (:mod:`gcs_hybrid.mocap.verdicts`).
    """

    received: int = 0
    accepted: int = 0
    rejected: dict[str, int] = field(default_factory=dict)
    time_fallbacks: int = 0
    dropped: int = 0
    timeouts: int = 0
    reanchors: int = 0
    rate_hz: float = 0.0
    since_accepted: Verdicts = field(default_factory=Verdicts)


class PosePipeline:
    """Conversion to NED/FRD, the gate and the counters, for one source (explicit times)."""

    def __init__(self, cfg: MocapInputConfig) -> None:
        self.conversion = frame_conversion(cfg.frame)
        self.params = GateParams(max_speed_m_s=cfg.max_speed_m_s, reanchor_after_s=cfg.timeout_s,
                                 max_latency_s=cfg.max_latency_s,
                                 stamp_tolerance_s=cfg.stamp_tolerance_s)
        self.state = GateState()
        self.received = 0
        self.accepted = 0
        self.rejected: dict[str, int] = {}
        self.time_fallbacks = 0
        self.dropped = 0
        self.timeouts = 0
        self._accepted_at: collections.deque[float] = collections.deque()
        self._last_capture: float | None = None
        self._since_accepted = Verdicts()

    def reject(self, reason: str, count: int = 1) -> None:
        """Count ``count`` input items rejected for ``reason``."""
        self.received += count
        self.rejected[reason] = self.rejected.get(reason, 0) + count

    def _reject_pose(self, reason: str, t_receive: float) -> None:
        """Count a pose of the body rejected for ``reason``, arrived at ``t_receive`` [s]."""
        self.reject(reason)
        self._since_accepted = self._since_accepted.add(reason, t_receive)

    def process(self, stamp: float, t_capture: float, t_receive: float, position: np.ndarray,
                quaternion: np.ndarray, time_fallback: bool = False) -> PoseFrame | None:
        """Convert and gate one pose in the source's convention; the frame if accepted.

        ``stamp``: capture time on the source's clock [s] (for the gate); ``t_capture``,
        ``t_receive``: on the ground station's clock [s]; ``time_fallback``: ``t_capture`` is
        receive - latency because the clock mapping was missing (counted if accepted; the gate
        then checks the stamp against the anchor frame only). Yielded capture times increase
        strictly within an anchoring: a frame whose ``t_capture`` is not after the last
        accepted one (the clock mapping appeared or stepped back) is ``capture_time_backwards``;
        a re-anchoring of the gate forgets the last capture time.
        """
        with np.errstate(invalid="ignore", over="ignore"):  # garbage in: the gate rejects it
            candidate = Candidate(stamp, t_receive, self.conversion.position(position),
                                  self.conversion.attitude(quaternion),
                                  None if time_fallback else t_capture)
        if not math.isfinite(t_capture):
            self._reject_pose("non_finite", t_receive)
            return None
        reanchors = self.state.reanchors
        self.state, ok, reason = gate(self.params, self.state, candidate)
        if self.state.reanchors != reanchors:
            self._last_capture = None
        if ok is None:
            self._reject_pose(str(reason), t_receive)
            return None
        if self._last_capture is not None and t_capture <= self._last_capture:
            # a sane pose: the gate keeps it as reference
            self._reject_pose("capture_time_backwards", t_receive)
            return None
        self.received += 1
        self.accepted += 1
        self.time_fallbacks += time_fallback
        self._accepted_at.append(t_receive)
        self._last_capture = t_capture
        before, self._since_accepted = self._since_accepted, Verdicts()
        return PoseFrame(t_capture, t_receive, ok.position, quat_to_matrix(ok.quaternion),
                         ok.quaternion, self.state.reanchors, ok.stamp, before)

    def stats(self, now: float) -> MocapStats:
        """A snapshot at ground-station time ``now`` [s]."""
        while self._accepted_at and self._accepted_at[0] <= now - RATE_WINDOW_S:
            self._accepted_at.popleft()
        return MocapStats(self.received, self.accepted, dict(sorted(self.rejected.items())),
                          self.time_fallbacks, self.dropped, self.timeouts, self.state.reanchors,
                          len(self._accepted_at) / RATE_WINDOW_S, self._since_accepted)
