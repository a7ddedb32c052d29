"""The controller's view of the vehicle at the time its command acts: the filtered pose predicted
there (latency compensation, :mod:`.prediction`) and the body rate. One function for the ground
station's control step and the lockstep simulation."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from gcs_hybrid.config import Config
from gcs_hybrid.estimation.actuator_model import ActuatorState
from gcs_hybrid.estimation.command_history import CommandHistory
from gcs_hybrid.estimation.kalman import KalmanState
from gcs_hybrid.estimation.prediction import actuator_state_at, predict


class View(NamedTuple):
    """p [m], v [m/s] (NED), R (body -> NED), w [rad/s, FRD]."""

    p: np.ndarray
    v: np.ndarray
    R: np.ndarray
    w: np.ndarray


def controller_view(cfg: Config, kf: KalmanState, R: np.ndarray, t_capture: float, t: float,
                    history: Sequence[ActuatorState], w_measured: np.ndarray | None) -> View:
    """The view at time ``t`` [s] from the filter ``kf`` and the frame's attitude ``R`` captured
    at ``t_capture`` [s]: predicted to ``t`` under the command ``history`` (oldest first) with
    ``controller.compensate_latency`` (compiled on a :class:`CommandHistory`, whose prediction
    buffer p, v, R, w are then views of), else as filtered; the body rate measured
    (``w_measured``, with ``controller.rate_source`` "telemetry" and a measurement) or the
    actuator model's."""
    veh = cfg.vehicle
    if cfg.controller.compensate_latency:
        pred = (history.predict(kf.position, kf.velocity, R, t_capture, t)
                if isinstance(history, CommandHistory)
                else predict(kf.position, kf.velocity, R, t_capture, t, history, veh.lag_rad_s,
                             veh.mass_kg, veh.gravity_m_s2))
        p, v, R, w = pred.p, pred.v, pred.R, pred.w
    else:
        p, v, w = kf.position, kf.velocity, actuator_state_at(history, t, veh.lag_rad_s).rates
    if cfg.controller.rate_source == "telemetry" and w_measured is not None:
        w = w_measured
    return View(p, v, R, w)
