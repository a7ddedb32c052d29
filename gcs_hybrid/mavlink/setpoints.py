"""SET_ATTITUDE_TARGET from a controller command (pure): type_mask 128 (attitude ignored), body
rates [rad/s FRD] clamped to the vehicle's limits, thrust [N] normalised to 0..1 through the
configured thrust map (the inverse of the vehicle's piecewise-linear map)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import VehicleConfig

#: SET_ATTITUDE_TARGET.type_mask: ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE (bit 7).
TYPE_MASK_RATES_THRUST = mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE


@dataclass(frozen=True)
class RateSetpoint:
    """What goes on the wire: normalised thrust 0..1 and body rates [rad/s FRD], both clamped."""

    thrust: float
    body_rates: np.ndarray


def normalise_thrust(vehicle: VehicleConfig, thrust_N: float) -> float:
    """Thrust [N] -> the normalised command 0..1 that makes it (inverse thrust map, clamped)."""
    fraction = min(max(thrust_N / vehicle.max_thrust_N, 0.0), 1.0)
    return float(np.interp(fraction, vehicle.thrust_map_fraction, vehicle.thrust_map_normalized))


def thrust_newtons(vehicle: VehicleConfig, normalised: float) -> float:
    """The normalised command 0..1 -> thrust [N] (the vehicle's thrust map)."""
    fraction = np.interp(min(max(normalised, 0.0), 1.0), vehicle.thrust_map_normalized,
                         vehicle.thrust_map_fraction)
    return float(fraction * vehicle.max_thrust_N)


def rate_setpoint(vehicle: VehicleConfig, thrust_N: float, body_rates: np.ndarray) -> RateSetpoint:
    lim = np.asarray(vehicle.max_rate_rad_s)
    return RateSetpoint(normalise_thrust(vehicle, thrust_N), np.clip(body_rates, -lim, lim))
