"""The frame reader of a link: how many frames per second it drops on their header (foreign
HEARTBEATs, one per datagram, as a flood arrives), how many it rejects as random bytes, and how
many it decodes (the vehicle's telemetry), unsigned and signed.

``python -m bench.bench_link`` prints the rows.
"""

from __future__ import annotations

import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from bench.table import Row, print_table
from gcs_hybrid.mavlink.frames import FrameReader, encode_frame
from gcs_hybrid.mavlink.signing import enable_signing

N = 20_000
KEY = bytes(range(32))
WALL = 1.7e9  #: the wall time of the bench [s since the epoch]


def _rate(reader: FrameReader, datagrams: list[bytes], wall_s: float | None = None) -> float:
    """Datagrams per second through ``reader.feed``."""
    start = time.perf_counter()
    for data in datagrams:
        reader.feed(data, datagram=True, wall_s=wall_s)
    return len(datagrams) / (time.perf_counter() - start)


def _telemetry(key: bytes | None) -> list[bytes]:
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    if key is not None:
        enable_signing(mav, key, time.time())
        mav.signing.timestamp = 0
    msg = mavlink.MAVLink_attitude_message(10, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0)
    return [encode_frame(mav, msg, WALL + k * 1e-3) for k in range(N)]


def run() -> list[Row]:
    foreign = encode_frame(mavlink.MAVLink(None, srcSystem=42), mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 0, 3), WALL)
    rng = np.random.default_rng(1)
    random = [bytes(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8))
              for _ in range(N)]
    return [
        ("foreign frames dropped", _rate(FrameReader({1}), [foreign] * N), "frames/s",
         ">= 100000"),
        ("random datagrams rejected", _rate(FrameReader({1}), random), "datagrams/s",
         ">= 50000"),
        ("frames decoded", _rate(FrameReader({1}), _telemetry(None)), "frames/s", ">= 10000"),
        ("signed frames verified and decoded",
         _rate(FrameReader({1}, KEY), _telemetry(KEY), WALL + N * 1e-3), "frames/s", ">= 10000"),
    ]


if __name__ == "__main__":
    print_table(run(), "frame reader")
