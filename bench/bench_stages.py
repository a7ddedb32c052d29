"""The ground station's hot path stage by stage, each call timed on the states of a lockstep
flight (for :mod:`bench.bench_ratios`, which shows each as a ratio to the kernel call):

- decode: one ATT_POS_MOCAP datagram (the flight's true pose) read to a frame
  (:class:`~gcs_hybrid.mocap.mavlink_poses.MavlinkPoses`: parse, conversion, gate);
- filter: the Kalman filter's update on it (``kf_update``);
- predict: the pose predicted to when the command acts
  (:meth:`~gcs_hybrid.estimation.command_history.CommandHistory.predict`, the control step's);
- (the control step runs here, untimed: :func:`bench.bench_ratios.control_step_times` times
  it);
- row/log: the step's control.csv row written (``CsvWriter.row``: the text of the row, kept in
  memory and flushed as the flight's log does, to a temporary file);
- encode: the setpoint of its command as the flight's uplink makes it (``Uplink.setpoint``:
  clamp, thrust map, SET_ATTITUDE_TARGET packed to bytes);
- send: that datagram written to a local UDP socket (``socket.send``).
"""

from __future__ import annotations

import socket
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.clock.arrival import Arrivals, Datagram
from gcs_hybrid.config import Config
from gcs_hybrid.estimation.kalman import kf_init, kf_update
from gcs_hybrid.flight.control_step import ControlStep
from gcs_hybrid.flight.uplink import Uplink
from gcs_hybrid.mavlink.frames import encode_frame
from gcs_hybrid.mocap.mavlink_poses import MavlinkPoses
from gcs_hybrid.reference.trajectory import reference_from_config
from gcs_hybrid.runlog.schema import CONTROL
from gcs_hybrid.runlog.writer import CsvWriter
from gcs_hybrid.sim.lockstep import SimResult

STAGES = ("decode", "filter", "predict", "row/log", "encode", "send")
STEP_DELAY_S = 1e-3  #: the replayed control step's setpoint leaves this long after its start


class _PackingLink:
    """What :class:`Uplink` uses of a link: ``mav`` and ``send`` (here: packed, the bytes
    kept in ``last``)."""

    def __init__(self, cfg: Config) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=cfg.link.source_system,
                                   srcComponent=cfg.link.source_component)
        self.last = b""

    def send(self, msg: mavlink.MAVLink_message) -> None:
        self.last = encode_frame(self.mav, msg, 0.0)


def _datagrams(cfg: Config, res: SimResult) -> list[bytes]:
    """The flight's true poses as ATT_POS_MOCAP datagrams of the configured sender."""
    system = cfg.mocap_input.system_id or cfg.link.target_system
    mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=1)
    t, p, q = res.column("t_receive_s"), res.quantity("p"), res.quantity("q")
    return [bytes(mav.att_pos_mocap_encode(int(t[i] * 1e6), q[i].tolist(), *p[i].tolist())
                  .pack(mav)) for i in range(len(t))]


def stage_times(cfg: Config, res: SimResult) -> dict[str, np.ndarray]:
    """Wall time [s] of each call of each of :data:`STAGES`, replayed on the flight ``res`` as
    the ground station's loop runs them on each frame (every frame fresh; a frame the gate
    rejects has its decode only)."""
    clock = time.perf_counter
    t, t_receive = res.column("t"), res.column("t_receive_s")
    poses = MavlinkPoses(cfg.mocap_input, cfg.mocap_input.system_id or cfg.link.target_system)
    host = cfg.mocap_input.source_hosts[0]
    link = _PackingLink(cfg)
    uplink = Uplink(SimpleNamespace(cfg=cfg, t=lambda: 0.0), link)
    sent_at = [0.0]
    step = ControlStep(cfg, uplink.setpoint, lambda: sent_at[0])
    step.hold(float(t[0]) - 1.0 / cfg.controller.rate_hz)
    ref = reference_from_config(cfg)
    out = {name: np.full(len(t), np.nan) for name in STAGES}
    kf = None
    with tempfile.TemporaryDirectory() as tmp, socket.socket(socket.AF_INET,
                                                             socket.SOCK_DGRAM) as rx, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        rx.bind(("127.0.0.1", 0))
        tx.connect(rx.getsockname())
        log = CsvWriter(Path(tmp) / "control.csv", CONTROL.columns, lambda: sent_at[0])
        for i, data in enumerate(_datagrams(cfg, res)):
            start = clock()
            frames = poses.read([Datagram(data, (host, 14550), None)],
                                Arrivals(float(t_receive[i])))
            out["decode"][i] = clock() - start
            if not frames:
                continue
            frame = frames[-1]
            start = clock()
            kf = (kf_init(frame.t_capture, frame.position, cfg.estimator) if kf is None
                  else kf_update(kf, frame.t_capture, frame.position, cfg.estimator))
            out["filter"][i] = clock() - start
            now = max(float(t[i]), frame.t_receive)
            t_act = step.act_time(now, None)[0]
            start = clock()
            step.history.predict(kf.position, kf.velocity, frame.rotation, frame.t_capture, t_act)
            out["predict"][i] = clock() - start
            sent_at[0] = now + STEP_DELAY_S
            result = step.step(0.0, now, frame, kf, frame, None, None, ref)
            start = clock()
            log.row(result.row)
            out["row/log"][i] = clock() - start
            thrust, rates = result.row[CONTROL.slot("thrust_cmd_N")], result.row[
                CONTROL.span("w_cmd")]
            start = clock()
            uplink.setpoint(thrust, rates)
            out["encode"][i] = clock() - start
            start = clock()
            tx.send(link.last)
            out["send"][i] = clock() - start
        log.close()
    return {name: times[~np.isnan(times)] for name, times in out.items()}
