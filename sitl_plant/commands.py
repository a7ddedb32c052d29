"""What the motors get: offboard setpoints through the thrust map, the autoland law, motors off.

Pure functions of their arguments. Frames: NED / FRD body, SI units, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from gcs_hybrid.config import VehicleConfig
from gcs_hybrid.control.desired_attitude import desired_attitude
from gcs_hybrid.errors import GcsError
from gcs_hybrid.mavlink.setpoints import TYPE_MASK_RATES_THRUST, thrust_newtons
from gcs_hybrid.rotations import rot_z, vee
from gcs_hybrid.sim.dynamics import PlantState, RateCommand

#: AUTO.LAND: descent speed [m/s] (PX4's MPC_LAND_SPEED default).
LAND_SPEED_M_S = 0.5
#: AUTO.LAND gains: body-rate command per rad of attitude error [1/s] (with the lag lam = 9.4
#: rad/s the attitude loop is s^2 + lam s + k lam: 1 Hz, damping 0.77), and vertical acceleration
#: per m/s of descent-speed error [1/s]; both inside the 1.5 Hz actuator lag.
LAND_ATTITUDE_GAIN = 4.0
LAND_SPEED_GAIN = 2.0
#: AUTO.LAND with a position estimate: gains (PX4's MPC_XY_P, MPC_XY_VEL_P: position error ->
#: speed set point, speed error -> acceleration) [1/s], each loop about half as fast as the one
#: inside it; the speed back to the hold point [m/s]; the tilt limit [rad]; the deceleration
#: the stopping point assumes [m/s^2] (about half of the g tan 25 deg = 4.6 the tilt limit
#: gives: the tilt first builds through the lag); the horizontal speed from which it brakes
#: before it descends (the descent speed falls linearly to 0 there) [m/s].
LAND_POSITION_GAIN = 0.6
LAND_VELOCITY_GAIN = 2.0
LAND_RETURN_SPEED_M_S = 1.0
LAND_MAX_TILT_RAD = math.radians(25.0)
LAND_BRAKE_M_S2 = 2.5
LAND_BRAKE_SPEED_M_S = 1.0

MOTORS_OFF = RateCommand(0.0, np.zeros(3))


class RejectedInputError(GcsError):
    """An input message the vehicle ignores. ``reason`` is a counter key; the message says why."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class Setpoint:
    """A validated SET_ATTITUDE_TARGET: body rates [rad/s, FRD], normalised thrust (0..1) and
    the thrust in newtons it maps to."""

    body_rates: np.ndarray
    thrust_normalized: float
    thrust_N: float

    @cached_property
    def command(self) -> RateCommand:
        """The plant command (one object per setpoint: the vehicle tells a held command by it)."""
        return RateCommand(self.thrust_N, self.body_rates)


def setpoint_from_attitude_target(vehicle: VehicleConfig, system_id: int, target_system: int,
                                  type_mask: int, rates: tuple[float, float, float],
                                  thrust: float) -> Setpoint:
    """Validate SET_ATTITUDE_TARGET fields (``rates`` = body_roll_rate, body_pitch_rate,
    body_yaw_rate [rad/s]); raise :class:`RejectedInputError` if the vehicle must ignore it.

    Accepted: target_system 0 (broadcast) or ``system_id``; type_mask 128; finite rates and
    thrust. Thrust outside 0..1 is clipped, as PX4 does.
    """
    if target_system not in (0, system_id):
        raise RejectedInputError("other_target",
                            f"SET_ATTITUDE_TARGET.target_system: {target_system} is not us "
                            f"({system_id})")
    if type_mask != TYPE_MASK_RATES_THRUST:
        raise RejectedInputError("unsupported_type_mask",
                            f"SET_ATTITUDE_TARGET.type_mask: {type_mask} unsupported "
                            f"(only {TYPE_MASK_RATES_THRUST}: attitude ignored)")
    values = (*rates, thrust)
    if not all(math.isfinite(v) for v in values):
        raise RejectedInputError("non_finite",
                            f"SET_ATTITUDE_TARGET: non-finite body rates or thrust {values!r}")
    return Setpoint(np.array(rates, dtype=float), float(thrust), thrust_newtons(vehicle, thrust))


