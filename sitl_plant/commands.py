"""What the motors get: offboard setpoints through the thrust map, the autoland law, motors off.

Pure functions of their arguments. Frames: NED / FRD body, SI units, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs_hybrid.config import VehicleConfig
from gcs_hybrid.rotations import rot_z, vee
from gcs_hybrid.setpoints import thrust_newtons

from .dynamics import PlantState, RateCommand

#: SET_ATTITUDE_TARGET.type_mask supported: ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE only (body
#: rates and thrust used).
SUPPORTED_TYPE_MASK = 128
#: AUTO.LAND: descent speed [m/s] (PX4's MPC_LAND_SPEED default).
LAND_SPEED_M_S = 0.5
#: AUTO.LAND gains: body-rate command per rad of tilt [1/s], and vertical acceleration per m/s
#: of descent-speed error [1/s]; both well inside the 1.5 Hz actuator lag.
LAND_ATTITUDE_GAIN = 3.0
LAND_SPEED_GAIN = 2.0

MOTORS_OFF = RateCommand(0.0, np.zeros(3))


class RejectedInputError(ValueError):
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

    @property
    def command(self) -> RateCommand:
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
    if type_mask != SUPPORTED_TYPE_MASK:
        raise RejectedInputError("unsupported_type_mask",
                            f"SET_ATTITUDE_TARGET.type_mask: {type_mask} unsupported "
                            f"(only {SUPPORTED_TYPE_MASK}: attitude ignored)")
    values = (*rates, thrust)
    if not all(math.isfinite(v) for v in values):
        raise RejectedInputError("non_finite",
                            f"SET_ATTITUDE_TARGET: non-finite body rates or thrust {values!r}")
    return Setpoint(np.array(rates, dtype=float), float(thrust), thrust_newtons(vehicle, thrust))


def land_command(vehicle: VehicleConfig, state: PlantState) -> RateCommand:
    """AUTO.LAND: level the vehicle (keeping its heading) and descend at LAND_SPEED_M_S.

    Body rates w = -k vee(R_d^T R) (vee of the skew part), R_d = Rz(yaw); thrust from the vertical
    acceleration that drives v_z to +LAND_SPEED_M_S (NED: down), divided by the tilt cosine.
    """
    r = state.R
    yaw = math.atan2(r[1, 0], r[0, 0])
    r_err = rot_z(yaw).T @ r
    rates = -LAND_ATTITUDE_GAIN * vee(r_err)
    accel_down = LAND_SPEED_GAIN * (LAND_SPEED_M_S - float(state.v[2]))
    cos_tilt = max(float(r[2, 2]), 0.5)
    thrust = vehicle.mass_kg * (vehicle.gravity_m_s2 - accel_down) / cos_tilt
    return RateCommand(min(max(thrust, 0.0), vehicle.max_thrust_N), rates)
