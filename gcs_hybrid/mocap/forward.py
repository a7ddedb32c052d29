"""Forwarding the mocap pose to the vehicle for onboard estimators (pure message encoding):
ODOMETRY (MAV_FRAME_LOCAL_NED / MAV_FRAME_BODY_FRD, quaternion, velocity in the body frame) or
VISION_POSITION_ESTIMATE (NED position, ZYX Euler angles). PX4 EKF2 fuses these, not
ATT_POS_MOCAP."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.rotations import matrix_to_euler_zyx, quat_from_matrix

_NAN21 = [math.nan] * 21


def odometry(mav: Any, t_usec: int, p: np.ndarray, R: np.ndarray, v: np.ndarray,
             w: np.ndarray) -> Any:
    """ODOMETRY: pose NED, velocity in body FRD [m/s], body rates [rad/s]; unknown covariances."""
    q = quat_from_matrix(R)
    v_body = R.T @ v
    return mav.odometry_encode(
        t_usec, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD,
        float(p[0]), float(p[1]), float(p[2]), [float(x) for x in q],
        float(v_body[0]), float(v_body[1]), float(v_body[2]),
        float(w[0]), float(w[1]), float(w[2]), _NAN21, _NAN21, 0, mavlink.MAV_ESTIMATOR_TYPE_MOCAP,
        0)


def vision_position_estimate(mav: Any, t_usec: int, p: np.ndarray, R: np.ndarray) -> Any:
    """VISION_POSITION_ESTIMATE: position NED [m], roll, pitch, yaw [rad]."""
    yaw, pitch, roll = matrix_to_euler_zyx(R)
    return mav.vision_position_estimate_encode(t_usec, float(p[0]), float(p[1]), float(p[2]),
                                               roll, pitch, yaw, _NAN21, 0)
