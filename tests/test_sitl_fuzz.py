"""10,000 random and mutated datagrams sent at an armed vehicle in OFFBOARD (resting on the floor
under zero-thrust, zero-rate setpoints): no crash, every one counted as rejected, and the
vehicle neither moves nor changes its arming or mode. In simulated time (in lockstep: the vehicle
reads each burst from its socket at the time it was sent, and decodes it at its bounded pace, a
few frames a physics step, none dropped unread)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import PlantConfig
from sitl_plant.mavlink_io import FRAMES_PER_DATAGRAM, FRAMES_PER_POLL
from tests.fuzz import bad_datagrams
from tests.sitl_support import (
    LOOPBACK,
    PX4_OFFBOARD,
    GroundStation,
    Streamer,
    custom_mode,
    is_armed,
    plant_process,
)

N_FRAMES = 10_000
BURST = 200  # datagrams between PING barriers: well inside the vehicle's socket buffer
#: Deadline of each wait for the vehicle's answer (a PING, a 1 Hz HEARTBEAT) [s, vehicle time].
WAIT_S = 2.0
#: The vehicle's physics step [s].
STEP_S = 1.0 / PlantConfig().physics_rate_hz


def steps_to_read(datagrams: list[bytes], genuine: int) -> int:
    """At most how many physics steps the vehicle takes to read ``datagrams`` and then
    ``genuine`` one-frame datagrams: each costs it a frame at least, one per start byte at most
    (every frame read begins at one) and FRAMES_PER_DATAGRAM at most, and each step reads
    FRAMES_PER_POLL frames at least (or all that wait)."""
    frames = sum(max(1, min(FRAMES_PER_DATAGRAM, d.count(0xFD) + d.count(0xFE)))
                 for d in datagrams) + genuine
    return math.ceil(frames / FRAMES_PER_POLL)


def test_random_and_mutated_frames_are_counted_and_never_move_the_vehicle(tmp_path) -> None:
    frames = bad_datagrams(np.random.default_rng(3), N_FRAMES)
    gcs = GroundStation()
    try:
        with plant_process(tmp_path, f"udpout:{LOOPBACK}:{gcs.port}", lockstep=gcs) as plant:
            gcs.wait_heartbeat()
            stream = Streamer(gcs, lambda: ((0.0, 0.0, 0.0), 0.0))
            assert gcs.arm(tick=stream.tick) == mavlink.MAV_RESULT_ACCEPTED
            stream.run_for(1.2)
            assert gcs.set_mode(PX4_OFFBOARD, tick=stream.tick)[0] == mavlink.MAV_RESULT_ACCEPTED
            pings = 0
            for start in range(0, N_FRAMES, BURST):
                for data in frames[start:start + BURST]:
                    gcs.send_raw(data)
                stream.next = 0.0
                stream.tick()
                gcs.send(mavlink.MAVLink_ping_message(start, pings, 0, 0))
                pings += 1
                sent_at = gcs.now()
                reply = gcs.wait_for(lambda m, s=start: m.get_type() == "PING" and m.time_usec == s,
                                     WAIT_S, stream.tick)
                assert reply is not None, f"the vehicle stopped answering after {start} frames"
                # The burst and the setpoint and PING behind it, read at the vehicle's pace.
                burst = frames[start:start + BURST]
                assert gcs.now() - sent_at <= steps_to_read(burst, 2) * STEP_S + 1e-9
            stream.run_for(0.3)
            heartbeat = gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT", WAIT_S, stream.tick)
            assert heartbeat is not None, f"no HEARTBEAT within {WAIT_S} s"
            pos = gcs.latest["LOCAL_POSITION_NED"]
            att = gcs.latest["ATTITUDE"]
        assert plant.proc.returncode == 0, plant.output
        assert is_armed(heartbeat) and custom_mode(heartbeat) == (PX4_OFFBOARD, 0), (
            custom_mode(heartbeat), plant.counts["offboard_losses_s"], plant.counts["realtime"])
        assert (pos.x, pos.y, pos.z, pos.vx, pos.vy, pos.vz) == pytest.approx(
            (0.0, 1.0, 0.0, 0.0, 0.0, 0.0), abs=1e-9)
        assert (att.roll, att.pitch, att.yaw) == (0.0, 0.0, 0.0)
        counts = plant.counts["input"]
        assert counts["datagrams_rejected"] == N_FRAMES, counts
        assert sum(counts["rejected"].values()) == N_FRAMES
        assert "wakeup_cap" not in counts["rejected"]  # none dropped unread: each judged
        assert {"bad_crc", "truncated", "unsupported_type_mask", "non_finite", "other_target",
                "unknown_message", "unsupported_message"} <= set(counts["rejected"])
        assert counts["datagrams"] - counts["datagrams_rejected"] == counts["messages_accepted"]
    finally:
        gcs.close()
