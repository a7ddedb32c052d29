"""The emulated mocap as a stream: capture on the mocap grid, hold each frame for its latency,
and encode it as MAVLink ATT_POS_MOCAP.

ATT_POS_MOCAP.time_usec is the true capture time on the vehicle clock [us] (the clock of
ATTITUDE.time_boot_ms and TIMESYNC), not the send time; q is (w, x, y, z), x/y/z [m].
Output frames (``mocap.output_frame``): ``ned`` (world NED, body FRD) or ``zup`` as a Vicon or
OptiTrack gives, the NED pose turned by pi about north: world x north, y west, z up; body x
forward, y left, z up. p_zup = T p, R_zup = T R T with T = diag(1, -1, -1), so
q_zup = (w, x, -y, -z).

Pure: times are arguments. Captures between two physics steps use the state at the later step,
moved back to the capture time to first order (p - v dt, R exp(-S(w) dt), dt < one step).
"""

from __future__ import annotations

import collections
import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import MocapConfig
from gcs_hybrid.rotations import quat_from_axis_angle, quat_to_matrix
from gcs_hybrid.sim.dynamics import PlantState
from gcs_hybrid.sim.mocap import MocapEmulator, MocapFrame

#: Grid times closer than this fraction of a mocap period to a step count as on it.
_GRID_TOL = 1e-9
_T = np.diag([1.0, -1.0, -1.0])
#: ATT_POS_MOCAP.covariance: first element NaN means unknown.
_NO_COVARIANCE = [math.nan] + [0.0] * 20


def to_output_frame(frame: MocapFrame, output_frame: str) -> tuple[np.ndarray, np.ndarray]:
    """(position [m], unit quaternion (w, x, y, z)) of a frame in the output frame."""
    q = frame.quaternion
    if output_frame == "ned":
        return frame.position, q
    if output_frame == "zup":
        return _T @ frame.position, np.array((q[0], q[1], -q[2], -q[3]))
    raise ValueError(f"mocap.output_frame: expected 'ned' or 'zup', got {output_frame!r}")


def att_pos_mocap(frame: MocapFrame, output_frame: str) -> mavlink.MAVLink_att_pos_mocap_message:
    """The ATT_POS_MOCAP message of a frame (time_usec: its capture time)."""
    p, q = to_output_frame(frame, output_frame)
    return mavlink.MAVLink_att_pos_mocap_message(
        time_usec=round(frame.t_capture * 1e6), q=[float(v) for v in q], x=float(p[0]),
        y=float(p[1]), z=float(p[2]), covariance=_NO_COVARIANCE)


class MocapStream:
    """Captures on the grid k / rate_hz as physics steps pass, releasing each frame at its
    t_available."""

    def __init__(self, cfg: MocapConfig, t0: float = 0.0) -> None:
        self.cfg = cfg
        self.emulator = MocapEmulator(cfg)
        self._t = float(t0)
        self._pending: collections.deque[MocapFrame] = collections.deque()

    def on_step(self, state: PlantState) -> None:
        """Capture every grid time in (previous step, state.t] from the state at ``state.t``."""
        rate = self.cfg.rate_hz
        k0 = math.floor(self._t * rate + _GRID_TOL) + 1
        k1 = math.floor(state.t * rate + _GRID_TOL)
        self._t = state.t
        if k1 < k0:
            return  # no capture in this step (most physics steps)
        r = state.R
        for tc in (np.arange(k0, k1 + 1) / rate).tolist():
            dt = state.t - tc
            r_c = r @ quat_to_matrix(quat_from_axis_angle(-state.w * dt)) if dt > 0 else r
            frame = self.emulator.capture(tc, state.p - state.v * dt, r_c)
            if frame is not None:
                self._pending.append(frame)

    def due(self, t: float) -> list[MocapFrame]:
        """Frames whose t_available is <= ``t``, oldest first."""
        out = []
        while self._pending and self._pending[0].t_available <= t:
            out.append(self._pending.popleft())
        return out
