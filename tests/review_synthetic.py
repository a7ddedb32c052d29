"""A synthetic run directory with known trajectories, errors, commands, timing and link log,
for the review tests. Every number is a multiple of a power of two, so what the review computes
is exact in floating point.

Timeline (t = k / 64 s, k = 0 .. 1919, up to 29.984375 s):
- position error e = p - p_d: (0.5, 0, 0) m before 4 s; then (0.0625, -0.03125, 0) m, except one
  spike (0, 0.125, 0) m at k = 384 (t = 6 s); from 10 s on, a 4-sample cycle
  e_x = 0.03125, -0.0625, 0, 0; e_y = 0, 0, 0.015625, -0.015625; e_z = -0.0078125 m;
- h = h0 before 2 s, -h0 from 2 s to 3 s, h0 after (two jumps);
- thrust command 0.8 N, at max_thrust_N for k in [64, 96), at 0 for k in [96, 112);
- roll-rate command at +max for k in [0, 20), pitch-rate at -max for k in [10, 30), yaw-rate at
  +max on the last row only (held for no time);
- latency t_send - t_capture: 1/64 s, 2/64 s on rows k = 0, 64, 128, ... (those rows reuse the
  previous row's frame);
- yaw 0.5 rad/s until 10 s, then held.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import load_config
from gcs_hybrid.rotations import euler_zyx_to_matrix, quat_from_rotation
from gcs_hybrid.runlog.schema import CONTROL

DT = 1.0 / 64.0
N = 1920
MAX_THRUST_N = 1.37
MAX_RATE_RAD_S = np.radians([200.0, 200.0, 300.0])
LINK_T0_US = 1_700_000_000_000_000  #: the tlog's first record [us since the Unix epoch]
LINK_DROPPED = (30, 31, 32, 150, 190)  #: vehicle frames counted in seq but not logged
LINK_VEHICLE_FRAMES = 2 * 101 + 3  #: ATTITUDE + LOCAL_POSITION_NED at 50 Hz, HEARTBEAT 1 Hz
LINK_ATTITUDE_FRAMES = 101 - 3  #: frames 31, 150, 190 of the vehicle's stream are ATTITUDE
LINK_POSITION_FRAMES = 101 - 2  #: frames 30, 32 are LOCAL_POSITION_NED
LINK_SETPOINTS = 101  #: SET_ATTITUDE_TARGET from the ground station at 50 Hz


@dataclass
class SyntheticRun:
    path: Path
    table: dict[str, np.ndarray]


def _error(t: np.ndarray) -> np.ndarray:
    k = np.arange(len(t))
    e = np.zeros((len(t), 3))
    e[t < 4.0] = (0.5, 0.0, 0.0)
    e[(t >= 4.0) & (t < 10.0)] = (0.0625, -0.03125, 0.0)
    e[k == 384] = (0.0, 0.125, 0.0)
    late = t >= 10.0
    cycle = (k - 640) % 4
    e[late, 0] = np.array([0.03125, -0.0625, 0.0, 0.0])[cycle[late]]
    e[late, 1] = np.array([0.0, 0.0, 0.015625, -0.015625])[cycle[late]]
    e[late, 2] = -0.0078125
    return e


def control_table(h0: int = 1) -> dict[str, np.ndarray]:
    """The control.csv columns of the synthetic run."""
    k = np.arange(N)
    t = k * DT
    c = {name: np.zeros(N) for name in CONTROL.columns}
    c["t"] = t
    pd = np.stack([np.round(1024 * np.sin(t)) / 1024, np.round(1024 * np.cos(t)) / 1024,
                   -np.ones(N)], axis=1)
    p = pd + _error(t)
    yaw = 0.5 * np.minimum(t, 10.0)
    roll, pitch = 0.1 * np.sin(2.0 * t), 0.05 * np.cos(3.0 * t)
    q = np.array([quat_from_rotation(euler_zyx_to_matrix(y, pt, r))
                  for y, pt, r in zip(yaw, pitch, roll, strict=True)])
    h = np.where((t >= 2.0) & (t < 3.0), -h0, h0).astype(float)
    thrust = np.full(N, 0.8)
    thrust[64:96] = MAX_THRUST_N
    thrust[96:112] = 0.0
    w_cmd = np.stack([0.2 * np.sin(t), 0.2 * np.cos(t), 0.1 * np.sin(0.5 * t)], axis=1)
    w_cmd[0:20, 0] = MAX_RATE_RAD_S[0]
    w_cmd[10:30, 1] = -MAX_RATE_RAD_S[1]
    w_cmd[-1, 2] = MAX_RATE_RAD_S[2]
    latency = np.where(k % 64 == 0, 2 * DT, DT)
    for j, a in enumerate("xyz"):
        c[f"p_{a}"], c[f"pd_{a}"], c[f"w_cmd_{a}"] = p[:, j], pd[:, j], w_cmd[:, j]
        c[f"est_p_{a}"] = p[:, j]
        c[f"b1_{a}"] = 0.1 * (j + 1) * (1 - np.exp(-t / 3.0))
        c[f"b2_{a}"] = -0.05 * (j + 1) * (1 - np.exp(-t / 5.0))
        c[f"w_{a}"] = w_cmd[:, j]
    for j, a in enumerate("wxyz"):
        c[f"q_{a}"] = q[:, j]
    c["h"], c["eta1"] = h, h * np.minimum(1.0, 0.2 + t / 5.0)
    c["thrust_cmd_N"], c["thrust_N"] = thrust, thrust
    c["t_capture_s"], c["t_receive_s"], c["t_send_s"] = t - latency, t - latency / 2, t
    c["lyapunov"] = np.exp(-t)
    return c


EVENTS = [
    {"t": 0.0, "event": "mode", "mode": "OFFBOARD"},
    {"t": 0.0, "event": "phase", "phase": "takeoff"},
    {"t": 1.0, "event": "phase", "phase": "flight"},
    {"t": 2.0, "event": "jump", "h": -1, "eta1": -0.3},
    {"t": 3.0, "event": "jump", "h": 1, "eta1": -0.4},
    {"t": 5.0, "event": "rejected", "source": "mocap", "reason": "jump"},
    {"t": 5.5, "event": "rejected", "source": "mocap", "reason": "jump"},
    {"t": 7.0, "event": "rejected", "source": "mocap", "reason": "stale"},
    {"t": 12.0, "event": "warning", "message": "battery low"},
    {"t": 25.0, "event": "phase", "phase": "landing"},
    {"t": 26.0, "event": "failsafe", "kind": "mocap_lost", "action": "land"},
    {"t": 29.984375, "event": "phase", "phase": "end"},
]

SUMMARY_EXTRA = {"mocap_rate_hz": 100.0, "missed_frames": 3, "level": "full"}


def write_link_tlog(path: Path) -> None:
    """2 s of link: the vehicle (1:1) sends ATTITUDE and LOCAL_POSITION_NED at 50 Hz and a
    HEARTBEAT at 1 Hz (frames LINK_DROPPED of its stream are lost); the ground station (255:190)
    sends SET_ATTITUDE_TARGET at 50 Hz."""
    vehicle = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    records: list[tuple[int, bytes]] = []
    n_vehicle = 0

    def vehicle_frame(t_us: int, msg) -> None:
        nonlocal n_vehicle
        frame = msg.pack(vehicle)
        vehicle.seq = (vehicle.seq + 1) % 256
        if n_vehicle not in LINK_DROPPED:
            records.append((t_us, frame))
        n_vehicle += 1

    for i in range(101):
        t_us = LINK_T0_US + 20_000 * i
        tb = 20 * i
        if i % 50 == 0:
            vehicle_frame(t_us, mavlink.MAVLink_heartbeat_message(2, 3, 217, 4, 4, 3))
        vehicle_frame(t_us, mavlink.MAVLink_attitude_message(tb, 0.1, -0.05, 0.01 * i, 0, 0, 0))
        vehicle_frame(t_us + 1000, mavlink.MAVLink_local_position_ned_message(
            tb, 0.01 * i, 1.0, -1.0, 0.5, 0.0, 0.0))
        sp = mavlink.MAVLink_set_attitude_target_message(
            tb, 1, 1, 0, [1.0, 0.0, 0.0, 0.0], 0.1, -0.1, 0.0, 0.55)
        records.append((t_us + 2000, sp.pack(gcs)))
        gcs.seq = (gcs.seq + 1) % 256
    with path.open("wb") as f:
        for t_us, frame in records:
            f.write(struct.pack(">Q", t_us) + frame)


def write_run(path: Path, h0: int = 1, tlog: bool = True) -> SyntheticRun:
    """The synthetic run directory at ``path``: config.yaml (the base config with h0),
    control.csv (``%.17g``: exact), events.jsonl, summary.json, and link.tlog if asked."""
    path.mkdir(parents=True)
    cfg = load_config("config/sitl.yaml", {"controller.h0": h0})
    (path / "config.yaml").write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
    table = control_table(h0)
    np.savetxt(path / "control.csv", np.stack([table[c] for c in CONTROL.columns], axis=1),
               delimiter=",", header=",".join(CONTROL.columns), comments="", fmt="%.17g")
    events = [dict(e) for e in EVENTS]
    for e in events:
        if e["event"] == "jump":
            e["h"] *= h0
    (path / "events.jsonl").write_text("".join(json.dumps(e) + "\n" for e in events))
    summary = {"h0": h0, "duration_s": table["t"][-1], **SUMMARY_EXTRA}
    (path / "summary.json").write_text(json.dumps(summary))
    if tlog:
        write_link_tlog(path / "link.tlog")
    return SyntheticRun(path, table)
