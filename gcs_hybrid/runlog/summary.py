"""Tracking figures of a run, from its control table (pure functions over arrays)."""

from __future__ import annotations

import numpy as np

from gcs_hybrid.rotations import quat_to_matrix
from gcs_hybrid.runlog.schema import Schema

#: The paper's real-flight bound on the component-wise error after 10 s (Section 7) [m].
PAPER_ERROR_BOUND_M = 0.10
#: Converged also needs |eta1| above this (the attitude error within 16 deg), where eta1 is known.
CONVERGED_ETA1 = 0.99


def converged_now(err_norm: np.ndarray, eta1: np.ndarray | None = None) -> np.ndarray:
    """Whether each sample is converged: error norm [m] under the paper's 10 cm and, where
    ``eta1`` is given, |eta1| > CONVERGED_ETA1."""
    ok = err_norm < PAPER_ERROR_BOUND_M
    return ok if eta1 is None else ok & (np.abs(eta1) > CONVERGED_ETA1)


def convergence_time(t: np.ndarray, err_norm: np.ndarray,
                     eta1: np.ndarray | None = None) -> float | None:
    """The first sample time [s] from which every sample to the end is converged
    (:func:`converged_now`); None when the last one is not (or there are none)."""
    ok = converged_now(err_norm, eta1)
    if not len(ok) or not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return float(t[bad[-1] + 1] if len(bad) else t[0])


def unwrapped_yaw(q: np.ndarray) -> np.ndarray:
    """ZYX yaw [rad] of each quaternion row, unwrapped (display and yaw-travel only)."""
    r = quat_to_matrix(np.asarray(q, dtype=float).reshape(-1, 4))
    return np.unwrap(np.arctan2(r[:, 1, 0], r[:, 0, 0]))  # as matrix_to_euler_zyx


def tracking_summary(t: np.ndarray, p: np.ndarray, pd: np.ndarray, q: np.ndarray,
                     eta1: np.ndarray, thrust_cmd: np.ndarray, jumps: int,
                     settle_s: float = 10.0) -> dict[str, object]:
    """The summary keys shared by simulated and real flights.

    ``max_abs_err_after_10s_m`` and ``rms_err_after_10s_xyz_m``: per axis [x, y, z] over
    t >= settle_s (the paper's Fig. 3 figure); ``rms_err_after_10s_m``: RMS of the error norm;
    ``max_abs_err_last_10s_m``: per axis over the last settle_s seconds of the run;
    ``yaw_travel_deg``: signed net yaw rotation over the first ``settle_s`` seconds;
    ``converged``: over the last settle_s seconds every component stays within the paper's
    10 cm, and at the end |eta1| > 0.99 (so a run with a late disturbance or a long recovery is
    judged by where it ends up); ``convergence_time_s``: :func:`convergence_time` (None: never).
    No samples (a flight that ended before its trajectory): not converged, the figures NaN.
    """
    err = p - pd
    late = t >= settle_s
    if np.any(late):
        e = err[late]
        max_abs = np.max(np.abs(e), axis=0)
        rms_xyz = np.sqrt(np.mean(e * e, axis=0))
        rms = float(np.sqrt(np.mean(np.sum(e * e, axis=1))))
    else:
        max_abs = rms_xyz = np.full(3, np.nan)
        rms = float("nan")
    final = t >= t[-1] - settle_s if len(t) else late
    max_final = np.max(np.abs(err[final]), axis=0) if np.any(final) else np.full(3, np.nan)
    early = t <= settle_s
    yaw = unwrapped_yaw(q[early]) if np.any(early) else np.zeros(1)
    converged = bool(np.any(late) and np.all(max_final < PAPER_ERROR_BOUND_M)
                     and abs(eta1[-1]) > 0.99)
    return {
        "converged": converged,
        "convergence_time_s": convergence_time(t, np.linalg.norm(err, axis=1), eta1),
        "max_abs_err_after_10s_m": [float(x) for x in max_abs],
        "rms_err_after_10s_m": rms,
        "rms_err_after_10s_xyz_m": [float(x) for x in rms_xyz],
        "max_abs_err_last_10s_m": [float(x) for x in max_final],
        "jumps": int(jumps),
        "yaw_travel_deg": float(np.degrees(yaw[-1] - yaw[0])),
        "thrust_cmd_min_N": float(np.min(thrust_cmd)) if len(thrust_cmd) else float("nan"),
        "thrust_cmd_max_N": float(np.max(thrust_cmd)) if len(thrust_cmd) else float("nan"),
        "duration_s": float(t[-1] - t[0]) if len(t) else 0.0,
    }


def table_summary(schema: Schema, table: np.ndarray, jumps: int, t_start: float = 0.0,
                  t_end: float = np.inf) -> dict[str, object]:
    """:func:`tracking_summary` of a control table (``schema``: :data:`.schema.CONTROL`, or a
    part of it with t, p, pd, q, eta1 and thrust_cmd_N) over the part flown on the trajectory,
    [t_start, t_end], with time counted from ``t_start``."""
    t = schema.column(table, "t")
    tab = table[(t >= t_start) & (t <= t_end)]
    return tracking_summary(schema.column(tab, "t") - t_start, schema.quantity(tab, "p"),
                            schema.quantity(tab, "pd"), schema.quantity(tab, "q"),
                            schema.column(tab, "eta1"), schema.column(tab, "thrust_cmd_N"), jumps)
