"""A sweep flight's figures, from its control table read by name (:data:`.schema.CONTROL`) and
its summary (:func:`gcs_hybrid.runlog.summary.table_summary`): pure functions over arrays.

"After convergence" is from ``convergence_time_s`` (the first step from which the position
error stays under the paper's 10 cm with |eta1| > 0.99) to the end; a flight that never
converges has NaN there. The rate command is the body-rate command of each control step (before
the vehicle's limits), roll and pitch (x and y, FRD), whose noise is what a vehicle feels.

The attitude transient is from the first control step to the first one with |eta1| > 0.99 (the
attitude error under 16 deg, :data:`gcs_hybrid.runlog.summary.CONVERGED_ETA1`; to the end where
it never gets there). Over it, with the controller's eta1 (of the lifted error quaternion q1,
continuous along the flight: eq. 55):

- the angle of the error from the equilibrium q1 = [1, 0] is phi = 2 acos(eta1) in [0, 2 pi]
  [rad]; by eq. (24), eta1' = -1/2 eps1 . R0 (w - w0), so phi' is the error's angular velocity
  about the error axis eps1 / |eps1| and the variation of phi is the rotation about that axis;
- the shortest way to the equilibrium is theta = 2 acos|eta1| in [0, pi] [rad];
- the wasted rotation is the rotation about the error axis over the transient minus what the
  shortest way needed, theta(start) - theta(end) [rad, reported in deg]: 0 for a rotation the
  short way without reversal, 2 pi - 2 theta(0) for one the long way, and each reversal adds
  twice its amplitude. phi is measured (mocap noise), so the variation is taken at a resolution
  of :data:`NOISE_RESOLUTION` times the configured attitude noise (:func:`variation`);
- h switches are the control steps at which h differs from the step before: reversals of the
  commanded rotation about the error axis (the -kq h eps1 of eq. 29). A jump at the first step
  (from h0) is a choice of direction, not a reversal, and is not one; ``jumps`` counts it.
  Sign changes of eta1 are the steps at which the measured error crosses 180 deg (where the
  discontinuous law switches; the hybrid law only past its hysteresis). The baselines have no h
  (NaN there) and their eta1 is >= 0.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gcs_hybrid.config import Config
from gcs_hybrid.review.metrics import hold_durations, jump_times, share_at_limit
from gcs_hybrid.runlog.schema import CONTROL
from gcs_hybrid.runlog.summary import CONVERGED_ETA1

#: The figures of a flown flight, in the order of the results table (units in the names).
METRICS = ("converged", "convergence_time_s", "rms_err_after_convergence_m",
           "max_err_after_convergence_m", "jumps", "rate_cmd_rms_deg_s",
           "rate_cmd_step_rms_deg_s", "time_at_thrust_limit_s", "time_at_rate_limit_s",
           "min_altitude_m", "altitude_lost_m", "initial_attitude_error_deg", "h0_eta1_0",
           "attitude_transient_s", "h_switches", "h_switches_per_s", "eta1_sign_changes",
           "wasted_rotation_deg")
#: The resolution of the rotation about the error axis, in standard deviations of the mocap's
#: attitude noise (``mocap.attitude_noise_deg``): reversals of the measured error angle smaller
#: than this are noise, not rotation.
NOISE_RESOLUTION = 6.0


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def sign_changes(x: np.ndarray) -> int:
    """How many times the sign of ``x`` changes from one sample to the next (zeros skipped)."""
    s = np.sign(x)
    s = s[s != 0]
    return int(np.count_nonzero(s[1:] != s[:-1]))


def variation(x: np.ndarray, resolution: float) -> float:
    """The total variation of the samples ``x`` at ``resolution`` (in x's units): from the first
    sample, a move counts once it reaches ``resolution`` from the last counted point, which it
    then becomes; the last sample's distance from that point counts too. At resolution 0 it is
    sum |x[k+1] - x[k]|; for any resolution it is |x[-1] - x[0]| along a monotone x, at least
    that along any x, and at most the variation at 0."""
    total, anchor = 0.0, float(x[0])
    for value in np.asarray(x[1:], dtype=float).tolist():
        if abs(value - anchor) >= resolution:
            total += abs(value - anchor)
            anchor = value
    return total + abs(float(x[-1]) - anchor)


def attitude_transient(t: np.ndarray, h: np.ndarray, eta1: np.ndarray,
                       resolution_rad: float) -> dict[str, float]:
    """The figures of the attitude transient (the module docstring) of a flight's control steps
    at times ``t`` [s] with the controller's ``h`` and ``eta1``: ``attitude_transient_s`` [s],
    ``h_switches`` and ``eta1_sign_changes`` (over the whole flight), ``h_switches_per_s``
    [1/s] (over the transient; NaN where it is one step), ``wasted_rotation_deg`` [deg] with
    the measured angle resolved to ``resolution_rad`` [rad]."""
    settled = np.flatnonzero(np.abs(eta1) > CONVERGED_ETA1)
    end = int(settled[0]) if len(settled) else len(t) - 1
    span = float(t[end] - t[0])
    has_h = bool(np.all(np.isfinite(h)))
    switched = jump_times(t, h)
    phi = 2.0 * np.arccos(np.clip(eta1[:end + 1], -1.0, 1.0))
    theta = 2.0 * np.arccos(np.clip(np.abs(eta1[[0, end]]), 0.0, 1.0))
    wasted = variation(phi, resolution_rad) - (theta[0] - theta[1])
    return {
        "attitude_transient_s": span,
        "h_switches": len(switched) if has_h else math.nan,
        "h_switches_per_s": (int(np.sum(switched <= t[end])) / span if has_h and span > 0
                             else math.nan),
        "eta1_sign_changes": sign_changes(eta1),
        "wasted_rotation_deg": math.degrees(wasted),
    }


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
    - the initial attitude error 2 acos|eta1| [deg] and h0 eta1 at the first control step;
    - the attitude transient's figures (:func:`attitude_transient`), the measured error angle
      resolved to :data:`NOISE_RESOLUTION` times ``mocap.attitude_noise_deg``.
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
        **attitude_transient(t, CONTROL.column(table, "h"), CONTROL.column(table, "eta1"),
                             NOISE_RESOLUTION * cfg.mocap.attitude_noise_rad),
    }
