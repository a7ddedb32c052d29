"""A sweep flight's figures, from its control table read by name (:data:`.schema.CONTROL`) and
its summary (:func:`gcs_hybrid.runlog.summary.table_summary`): pure functions over arrays.

"After convergence" is from ``convergence_time_s`` (the first step from which the position
error stays under the paper's 10 cm with |eta1| > 0.99) to the end; a flight that never
converges has NaN there. The rate command is the body-rate command of each control step (before
the vehicle's limits), roll and pitch (x and y, FRD), whose noise is what a vehicle feels.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gcs_hybrid.config import Config
from gcs_hybrid.review.metrics import hold_durations, share_at_limit
from gcs_hybrid.runlog.schema import CONTROL

#: The figures of a flown flight, in the order of the results table (units in the names).
METRICS = ("converged", "convergence_time_s", "rms_err_after_convergence_m",
           "max_err_after_convergence_m", "jumps", "rate_cmd_rms_deg_s",
           "rate_cmd_step_rms_deg_s", "time_at_thrust_limit_s", "time_at_rate_limit_s",
           "min_altitude_m", "altitude_lost_m", "initial_attitude_error_deg", "h0_eta1_0")


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def unflown_metrics() -> dict[str, Any]:
    """The figures of a flight that was not flown (infeasible): not converged, all NaN."""
    return {name: False if name == "converged" else math.nan for name in METRICS}


def flight_metrics(cfg: Config, table: np.ndarray, summary: dict[str, Any]) -> dict[str, Any]:
    """The figures of :data:`METRICS` of one flight of ``cfg``: its control table (schema
    CONTROL) and summary (``converged``, ``convergence_time_s``, ``jumps``).

    - errors [m]: RMS and max of the position error norm after convergence;
    - ``rate_cmd_rms_deg_s``, ``rate_cmd_step_rms_deg_s``: RMS over the roll and pitch axes of
      the rate command after convergence, and of its change from one control step to the next;
    - time at the limits [s]: how long the thrust command is at or outside [0,
      vehicle.max_thrust_N], and a rate command at or beyond vehicle.max_rate_deg_s (each
      command held until the next step: :func:`gcs_hybrid.review.metrics.share_at_limit`);
    - altitude [m] (-z, NED): the lowest, and how far under the first step's it went;
    - the initial attitude error 2 acos|eta1| [deg] and h0 eta1 at the first control step.
    """
    t = CONTROL.column(table, "t")
    err = np.linalg.norm(CONTROL.quantity(table, "p") - CONTROL.quantity(table, "pd"), axis=1)
    t_conv = summary["convergence_time_s"]
    after = t >= t_conv if t_conv is not None else np.zeros(len(t), dtype=bool)
    rates = CONTROL.quantity(table, "w_cmd")
    roll_pitch = np.degrees(rates[after, :2])
    thrust = CONTROL.column(table, "thrust_cmd_N")[:, None]
    max_rates = np.asarray(cfg.vehicle.max_rate_rad_s)
    held = float(np.sum(hold_durations(t)))
    altitude = -CONTROL.quantity(table, "p")[:, 2]
    eta1 = float(CONTROL.column(table, "eta1")[0])
    return {
        "converged": bool(summary["converged"]),
        "convergence_time_s": math.nan if t_conv is None else float(t_conv),
        "rms_err_after_convergence_m": _rms(err[after]),
        "max_err_after_convergence_m": float(np.max(err[after])) if np.any(after) else math.nan,
        "jumps": int(summary["jumps"]),
        "rate_cmd_rms_deg_s": _rms(roll_pitch),
        "rate_cmd_step_rms_deg_s": _rms(np.diff(roll_pitch, axis=0)),
        "time_at_thrust_limit_s": held * float(share_at_limit(
            t, thrust, np.zeros(1), np.full(1, cfg.vehicle.max_thrust_N))[-1]),
        "time_at_rate_limit_s": held * float(share_at_limit(t, rates, -max_rates, max_rates)[-1]),
        "min_altitude_m": float(np.min(altitude)),
        "altitude_lost_m": float(altitude[0] - np.min(altitude)),
        "initial_attitude_error_deg": math.degrees(2.0 * math.acos(min(abs(eta1), 1.0))),
        "h0_eta1_0": cfg.controller.h0 * eta1,
    }
