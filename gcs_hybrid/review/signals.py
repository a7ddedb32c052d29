"""The quantities a review plots and measures, each from the best source a run holds:
control.csv first (the controller's own log), else the tlog (what a ground station recorded)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs_hybrid.review.run_reader import Run
from gcs_hybrid.rotations import quat_to_euler_zyx


@dataclass
class Signal:
    """Samples ``values`` (n, k) at times ``t`` [s] on the run's clock, read from ``source``."""

    t: np.ndarray
    values: np.ndarray
    source: str


@dataclass
class CommandSignal(Signal):
    """A command with its limits ``lower``, ``upper`` (per column; None if unknown) in ``unit``."""

    lower: np.ndarray | None
    upper: np.ndarray | None
    unit: str


def _tlog_fields(run: Run, message: str, names: tuple[str, ...]) -> Signal | None:
    msgs = run.tlog.messages.get(message) if run.tlog else None
    if msgs is None or not all(n in msgs.fields for n in names):
        return None
    return Signal(msgs.t, np.stack([msgs.fields[n] for n in names], axis=1), f"tlog {message}")


def euler_rpy(run: Run) -> Signal | None:
    """Roll, pitch, yaw (ZYX) [rad], yaw unwrapped: from control.csv's quaternion, else the
    tlog's ATTITUDE_QUATERNION, else its ATTITUDE."""
    if run.has("q_w", "q_x", "q_y", "q_z"):
        q = np.stack([run.table[f"q_{a}"] for a in "wxyz"], axis=1)
        src = Signal(run.table["t"], q, "control.csv")
    else:
        src = _tlog_fields(run, "ATTITUDE_QUATERNION", ("q1", "q2", "q3", "q4"))
    if src is not None:
        ypr = np.array([quat_to_euler_zyx(qi / np.linalg.norm(qi)) for qi in src.values])
        rpy = ypr[:, ::-1].reshape(-1, 3)
    else:
        src = _tlog_fields(run, "ATTITUDE", ("roll", "pitch", "yaw"))
        if src is None:
            return None
        rpy = src.values
    rpy = rpy.copy()
    rpy[:, 2] = np.unwrap(rpy[:, 2])
    return Signal(src.t, rpy, src.source)


def position(run: Run) -> Signal | None:
    """Position [m] NED: control.csv's p, else the tlog's LOCAL_POSITION_NED."""
    if run.has("p_x", "p_y", "p_z"):
        return Signal(run.table["t"], run.xyz("p"), "control.csv")
    return _tlog_fields(run, "LOCAL_POSITION_NED", ("x", "y", "z"))


def reference(run: Run) -> Signal | None:
    """Reference position p_d [m] NED (control.csv only: a tlog does not carry it)."""
    if run.has("pd_x", "pd_y", "pd_z"):
        return Signal(run.table["t"], run.xyz("pd"), "control.csv")
    return None


def position_error(run: Run) -> Signal | None:
    """p - p_d [m] per axis, on control.csv's rows."""
    if run.has("p_x", "p_y", "p_z", "pd_x", "pd_y", "pd_z"):
        return Signal(run.table["t"], run.xyz("p") - run.xyz("pd"), "control.csv")
    return None


def thrust_command(run: Run) -> CommandSignal | None:
    """Collective thrust command: control.csv's thrust_cmd_N [N] with limits 0 and
    vehicle.max_thrust_N; else the tlog's SET_ATTITUDE_TARGET (sent) or ATTITUDE_TARGET
    (reported) ``thrust``, normalised 0..1 with limits 0 and 1."""
    if run.has("thrust_cmd_N"):
        upper = None if run.max_thrust_N is None else np.array([run.max_thrust_N])
        return CommandSignal(run.table["t"], run.table["thrust_cmd_N"][:, None], "control.csv",
                             np.zeros(1), upper, "N")
    for message in ("SET_ATTITUDE_TARGET", "ATTITUDE_TARGET"):
        sig = _tlog_fields(run, message, ("thrust",))
        if sig is not None:
            return CommandSignal(sig.t, sig.values, sig.source, np.zeros(1), np.ones(1),
                                 "normalised")
    return None


def rate_command(run: Run) -> CommandSignal | None:
    """Body-rate command [rad/s] FRD: control.csv's w_cmd, else the tlog's SET_ATTITUDE_TARGET
    or ATTITUDE_TARGET body rates; limits +-vehicle.max_rate_deg_s if config.yaml gives them."""
    limit = run.max_rate_rad_s
    lower, upper = (None, None) if limit is None else (-limit, limit)
    if run.has("w_cmd_x", "w_cmd_y", "w_cmd_z"):
        return CommandSignal(run.table["t"], run.xyz("w_cmd"), "control.csv", lower, upper, "rad/s")
    names = ("body_roll_rate", "body_pitch_rate", "body_yaw_rate")
    for message in ("SET_ATTITUDE_TARGET", "ATTITUDE_TARGET"):
        sig = _tlog_fields(run, message, names)
        if sig is not None:
            return CommandSignal(sig.t, sig.values, sig.source, lower, upper, "rad/s")
    return None


def latency(run: Run) -> Signal | None:
    """Loop latency t_send_s - t_receive_s [s] per control step: mocap frame received to
    SET_ATTITUDE_TARGET sent, as summary.json's latency_p50_ms / latency_p99_ms."""
    if run.has("t_send_s", "t_receive_s"):
        lat = run.table["t_send_s"] - run.table["t_receive_s"]
        return Signal(run.table["t"], lat[:, None], "control.csv")
    return None


def columns(run: Run, *names: str) -> Signal | None:
    """control.csv columns ``names`` as one signal, if all are there."""
    if run.has(*names):
        return Signal(run.table["t"], np.stack([run.table[n] for n in names], axis=1),
                      "control.csv")
    return None
