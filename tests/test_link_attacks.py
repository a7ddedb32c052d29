"""Hostile peers at both ends of the MAVLink link, on real loopback sockets: a flood of foreign
frames does not stall the ground station's loop (D1); spoofed source ports get no answer, and
do not become the vehicle when it falls silent unless the link is signed (D2, issue 19);
captured, unsigned and forged frames do not command the vehicle (D3, the SITL vehicle in
simulated time); a forged far-future stamp does not lock out the vehicle (D4); cut-short
datagrams do not swallow genuine ones (D6); bad data costs the vehicle no decoding (D9); unknown
message ids are not foreign (D11)."""

from __future__ import annotations

import asyncio
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.clock import Clock
from gcs_hybrid.config import LinkConfig, LinkFaultConfig
from gcs_hybrid.mavlink.endpoint import Endpoint, Kind
from gcs_hybrid.mavlink.frames import encode_frame
from gcs_hybrid.mavlink.link import MavlinkLink
from gcs_hybrid.mavlink.signing import enable_signing
from gcs_hybrid.mavlink.transport import MAX_REFUSED_ADDRESSES
from gcs_hybrid.runlog.tlog import TlogWriter
from sitl_plant.mavlink_io import UdpSocket, VehicleLink
from tests.sitl_support import LOOPBACK, GroundStation, free_udp_port, is_armed, plant_process

KEY = bytes(range(32))
#: Deadline of every wait for the other side [s] (loopback answers in well under 1 ms).
WAIT_S = 5.0
HEARTBEAT = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR,
                                              mavlink.MAV_AUTOPILOT_PX4, 0, 0, 0, 3)


def _frame(msg: mavlink.MAVLink_message, system: int = 1, key: bytes | None = None,
           stamp: int | None = None) -> bytes:
    """``msg`` as a MAVLink 2 frame from ``system`` (component 1), signed with ``key`` now
    (or stamped ``stamp``)."""
    mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=1)
    if key is not None:
        enable_signing(mav, key, time.time())
    if stamp is not None:
        mav.signing.timestamp = stamp
        return bytes(msg.pack(mav))
    return encode_frame(mav, msg, time.time())


def _socket() -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((LOOPBACK, 0))
    return sock


def _key_file(tmp_path: Path, key: bytes = KEY) -> Path:
    path = tmp_path / "key"
    path.write_text(key.hex())
    return path


def _udp_drops(port: int) -> int:
    """Datagrams the kernel dropped for a full receive buffer on loopback UDP ``port``."""
    local = f"0100007F:{port:04X}"
    for line in Path("/proc/net/udp").read_text().splitlines()[1:]:
        fields = line.split()
        if fields[1] == local:
            return int(fields[12])
    raise AssertionError(f"no UDP socket on {local}")


async def _until(condition: Callable[[], bool], what: str) -> None:
    end = time.monotonic() + WAIT_S
    while not condition():
        assert time.monotonic() < end, f"{what}: not within {WAIT_S} s"
        await asyncio.sleep(0.005)


def _gs_link(tmp_path: Path, clock: Callable[[], float] = time.monotonic,
             signed: bool = False, events: list | None = None) -> tuple[MavlinkLink, int]:
    """A ground station's udpin link on a free port (its port events appended to ``events``)."""
    port = free_udp_port()
    cfg = LinkConfig(url=f"udpin:{LOOPBACK}:{port}", heartbeat_hz=1.0,
                     signing_key_file=str(_key_file(tmp_path)) if signed else None)
    return MavlinkLink(cfg, TlogWriter(tmp_path / "link.tlog", clock),
                       Clock(clock, time.time() - time.monotonic()),
                       None if events is None else lambda kind, **data: events.append(data)), port


# -- the ground station -------------------------------------------------------------------------

FLOOD = """
import socket, sys, time
frame, port = bytes.fromhex(sys.argv[1]), int(sys.argv[2])
rate, n = float(sys.argv[3]), int(sys.argv[4])
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
t0, sent = time.monotonic(), 0
while sent < n:
    for _ in range(min(20, n - sent)):
        s.sendto(frame, ("127.0.0.1", port))
        sent += 1
    time.sleep(max(0.0, t0 + sent / rate - time.monotonic()))
print(sent)
"""
#: The flood: faster than the ground station can decode frames (pymavlink: ~40k/s here), so a
#: link that drains its socket in one callback never returns to the loop (1.1 s gaps measured).
FLOOD_RATE_HZ, FLOOD_S = 100_000, 2.0
#: The control task's period [s] and the longest gap allowed between its ticks under the flood.
TICK_S, MAX_GAP_S = 0.02, 0.1


