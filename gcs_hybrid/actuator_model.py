"""The identified actuator response, run on the ground station from the commands it sent.

The vehicle clips its commands (thrust to [0, T_max], body rates per axis) and follows each with a
first-order lag x' = lam (x_cmd - x). Between commands the input is constant, so the model is
propagated exactly: x(t) = x_cmd + (x(t0) - x_cmd) exp(-lam (t - t0)). This gives the body rate
w and the thrust actually produced, at any time, without telemetry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import VehicleConfig


@dataclass(frozen=True)
class ActuatorState:
    """Modelled actual thrust [N] and body rate [rad/s FRD] at time t [s], and the (clipped)
    command in force since then."""

    t: float
    thrust: float
    rates: np.ndarray
    thrust_cmd: float
    rates_cmd: np.ndarray


def clip_command(vehicle: VehicleConfig, thrust: float,
                 rates: np.ndarray) -> tuple[float, np.ndarray]:
    """The command as the vehicle executes it: thrust in [0, max], rates within the limits."""
    lim = np.asarray(vehicle.max_rate_rad_s)
    return min(max(thrust, 0.0), vehicle.max_thrust_N), np.clip(rates, -lim, lim)


def actuator_at(s: ActuatorState, t: float, lam: float) -> ActuatorState:
    """The model propagated to time ``t`` >= s.t under the command in force."""
    decay = math.exp(-lam * (t - s.t))
    return ActuatorState(t, s.thrust_cmd + (s.thrust - s.thrust_cmd) * decay,
                         s.rates_cmd + (s.rates - s.rates_cmd) * decay, s.thrust_cmd, s.rates_cmd)


def actuator_command(s: ActuatorState, t: float, lam: float, vehicle: VehicleConfig,
                     thrust: float, rates: np.ndarray) -> ActuatorState:
    """Propagate to ``t`` and switch to a new command (clipped as the vehicle does)."""
    now = actuator_at(s, t, lam)
    thrust_c, rates_c = clip_command(vehicle, thrust, rates)
    return ActuatorState(t, now.thrust, now.rates, thrust_c, rates_c)
