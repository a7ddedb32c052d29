"""The emulated mocap as a stream: capture on the mocap grid, hold each frame for its latency,
and encode it as MAVLink ATT_POS_MOCAP.

ATT_POS_MOCAP.time_usec is the true capture time on the vehicle clock [us] (the clock of
ATTITUDE.time_boot_ms and TIMESYNC), not the send time; q is (w, x, y, z), x/y/z [m].
Output frames (``mocap.output_frame``): the conventions of :mod:`gcs_hybrid.mocap.frames`,
``ned`` (world NED, body FRD), ``zup`` as a Vicon gives (world x north, y west, z up; body x
forward, y left, z up: p_zup = T p, q_zup = (w, x, -y, -z) with T = diag(1, -1, -1)) or ``yup``
as OptiTrack Motive gives by default.

Pure: times are arguments. Captures between two physics steps use the state at the later step,
moved back to the capture time to first order (p - v dt, R exp(-S(w) dt), dt < one step); a
plant state is a valid pose, so it is captured without the emulator's input checks.
"""

from __future__ import annotations

import collections
import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import MocapConfig
from gcs_hybrid.mocap.frames import FrameConversion, frame_conversion
from gcs_hybrid.rotations import quat_from_axis_angle, quat_from_rotation, quat_to_matrix
from gcs_hybrid.sim.dynamics import PlantState
from gcs_hybrid.sim.mocap import MocapEmulator, MocapFrame

#: Grid times closer than this fraction of a mocap period to a step count as on it.
_GRID_TOL = 1e-9
#: ATT_POS_MOCAP.covariance: first element NaN means unknown.
_NO_COVARIANCE = [math.nan] + [0.0] * 20


def rotation_of(q: np.ndarray) -> np.ndarray:
    """R(q) (body -> NED) of a unit quaternion (w, x, y, z), on plain floats: the matrix of
    :func:`gcs_hybrid.rotations.quat_to_matrix` (to round-off) at a fraction of its cost."""
    w, x, y, z = q.tolist()
    return np.array(((1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)),
                     (2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)),
                     (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y))))


def output_conversion(output_frame: str) -> FrameConversion:
    """The conversion from NED/FRD to ``output_frame``: the ground station's input conversion
    (:mod:`gcs_hybrid.mocap.frames`) inverted."""
    return frame_conversion(output_frame).inverse()


def to_output_frame(frame: MocapFrame, output_frame: str | FrameConversion
                    ) -> tuple[np.ndarray, np.ndarray]:
    """(position [m], unit quaternion (w, x, y, z)) of a frame in the output frame (its name, or
    its :func:`output_conversion`)."""
    conversion = (output_conversion(output_frame) if isinstance(output_frame, str)
                  else output_frame)
    # The emulator's rotations are rotations (R exp(S(dtheta))): no check needed.
    return conversion.position(frame.position), conversion.attitude(
        quat_from_rotation(frame.rotation))


def att_pos_mocap(frame: MocapFrame, output_frame: str | FrameConversion
                  ) -> mavlink.MAVLink_att_pos_mocap_message:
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
        self._next_k = math.floor(t0 * cfg.rate_hz + _GRID_TOL) + 1  # the next grid capture
        self._pending: collections.deque[MocapFrame] = collections.deque()

    def busy(self, t: float) -> bool:
        """Whether a step at ``t`` [s] captures (:meth:`on_step`) or releases (:meth:`due`)
        anything; steps that do not may skip both."""
        return (math.floor(t * self.cfg.rate_hz + _GRID_TOL) >= self._next_k
                or (bool(self._pending) and self._pending[0].t_available <= t))

    def next_busy(self) -> float:
        """The earliest time [s] a step may be :meth:`busy`: the next grid capture's, or the
        next pending frame's release."""
        capture = (self._next_k - _GRID_TOL) / self.cfg.rate_hz
        return min(capture, self._pending[0].t_available) if self._pending else capture

    def on_step(self, state: PlantState) -> None:
        """Capture every grid time in (previous step, state.t] from the state at ``state.t``
        (the previous step: the last one passed here)."""
        rate = self.cfg.rate_hz
        k0 = self._next_k
        k1 = math.floor(state.t * rate + _GRID_TOL)
        if k1 < k0:
            return  # no capture in this step (most physics steps)
        self._next_k = k1 + 1
        r = rotation_of(state.q)
        on_step = _GRID_TOL / rate  # [s] a capture this close to the step is on it
        for tc in [k / rate for k in range(k0, k1 + 1)]:
            dt = state.t - tc
            r_c = (r @ quat_to_matrix(quat_from_axis_angle(-state.w * dt)) if dt > on_step
                   else r)
            frame = self.emulator.capture_pose(tc, state.p - state.v * dt, r_c)
            if frame is not None:
                self._pending.append(frame)

    def due(self, t: float) -> list[MocapFrame]:
        """Frames whose t_available is <= ``t`` (to the grid's round-off: a frame due at a step's
        time goes out at that step, not one step later), oldest first."""
        out = []
        while self._pending and self._pending[0].t_available <= t + _GRID_TOL:
            out.append(self._pending.popleft())
        return out
