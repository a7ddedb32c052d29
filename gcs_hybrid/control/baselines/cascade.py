"""A PX4-style cascade (PX4 v1.14 ``PositionControl``, ``ControlMath``, ``AttitudeControl``) for
the rate-input vehicle: position P -> velocity PID -> acceleration -> thrust and attitude ->
attitude P on the quaternion error -> body-rate command. NED / FRD, thrust along -R e3.

- Velocity setpoint: v_sp = v_d + K_p (p_d - p) (MPC_XY_P, MPC_Z_P).
- Acceleration: a_sp = p_d'' + K_vp e + i + K_vd (p_d'' - v'), e = v_sp - v, with the integral
  i += K_vi e dt (MPC_*_VEL_P/I/D_ACC) and v' the velocity's difference quotient between updates.
  PX4 differentiates the velocity alone (-K_vd v'); the feedforward p_d'' inside the D term keeps
  the damping from fighting the circle's centripetal acceleration.
- Body z axis (PX4's ``_accelerationControl``): b3 = (-a_x, -a_y, g) / |.|, its tilt limited
  to MPC_TILTMAX_AIR; collective thrust T = m (g - a_z) / b3_z (vertical priority).
- Attitude setpoint (``bodyzToAttitude``): body z b3, body x from the yaw of R_d.
- Rates (``AttitudeControl::update``): q_e = q^-1 (x) q_sp, w_cmd = K_att 2 sign(eta_e) eps_e
  (MC_ROLL_P, MC_PITCH_P, MC_YAW_P) + R^T e3 psi_d' (the yaw-rate feedforward). PX4's reduced-
  attitude mixing (MC_YAW_WEIGHT) is left out: yaw and tilt errors here are small.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gcs_hybrid.config import Config
from gcs_hybrid.control.baselines.batch import BatchBaseline, unit
from gcs_hybrid.reference.trajectory import ReferenceSample
from gcs_hybrid.rotations import E3, quat_conjugate, quat_from_rotation_batch, quat_multiply


def limit_tilt(b3: np.ndarray, tilt_max: np.ndarray) -> np.ndarray:
    """Unit body z axes (n, 3) in NED (b3 . e3 = cos of their tilt) turned towards e3 until
    their tilt is at most ``tilt_max`` (n,) [rad] (PX4's ``ControlMath::limitTilt``)."""
    cos_tilt = b3[:, 2]
    horizontal = b3 - cos_tilt[:, None] * E3
    norm = np.linalg.norm(horizontal, axis=1)
    h_unit = np.divide(horizontal, norm[:, None], out=np.zeros_like(horizontal),
                       where=norm[:, None] > 0)
    limited = np.sin(tilt_max)[:, None] * h_unit + np.cos(tilt_max)[:, None] * E3
    return np.where((cos_tilt < np.cos(tilt_max))[:, None], limited, b3)


def attitude_setpoint(b3: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """R_sp (n, 3, 3) with body z axis ``b3`` and body x in the vertical plane of heading
    ``yaw`` [rad] (PX4's ``ControlMath::bodyzToAttitude``)."""
    y_c = np.stack((-np.sin(yaw), np.cos(yaw), np.zeros_like(yaw)), axis=1)
    b1, _ = unit(np.cross(y_c, b3))
    return np.stack((b1, np.cross(b3, b1), b3), axis=-1)


class BatchCascadeController(BatchBaseline):
    """The cascade for n flights; its states per flight: the velocity integral and the last
    velocity (for the D term)."""

    def __init__(self, cfgs: Sequence[Config]) -> None:
        super().__init__(len(cfgs))
        gains = [c.cascade for c in cfgs]
        self._pos_p = np.array([(c.xy.p, c.xy.p, c.z.p) for c in gains])
        self._vel_p = np.array([(c.xy.vel_p, c.xy.vel_p, c.z.vel_p) for c in gains])
        self._vel_i = np.array([(c.xy.vel_i, c.xy.vel_i, c.z.vel_i) for c in gains])
        self._vel_d = np.array([(c.xy.vel_d, c.xy.vel_d, c.z.vel_d) for c in gains])
        self._att_p = np.array([(c.roll_p, c.pitch_p, c.yaw_p) for c in gains])
        self._tilt_max = np.array([c.tilt_max_rad for c in gains])
        self._mass = np.array([c.vehicle.mass_kg for c in cfgs])
        self._grav = np.array([c.vehicle.gravity_m_s2 for c in cfgs])
        self.vel_integral = np.zeros((len(cfgs), 3))
        self._v_last = np.zeros((len(cfgs), 3))

    def _law(self, idx: np.ndarray, dt: np.ndarray, p: np.ndarray, v: np.ndarray,
             R: np.ndarray, w: np.ndarray,
             ref: ReferenceSample) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        g = self._grav[idx]
        e = ref.v + self._pos_p[idx] * (ref.p - p) - v
        integral = self.vel_integral[idx] + self._vel_i[idx] * e * dt[:, None]
        first = dt == 0
        v_dot = np.where(first[:, None], ref.a,
                         (v - self._v_last[idx]) / np.where(first, 1.0, dt)[:, None])
        a_sp = ref.a + self._vel_p[idx] * e + integral + self._vel_d[idx] * (ref.a - v_dot)
        self.vel_integral[idx], self._v_last[idx] = integral, v
        b3, _ = unit(np.stack((-a_sp[:, 0], -a_sp[:, 1], g), axis=1))
        b3 = limit_tilt(b3, self._tilt_max[idx])
        thrust = self._mass[idx] * (g - a_sp[:, 2]) / b3[:, 2]
        yaw = np.arctan2(ref.R[:, 1, 0], ref.R[:, 0, 0])
        q_e = quat_multiply(quat_conjugate(quat_from_rotation_batch(R)),
                            quat_from_rotation_batch(attitude_setpoint(b3, yaw)))
        sign = np.where(q_e[:, 0] >= 0, 1.0, -1.0)
        yaw_rate = np.einsum("nij,nj->ni", ref.R, ref.w)[:, 2]
        rates = self._att_p[idx] * 2.0 * sign[:, None] * q_e[:, 1:] + R[:, 2, :] * yaw_rate[:, None]
        return thrust, rates, np.abs(q_e[:, 0])
