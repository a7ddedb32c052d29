"""The identified actuator response, run on the ground station from the commands it sent.

The vehicle clips its commands (thrust to [0, T_max], body rates per axis) and follows each with a
first-order lag x' = lam (x_cmd - x). Between commands the input is constant, so the model is
propagated exactly: x(t) = x_cmd + (x(t0) - x_cmd) exp(-lam (t - t0)). This gives the body rate
w and the thrust actually produced, at any time, without telemetry.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs_hybrid.config import VehicleConfig


@dataclass(frozen=True)
class ActuatorState:
    """Modelled actual thrust [N] and body rate [rad/s FRD] at time t [s], and the (clipped)
    command in force since then. The fields may also hold N flights: t, thrust, thrust_cmd (N,),
    rates, rates_cmd (N, 3)."""

    t: float | np.ndarray
    thrust: float | np.ndarray
    rates: np.ndarray
    thrust_cmd: float | np.ndarray
    rates_cmd: np.ndarray


def clip_to_limits(thrust: float | np.ndarray, rates: np.ndarray, max_thrust: float | np.ndarray,
                   max_rates: np.ndarray) -> tuple[float | np.ndarray, np.ndarray]:
    """Thrust [N] in [0, max_thrust], each body rate [rad/s] within +-max_rates (numbers and
    (3,) vectors, or (N,) and (N, 3) arrays)."""
    return np.minimum(np.maximum(thrust, 0.0), max_thrust), np.clip(rates, -max_rates, max_rates)


def clip_command(vehicle: VehicleConfig, thrust: float,
                 rates: np.ndarray) -> tuple[float, np.ndarray]:
    """The command as the vehicle executes it: thrust in [0, max], rates within the limits."""
    thrust_c, rates_c = clip_to_limits(thrust, rates, vehicle.max_thrust_N,
                                       np.asarray(vehicle.max_rate_rad_s))
    return float(thrust_c), rates_c


def actuator_at(s: ActuatorState, t: float | np.ndarray, lam: float | np.ndarray) -> ActuatorState:
    """The model propagated to time ``t`` >= s.t under the command in force."""
    decay = np.exp(-lam * (t - s.t))
    return ActuatorState(t, s.thrust_cmd + (s.thrust - s.thrust_cmd) * decay,
                         s.rates_cmd + (s.rates - s.rates_cmd) * np.asarray(decay)[..., None],
                         s.thrust_cmd, s.rates_cmd)


def switch_command(s: ActuatorState, t: float | np.ndarray, lam: float | np.ndarray,
                   thrust_c: float | np.ndarray, rates_c: np.ndarray) -> ActuatorState:
    """Propagate to ``t`` and switch to the (already clipped) command ``thrust_c``, ``rates_c``."""
    now = actuator_at(s, t, lam)
    return ActuatorState(t, now.thrust, now.rates, thrust_c, rates_c)


def actuator_command(s: ActuatorState, t: float, lam: float, vehicle: VehicleConfig,
                     thrust: float, rates: np.ndarray) -> ActuatorState:
    """Propagate to ``t`` and switch to a new command (clipped as the vehicle does)."""
    return switch_command(s, t, lam, *clip_command(vehicle, thrust, rates))
