"""10,000 random and mutated datagrams sent at an armed vehicle in OFFBOARD (resting on the floor
under zero-thrust, zero-rate setpoints): no crash, every one counted as rejected, and the
vehicle neither moves nor changes its arming or mode."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from tests.sitl_support import (
    LOOPBACK,
    PX4_OFFBOARD,
    GroundStation,
    Streamer,
    custom_mode,
    is_armed,
    plant_process,
)

#: Real-time flights run one at a time, on one worker (see pyproject.toml, [tool.pytest]).
pytestmark = pytest.mark.xdist_group("realtime")

N_FRAMES = 10_000
BURST = 200  # datagrams between PING barriers: well inside the vehicle's socket buffer
#: Deadline of each wait for the vehicle's answer (a PING, a 1 Hz HEARTBEAT) [s].
WAIT_S = 10.0


def _pack(msg: mavlink.MAVLink_message, src: int = 255) -> bytes:
    return bytes(msg.pack(mavlink.MAVLink(None, srcSystem=src, srcComponent=190)))


def _setpoint(target: int = 1, type_mask: int = 128, rates=(0.0, 0.0, 0.0), thrust=0.0) -> bytes:
    return _pack(mavlink.MAVLink_set_attitude_target_message(
        0, target, 1, type_mask, [1.0, 0.0, 0.0, 0.0], *rates, thrust))


def _unknown_message(rng: np.random.Generator) -> bytes:
    """A well-formed MAVLink 2 frame with a message id no dialect defines."""
    payload = bytes(rng.integers(0, 256, int(rng.integers(1, 40)), dtype=np.uint8))
    msg_id = int(rng.integers(50_000, 2**24))
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, 0, 255, 190,
                         msg_id & 0xFFFF, msg_id >> 16)
    return header + payload + bytes(rng.integers(0, 256, 2, dtype=np.uint8))


def bad_datagrams(rng: np.random.Generator, n: int) -> list[bytes]:
    """``n`` datagrams none of which a vehicle may act on."""
    valid = [_setpoint(rates=(3.0, -3.0, 5.0), thrust=0.9),
             _pack(mavlink.MAVLink_command_long_message(
                 1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0.0, 21196.0, 0, 0, 0, 0, 0))]
    bad_value = [math.nan, math.inf, -math.inf]
    out = []
    for _ in range(n):
        kind = int(rng.integers(0, 8))
        if kind == 0:  # random bytes
            out.append(bytes(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8)))
        elif kind == 1:  # a valid frame with 1-3 flipped bits (fails CRC or framing)
            frame = bytearray(valid[int(rng.integers(0, len(valid)))])
            for bit in rng.choice(len(frame) * 8, int(rng.integers(1, 4)), replace=False):
                frame[bit // 8] ^= 1 << (bit % 8)
            out.append(bytes(frame))
        elif kind == 2:  # a valid frame cut short
            frame = valid[int(rng.integers(0, len(valid)))]
            out.append(frame[:int(rng.integers(1, len(frame)))])
        elif kind == 3:  # an unsupported type_mask
            mask = int(rng.choice([m for m in range(256) if m != 128]))
            out.append(_setpoint(type_mask=mask, rates=(2.0, 2.0, 2.0), thrust=0.8))
        elif kind == 4:  # non-finite fields
            fields = [0.0, 0.0, 0.0, 0.5]
            fields[int(rng.integers(0, 4))] = bad_value[int(rng.integers(0, 3))]
            out.append(_setpoint(rates=tuple(fields[:3]), thrust=fields[3]))
        elif kind == 5:  # for another system
            target = int(rng.integers(2, 256))
            if rng.random() < 0.5:
                out.append(_setpoint(target=target, rates=(4.0, 0.0, 0.0), thrust=1.0))
            else:
                out.append(_pack(mavlink.MAVLink_command_long_message(
                    target, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0.0, 21196.0,
                    0, 0, 0, 0, 0)))
        elif kind == 6:
            out.append(_unknown_message(rng))
        else:  # known messages the vehicle does not take
            out.append(_pack(mavlink.MAVLink_param_request_list_message(1, 1)))
    return out


def test_random_and_mutated_frames_are_counted_and_never_move_the_vehicle(tmp_path) -> None:
    # Made first: making them takes longer than the vehicle's 1 s offboard-loss timeout.
    frames = bad_datagrams(np.random.default_rng(3), N_FRAMES)
    gcs = GroundStation()
    try:
        with plant_process(tmp_path, f"udpout:{LOOPBACK}:{gcs.port}") as plant:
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
                reply = gcs.wait_for(lambda m, s=start: m.get_type() == "PING" and m.time_usec == s,
                                     WAIT_S, stream.tick)
                assert reply is not None, f"the vehicle stopped answering after {start} frames"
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
        assert {"bad_crc", "truncated", "unsupported_type_mask", "non_finite", "other_target",
                "unknown_message", "unsupported_message"} <= set(counts["rejected"])
        assert counts["datagrams"] - counts["datagrams_rejected"] == counts["messages_accepted"]
    finally:
        gcs.close()
