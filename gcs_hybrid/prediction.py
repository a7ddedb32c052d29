"""Latency compensation: predict the state from the mocap capture time to the control time.

The pose measured at capture time t_c is integrated forward with the nominal model (4a)-(4c), using
the modelled actuator response (:mod:`gcs_hybrid.actuator_model`) to the commands that were in
force over [t_c, t] (the disturbance is not known and left out: over 20 ms a 1 m/s^2 error moves
the estimate by 0.2 mm).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .actuator_model import ActuatorState, actuator_at
from .rotations import E3, rotation_from_vector


@dataclass(frozen=True)
class PredictedState:
    """p [m], v [m/s] (NED), R (body -> NED), w [rad/s FRD], modelled thrust [N], at time t."""

    t: float
    p: np.ndarray
    v: np.ndarray
    R: np.ndarray
    w: np.ndarray
    thrust: float


def actuator_state_at(history: Sequence[ActuatorState], t: float, lam: float) -> ActuatorState:
    """The modelled actuator at time ``t`` from the command history (oldest first)."""
    for s in reversed(history):
        if s.t <= t:
            return actuator_at(s, t, lam)
    return history[0]


def predict(p: np.ndarray, v: np.ndarray, R: np.ndarray, t_from: float, t_to: float,
            history: Sequence[ActuatorState], lam: float, mass: float, grav: float,
            max_step: float = 0.01) -> PredictedState:
    """Integrate p, v, R from ``t_from`` to ``t_to`` under the modelled actuator response
    (midpoint rule; rotation by the exact exponential of the midpoint rate)."""
    t = t_from
    switches = [s.t for s in history if t_from < s.t < t_to]
    knots = sorted({t_from, t_to, *switches})
    for t0, t1 in zip(knots, knots[1:], strict=False):
        n = max(1, int(np.ceil((t1 - t0) / max_step)))
        dt = (t1 - t0) / n
        for i in range(n):
            t = t0 + i * dt
            mid = actuator_state_at(history, t + 0.5 * dt, lam)
            half = rotation_from_vector(0.5 * dt * mid.rates)
            R_mid = R @ half
            a = -R_mid[:, 2] * mid.thrust / mass + grav * E3
            p = p + dt * v + 0.5 * dt * dt * a
            v = v + dt * a
            R = R_mid @ half
    end = actuator_state_at(history, t_to, lam)
    return PredictedState(t_to, p, v, R, end.rates, end.thrust)
