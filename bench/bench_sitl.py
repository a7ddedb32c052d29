"""Real-time quality of the SITL vehicle (``sitl-plant`` as a separate process).

For each mocap rate (100 and 500 Hz) the plant runs ``seconds`` (default 60) of wall time while
this process plays a ground station on the loopback (arms, streams 50 Hz SET_ATTITUDE_TARGET,
enters OFFBOARD; the vehicle rests on the floor at 0.3 thrust) and receives ATT_POS_MOCAP.
Reported: physics step deadline misses (a step starting more than one 1 ms period late) and the
worst lateness, from the plant's own counts; mocap stream rate, inter-arrival jitter (standard
deviation and worst deviation from the period) and the delivery delay beyond the configured
latency (p99, max; arrival minus time_usec, less its minimum).

``python -m bench.bench_sitl [--seconds S]`` prints the table.
"""

from __future__ import annotations

import argparse
import json
import select
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from bench.table import Row, print_table

LOOPBACK = "127.0.0.1"
SETPOINT_PERIOD_S = 0.02
THRUST = 0.3


def loopback_socket() -> socket.socket:
    """A non-blocking UDP socket on a free loopback port."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((LOOPBACK, 0))
    s.setblocking(False)
    return s


def _fly(rate_hz: float, seconds: float) -> tuple[dict, np.ndarray, np.ndarray]:
    """Run the plant for ``seconds``; (its counts, mocap arrival times [s, monotonic],
    their time_usec [s])."""
    gcs, mocap = loopback_socket(), loopback_socket()
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    parser = mavlink.MAVLink(None)
    with tempfile.TemporaryDirectory() as log_dir:
        proc = subprocess.Popen(
            [sys.executable, "-m", "sitl_plant", "--log-dir", log_dir,
             "--set", f"plant.mavlink_url=udpout:{LOOPBACK}:{gcs.getsockname()[1]}",
             "--set", f"plant.mocap_url=udpout:{LOOPBACK}:{mocap.getsockname()[1]}",
             "--set", f"mocap.rate_hz={rate_hz}"],
            stdout=subprocess.PIPE, text=True)
        arrivals: list[float] = []
        stamps: list[float] = []
        peer = None
        try:
            start = time.monotonic()
            end = start + seconds
            next_sp = start
            stage = "wait"
            while (now := time.monotonic()) < end:
                readable, _, _ = select.select([gcs, mocap], [], [], 0.002)
                for sock in readable:
                    while True:
                        try:
                            data, addr = sock.recvfrom(65535)
                        except BlockingIOError:
                            break
                        if sock is mocap:
                            arrivals.append(time.monotonic())
                            stamps.append(parser.decode(bytearray(data)).time_usec * 1e-6)
                        else:
                            peer = addr
                if peer is None:
                    continue
                if stage == "wait":
                    gcs.sendto(bytes(mavlink.MAVLink_command_long_message(
                        1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
                    ).pack(mav)), peer)
                    stage, armed_at = "armed", now
                if now >= next_sp:
                    gcs.sendto(bytes(mavlink.MAVLink_set_attitude_target_message(
                        0, 1, 1, 128, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, THRUST).pack(mav)),
                        peer)
                    next_sp += SETPOINT_PERIOD_S
                if stage == "armed" and now - armed_at > 1.2:
                    gcs.sendto(bytes(mavlink.MAVLink_command_long_message(
                        1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0,
                        mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0, 0, 0, 0, 0).pack(mav)),
                        peer)
                    stage = "offboard"
        finally:
            proc.send_signal(signal.SIGINT)
            out, _ = proc.communicate(timeout=10)
            gcs.close()
            mocap.close()
    line = next(x for x in out.splitlines() if x.startswith("sitl-plant: counts "))
    return json.loads(line.removeprefix("sitl-plant: counts ")), np.array(arrivals), \
        np.array(stamps)


def run(seconds: float = 60.0) -> Iterator[Row]:
    for rate in (100.0, 500.0):
        counts, arrivals, stamps = _fly(rate, seconds)
        rt = counts["realtime"]
        tag = f"mocap {rate:g} Hz run, {seconds:g} s"
        yield from [(f"{tag}: physics steps", float(rt["steps"]), ""),
                    (f"{tag}: physics deadline misses", float(rt["deadline_misses"]), ""),
                    (f"{tag}: physics worst lateness", float(rt["worst_lateness_ms"]), "ms"),
                    (f"{tag}: physics mean lateness", float(rt["mean_lateness_ms"]), "ms")]
        intervals = np.diff(arrivals)
        delay = (arrivals - stamps) - np.min(arrivals - stamps)
        yield from [(f"{tag}: mocap rate", (len(arrivals) - 1) / (arrivals[-1] - arrivals[0]),
                     "Hz"),
                    (f"{tag}: mocap inter-arrival std", float(np.std(intervals)) * 1e3, "ms"),
                    (f"{tag}: mocap worst |interval - period|",
                     float(np.max(np.abs(intervals - 1.0 / rate))) * 1e3, "ms"),
                    (f"{tag}: mocap extra delay p99", float(np.percentile(delay, 99)) * 1e3,
                     "ms"),
                    (f"{tag}: mocap extra delay max", float(np.max(delay)) * 1e3, "ms")]


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m bench.bench_sitl", description=__doc__)
    p.add_argument("--seconds", type=float, default=60.0, help="wall time per run [s]")
    print_table(run(p.parse_args(argv).seconds), "SITL vehicle in real time")


if __name__ == "__main__":
    main()