def stopping_point(state: PlantState) -> np.ndarray:
    """Where the vehicle can stop [m, NED]: its position plus the braking distance
    v |v| / (2 a) along its horizontal velocity, braking at LAND_BRAKE_M_S2 (PX4's AUTO.LAND
    lands at the stopping point of the moment it began). The height is kept as it is."""
    v_h = np.array([state.v[0], state.v[1], 0.0])
    return state.p + v_h * float(np.linalg.norm(v_h)) / (2.0 * LAND_BRAKE_M_S2)


def land_command(vehicle: VehicleConfig, state: PlantState,
                 hold: np.ndarray | None) -> RateCommand:
    """AUTO.LAND: descend at LAND_SPEED_M_S keeping the heading; with a position estimate, also
    hold the horizontal position ``hold`` [m, NED] (the :func:`stopping_point` when the landing
    began), without one (``hold`` None) stay level, skidding at the speed it had, as PX4 does.

    With a position: a speed set point v_sp = k_p (hold - p) (horizontal, at most
    LAND_RETURN_SPEED_M_S) and the acceleration a = k_v (v_sp - v), limited to the tilt
    LAND_MAX_TILT_RAD. Vertically a_down = k (LAND_SPEED_M_S - v_z) (NED: down). The thrust axis
    -R_d e3 points along mu = a - g e3, R_d the attitude closest to Rz(yaw) that does so
    (eqs. 15-16); body rates w = -k vee(R_d^T R); thrust the vertical part of m (g - a_down)
    over the tilt cosine, so the descent law holds whatever the tilt. Without a position
    a = (0, 0, a_down), R_d = Rz(yaw): a level descent.

    The state is the plant's true state: an ideal EKF2, which is fine for SITL (PX4's estimate
    of a mocap-aided vehicle is millimetres off).
    """
    r = state.R
    yaw = math.atan2(r[1, 0], r[0, 0])
    descent = LAND_SPEED_M_S
    if hold is not None:  # brake first: no descent at LAND_BRAKE_SPEED_M_S and above
        descent *= max(0.0, 1.0 - float(np.linalg.norm(state.v[:2])) / LAND_BRAKE_SPEED_M_S)
    accel_down = LAND_SPEED_GAIN * (descent - float(state.v[2]))
    vertical = max(vehicle.gravity_m_s2 - accel_down, 0.5 * vehicle.gravity_m_s2)
    mu = np.array([0.0, 0.0, -vertical])
    if hold is not None:
        offset = (hold - state.p)[:2]
        v_sp = LAND_POSITION_GAIN * offset
        speed = float(np.linalg.norm(v_sp))
        if speed > LAND_RETURN_SPEED_M_S:
            v_sp *= LAND_RETURN_SPEED_M_S / speed
        a_h = LAND_VELOCITY_GAIN * (v_sp - state.v[:2])
        a_max = vertical * math.tan(LAND_MAX_TILT_RAD)
        norm = float(np.linalg.norm(a_h))
        mu[:2] = a_h if norm <= a_max else a_h * (a_max / norm)
    r_d = desired_attitude(mu, rot_z(yaw)).R0
    rates = -LAND_ATTITUDE_GAIN * vee(r_d.T @ r)
    over = float(np.max(np.abs(rates) / np.asarray(vehicle.max_rate_rad_s)))
    if over > 1.0:  # within the rate limits, about the same axis
        rates /= over
    cos_tilt = max(float(r[2, 2]), 0.5)
    thrust = vehicle.mass_kg * (vehicle.gravity_m_s2 - accel_down) / cos_tilt
    return RateCommand(min(max(thrust, 0.0), vehicle.max_thrust_N), rates)