# On the wall clock: what it measures is the loop's wall-time gaps under a real-time flood.
@pytest.mark.xdist_group("wallclock")
def test_a_flood_of_foreign_heartbeats_does_not_stall_the_loop(tmp_path) -> None:  # D1
    async def scenario() -> tuple[MavlinkLink, list[float], int, int, int]:
        link, port = _gs_link(tmp_path)
        link.start()
        vehicle = _socket()
        genuine = _frame(HEARTBEAT)
        vehicle.sendto(genuine, (LOOPBACK, port))
        await _until(lambda: link.stats.received["HEARTBEAT"] == 1, "the vehicle's HEARTBEAT")
        flood = subprocess.Popen(
            [sys.executable, "-c", FLOOD, _frame(HEARTBEAT, system=42).hex(), str(port),
             str(FLOOD_RATE_HZ), str(int(FLOOD_RATE_HZ * FLOOD_S))],
            stdout=subprocess.PIPE, text=True)
        gaps, last, sent = [], time.monotonic(), 1
        while flood.poll() is None:  # the control task: 50 Hz, a genuine frame per tick
            await asyncio.sleep(TICK_S)
            now = time.monotonic()
            gaps.append(now - last)
            last = now
            vehicle.sendto(genuine, (LOOPBACK, port))
            sent += 1
        flooded = int(flood.communicate(timeout=WAIT_S)[0])
        await _until(lambda: sum(link.stats.rejected.values()) + link.stats.received["HEARTBEAT"]
                     + _udp_drops(port) == flooded + sent, "every datagram read")
        drops = _udp_drops(port)
        await link.close()
        vehicle.close()
        return link, gaps, flooded, sent, drops

    link, gaps, flooded, sent, drops = asyncio.run(scenario())
    print(f"flood of {flooded} frames: longest gap of the 50 Hz task {1e3 * max(gaps):.1f} ms, "
          f"{drops} dropped by the kernel")
    assert max(gaps) < MAX_GAP_S
    # From another address than the vehicle's: dropped unread, each counted.
    assert link.stats.rejected == {"other_address": link.stats.rejected["other_address"]}
    assert link.stats.rejected["other_address"] >= flooded - drops
    assert link.stats.received == {"HEARTBEAT": link.stats.received["HEARTBEAT"]}
    assert link.stats.received["HEARTBEAT"] >= sent - drops
    # Only what was accepted and sent is in the tlog.
    assert link.tlog.frames == sum(link.stats.received.values()) + sum(link.stats.sent.values())


def test_spoofed_source_ports_get_no_answer_even_once_the_vehicle_is_silent(tmp_path) -> None:  # D2
    """Issue 19: after link.link_timeout_s of the vehicle's silence on an unsigned link, whoever
    sent a HEARTBEAT as system 1 became "the vehicle" (and the real one's datagrams were then
    dropped as other_address). The peer stays the vehicle heard first: the newcomer is refused
    and reported, and the vehicle, heard again, is answered."""
    now = [0.0]
    events: list[dict] = []

    async def scenario() -> MavlinkLink:
        link, port = _gs_link(tmp_path, clock=lambda: now[0], events=events)
        link.start()
        vehicle = _socket()
        vehicle.sendto(_frame(HEARTBEAT), (LOOPBACK, port))
        await _until(lambda: link.stats.received["HEARTBEAT"] == 1, "the vehicle's HEARTBEAT")
        spoofed = _frame(HEARTBEAT)  # system 1, as the vehicle
        seen = 1
        for _ in range(10):  # 2,000 source ports, 200 at a time
            ports = [_socket() for _ in range(200)]
            for sock in ports:
                sock.sendto(spoofed, (LOOPBACK, port))
            seen += len(ports)
            await _until(lambda s=seen: sum(link.stats.received.values()) + link.stats.bad
                         == s, "the spoofed HEARTBEATs read")
            link.send_heartbeat()
            vehicle.settimeout(WAIT_S)
            assert vehicle.recv(300)  # the vehicle hears the ground station ...
            for sock in ports:  # ... and nobody else does
                with pytest.raises(BlockingIOError):
                    sock.recv(300, socket.MSG_DONTWAIT)
                sock.close()
        assert link.stats.rejected["other_address"] == 2000
        assert link.stats.received["HEARTBEAT"] == 1
        # Silent for longer than link.link_timeout_s: a newcomer as system 1 is refused.
        now[0] += link.cfg.link_timeout_s + 0.1
        newcomer = _socket()
        for _ in range(3):
            newcomer.sendto(_frame(HEARTBEAT), (LOOPBACK, port))
        await _until(lambda: link.stats.rejected["other_address"] == 2003, "the newcomer read")
        assert link.peer == vehicle.getsockname() and link.stats.received["HEARTBEAT"] == 1
        link.send_heartbeat()
        with pytest.raises(TimeoutError):
            newcomer.settimeout(0.2)
            newcomer.recv(300)
        # The vehicle speaks again: heard and answered.
        vehicle.sendto(_frame(HEARTBEAT), (LOOPBACK, port))
        await _until(lambda: link.stats.received["HEARTBEAT"] == 2, "the vehicle heard again")
        link.send_heartbeat()
        assert vehicle.recv(300)
        await link.close()
        vehicle.close()
        newcomer.close()
        return link

    link = asyncio.run(scenario())
    # Reported: the first datagram of each of the first 16 spoofed ports, and the newcomer's
    # first one, a re-lock attempt (once).
    assert len(events) == MAX_REFUSED_ADDRESSES + 1
    assert all(e["state"] == "refused" and not e["relock_attempt"] for e in events[:-1])
    attempt = events[-1]
    assert attempt["relock_attempt"] and attempt["peer_silent_s"] > link.cfg.link_timeout_s
    assert tuple(attempt["peer"]) == link.peer


def test_on_a_signed_link_the_vehicle_may_come_back_from_a_new_address(tmp_path) -> None:
    """A signed frame proves the key: after the vehicle's silence, its signed HEARTBEAT from a
    new address (a bridge restarted, a new DHCP lease) moves the peer there; an unsigned one
    from a third address before it does not."""
    now = [0.0]
    events: list[dict] = []
    vehicle_mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    enable_signing(vehicle_mav, KEY, time.time())

    async def scenario() -> MavlinkLink:
        link, port = _gs_link(tmp_path, clock=lambda: now[0], signed=True, events=events)
        link.start()
        first, second, third = _socket(), _socket(), _socket()
        first.sendto(encode_frame(vehicle_mav, HEARTBEAT, time.time()), (LOOPBACK, port))
        await _until(lambda: link.stats.received["HEARTBEAT"] == 1, "the vehicle's HEARTBEAT")
        second.sendto(encode_frame(vehicle_mav, HEARTBEAT, time.time()), (LOOPBACK, port))
        await _until(lambda: link.stats.rejected["other_address"] == 1, "refused while heard")
        now[0] += link.cfg.link_timeout_s + 0.1
        third.sendto(_frame(HEARTBEAT), (LOOPBACK, port))  # unsigned
        await _until(lambda: link.stats.rejected["bad_signature"] == 1, "the unsigned one read")
        assert link.peer == first.getsockname()
        second.sendto(encode_frame(vehicle_mav, HEARTBEAT, time.time()), (LOOPBACK, port))
        await _until(lambda: link.stats.received["HEARTBEAT"] == 2, "the signed one read")
        assert link.peer == second.getsockname()
        for sock in (first, second, third):
            sock.close()
        await link.close()
        return link

    asyncio.run(scenario())
    assert [e["state"] for e in events] == ["refused", "relocked"]


def _from_the_vehicle(tmp_path: Path, datagrams: list[bytes], done: Callable[[MavlinkLink], bool],
                      what: str, signed: bool = False) -> MavlinkLink:
    """A ground-station link on the loop, sent ``datagrams`` from one socket (the vehicle's),
    once ``done(link)``."""
    async def scenario() -> MavlinkLink:
        link, port = _gs_link(tmp_path, signed=signed)
        link.start()
        vehicle = _socket()
        try:
            for data in datagrams:
                vehicle.sendto(data, (LOOPBACK, port))
            await _until(lambda: done(link), what)
        finally:
            await link.close()
            vehicle.close()
        return link

    return asyncio.run(scenario())


def test_a_forged_far_future_stamp_does_not_lock_out_the_vehicle(tmp_path) -> None:  # D4
    forged = _frame(HEARTBEAT, key=bytes(32), stamp=2**48 - 2)
    vehicle = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    enable_signing(vehicle, KEY, time.time())
    genuine = [encode_frame(vehicle, HEARTBEAT, time.time()) for _ in range(20)]
    link = _from_the_vehicle(tmp_path, [forged, *genuine],
                             lambda link: link.stats.received["HEARTBEAT"] == 20,
                             "the genuine HEARTBEATs", signed=True)
    assert link.stats.rejected == {"bad_signature": 1}


def test_datagrams_cut_short_do_not_swallow_the_genuine_ones_behind_them(tmp_path) -> None:  # D6
    attitude = _frame(mavlink.MAVLink_attitude_message(10, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0))
    link = _from_the_vehicle(tmp_path, [attitude[:15], attitude] * 100,
                             lambda link: link.stats.received["ATTITUDE"] == 100,
                             "every genuine ATTITUDE")
    assert link.stats.rejected == {"truncated": 100}


def test_unknown_message_ids_are_counted_as_such_and_not_logged(tmp_path) -> None:  # D11
    unknown = bytes((0xFD, 1, 0, 0, 0, 1, 1, 0xEF, 0xBE, 0x7F, 0, 0, 0))
    link = _from_the_vehicle(tmp_path, [unknown] * 10 + [_frame(HEARTBEAT)],
                             lambda link: link.stats.received["HEARTBEAT"] == 1,
                             "the vehicle's HEARTBEAT")
    assert link.stats.foreign == 0
    assert link.stats.rejected == {"unknown_message": 10}
    assert link.tlog.frames == 1 + sum(link.stats.sent.values())


# -- the vehicle --------------------------------------------------------------------------------

N_RANDOM = 10_000


def test_random_datagrams_cost_the_vehicle_no_message_objects(monkeypatch) -> None:  # D9
    built = [0]
    init = mavlink.MAVLink_message.__init__

    def counting_init(self, *args, **kwargs) -> None:
        built[0] += 1
        init(self, *args, **kwargs)

    rng = np.random.default_rng(9)
    datagrams = [bytes(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8))
                 for _ in range(N_RANDOM)]
    link = VehicleLink(UdpSocket(Endpoint(Kind.UDPIN, LOOPBACK, 0)), 1, LinkFaultConfig(),
                       None, lambda t: 1.7e9 + t)
    sender = _socket()
    handled: list[mavlink.MAVLink_message] = []
    monkeypatch.setattr(mavlink.MAVLink_message, "__init__", counting_init)
    try:
        for start in range(0, N_RANDOM, 100):  # well inside the socket's buffer
            for data in datagrams[start:start + 100]:
                sender.sendto(data, link.sock.local_address)
            while link.poll(0.0, lambda t, m: handled.append(m), max_datagrams=100):
                pass
    finally:
        sender.close()
        link.sock.close()
    assert link.counts.datagrams == link.counts.datagrams_rejected == N_RANDOM
    assert handled == [] and built[0] == 0


#: A third party's attempts, each sent this many times.
ATTEMPTS = 20


def test_captured_unsigned_and_forged_commands_do_not_move_a_signed_vehicle(tmp_path) -> None:  # D3
    """In simulated time. The third party's datagrams are not the ground station's: the vehicle
    reads them as they come (its lockstep waits for the ground station's bytes only)."""
    gcs = GroundStation()
    third = _socket()
    try:
        with plant_process(tmp_path, f"udpout:{LOOPBACK}:{gcs.port}",
                           f"plant.signing_key_file={_key_file(tmp_path)}",
                           "plant.start_on_floor=true", lockstep=gcs) as plant:
            enable_signing(gcs.mav, KEY, gcs.unix())
            gcs.wait_heartbeat()
            arm_msg = mavlink.MAVLink_command_long_message(
                1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0, 0, 0, 0, 0, 0, 0)
            arm = bytes(arm_msg.pack(gcs.mav))
            gcs.send_raw(arm)  # captured by the third party
            ack = gcs.wait_for(lambda m: m.get_type() == "COMMAND_ACK", WAIT_S)
            assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
            assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)[0] \
                == mavlink.MAV_RESULT_ACCEPTED
            setpoint_msg = mavlink.MAVLink_set_attitude_target_message(
                0, 1, 1, 128, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.9)
            setpoint = bytes(setpoint_msg.pack(gcs.mav))
            gcs.send_raw(setpoint)  # captured too (the vehicle, disarmed, ignores it)
            gcs.wait_for(lambda m: False, 2.0)  # 2 s of telemetry
            third.sendto(arm, gcs.peer)  # the captured ARM, 2 s later
            for msg, captured in ((arm_msg, arm), (setpoint_msg, setpoint)):
                for _ in range(ATTEMPTS):
                    third.sendto(_frame(msg, system=255), gcs.peer)  # unsigned
                    third.sendto(_frame(msg, system=255, key=bytes(32)), gcs.peer)  # forged
                    third.sendto(captured, gcs.peer)  # replayed
            gcs.send(mavlink.MAVLink_ping_message(7, 0, 0, 0))  # after all that: answered?
            assert gcs.wait_for(lambda m: m.get_type() == "PING" and m.time_usec == 7, WAIT_S)
            heartbeat = gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT", WAIT_S)
            assert heartbeat is not None and not is_armed(heartbeat)
        rejected = plant.counts["input"]["rejected"]
        assert rejected["replayed"] == 1 + 2 * ATTEMPTS
        assert rejected["bad_signature"] == 4 * ATTEMPTS
    finally:
        third.close()
        gcs.close()
