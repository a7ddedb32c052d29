"""The frame reader of a link: every valid frame from an accepted system comes out decoded and
equal to what was sent; every other run of bytes is counted once, under one reason; a byte stream
cut anywhere reads as the whole; a datagram is read up to its cap on frames and the rest skipped
unread, counted once, while a datagram as large as an Ethernet MTU is read whole; and with
signing, unsigned, forged, replayed and stale frames are rejected while a genuine sender is never
locked out (D3, D4, D6, D11)."""

from __future__ import annotations

import collections
import struct

from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.mavlink.frames import (
    MAX_FRAMES_PER_DATAGRAM,
    FrameReader,
    decode_datagram,
    encode_frame,
)
from gcs_hybrid.mavlink.signing import enable_signing, signing_time

SYSTEM = 1  #: the system the reader accepts
KEY = bytes(range(32))
WALL0 = 1.7e9  #: a wall time [s since the epoch]
START = (0xFD, 0xFE)

u8, u16, u32 = st.integers(0, 255), st.integers(0, 0xFFFF), st.integers(0, 2**32 - 1)
f32 = st.floats(width=32, allow_nan=False)
messages = st.one_of(
    st.builds(mavlink.MAVLink_heartbeat_message, u8, u8, u8, u32, u8, u8),
    st.builds(mavlink.MAVLink_attitude_message, u32, f32, f32, f32, f32, f32, f32),
    st.builds(mavlink.MAVLink_command_long_message, u8, u8, u16, u8, f32, f32, f32, f32, f32,
              f32, f32))


def _pack(msg: mavlink.MAVLink_message, system: int = SYSTEM, seq: int = 0,
          v1: bool = False) -> bytes:
    mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=1)
    mav.seq = seq
    return bytes(msg.pack(mav, force_mavlink1=v1))


def _clean_tail(frame: bytes) -> bool:
    """No start byte after the first: the reader resynchronises right after it."""
    return not any(b in START for b in frame[1:])


@st.composite
def valid(draw):
    msg = draw(messages)
    return "valid", _pack(msg, seq=draw(u8), v1=draw(st.booleans())), msg


@st.composite
def foreign(draw):
    return "foreign", _pack(draw(messages), system=draw(st.integers(2, 255))), None


@st.composite
def unknown(draw):
    """A well-formed MAVLink 2 frame from the accepted system with an id no dialect defines."""
    msg_id = draw(st.integers(0, 2**24 - 1).filter(lambda i: i not in mavlink.mavlink_map))
    payload = draw(st.binary(min_size=1, max_size=40))
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, 0, SYSTEM, 1,
                         msg_id & 0xFFFF, msg_id >> 16)
    return "unknown_message", header + payload + draw(st.binary(min_size=2, max_size=2)), None


@st.composite
def bad_crc(draw):
    frame = bytearray(_pack(draw(messages), seq=draw(u8)))
    frame[-1] ^= draw(st.integers(1, 255))
    return "broken", bytes(frame), None


@st.composite
def truncated(draw):
    frame = _pack(draw(messages), seq=draw(u8))
    return "broken", frame[:draw(st.integers(1, len(frame) - 1))], None


garbage = st.binary(min_size=1, max_size=40).map(
    lambda b: ("garbage", bytes(x - 2 if x in START else x for x in b), None))
whole = st.one_of(valid(), foreign(), unknown(), bad_crc().filter(lambda i: _clean_tail(i[1])),
                  garbage)
#: A datagram: items, a frame cut short only at its end (as a UDP datagram is cut).
datagrams = st.tuples(st.lists(whole, max_size=8),
                      st.one_of(st.none(), truncated().filter(lambda i: _clean_tail(i[1])))
                      ).map(lambda t: t[0] + ([t[1]] if t[1] else []))


def expected_rejections(items: list) -> collections.Counter:
    """One count per rejected unit: a frame skipped whole by its header, a broken frame with
    the bytes after it, a run of garbage not right behind a broken frame."""
    counts: collections.Counter = collections.Counter()
    skipping = False
    for kind, _, _ in items:
        if kind == "garbage":
            counts["bad_bytes"] += 0 if skipping else 1
            skipping = True
        elif kind == "broken":
            counts["broken"] += 1
            skipping = True
        else:
            if kind != "valid":
                counts[kind] += 1
            skipping = False
    return counts


def _broken(rejected: collections.Counter) -> collections.Counter:
    """``rejected`` with the reasons of a broken frame (CRC, truncated) summed as 'broken'."""
    out = collections.Counter({k: v for k, v in rejected.items()
                               if k not in ("bad_crc", "truncated")})
    out["broken"] = rejected["bad_crc"] + rejected["truncated"]
    return +out


@settings(max_examples=300, deadline=None)
@given(st.lists(datagrams, min_size=1, max_size=5))
def test_every_valid_frame_is_decoded_and_every_other_run_counted_once(grams) -> None:
    reader = FrameReader({SYSTEM})
    out = []
    for items in grams:
        out += reader.feed(b"".join(data for _, data, _ in items), datagram=True).messages
    sent = [msg for items in grams for kind, _, msg in items if kind == "valid"]
    assert out == sent
    assert reader.accepted == len(sent)
    expected = sum((expected_rejections(items) for items in grams), collections.Counter())
    assert _broken(reader.rejected) == +expected


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(whole, truncated()), max_size=12), st.data())
def test_a_byte_stream_cut_anywhere_reads_as_the_whole(items, data) -> None:
    # Zeros at the end complete every frame the stream has begun, in both readings.
    stream = b"".join(d for _, d, _ in items) + bytes(300)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=10)))
    whole_reader, stream_reader = FrameReader({SYSTEM}), FrameReader({SYSTEM})
    at_once = whole_reader.feed(stream, datagram=True).messages
    pieces = []
    for a, b in zip([0, *cuts], [*cuts, len(stream)], strict=True):
        pieces += stream_reader.feed(stream[a:b], datagram=False).messages
    assert pieces == at_once
    assert stream_reader.rejected == whole_reader.rejected
    assert stream_reader.pending == 0


def test_a_frame_cut_short_keeps_its_start_for_the_next_piece_of_a_stream() -> None:
    frame = _pack(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    reader = FrameReader({SYSTEM})
    assert reader.feed(frame[:7], datagram=False).messages == []
    assert reader.pending == 7
    assert len(reader.feed(frame[7:], datagram=False).messages) == 1
    assert reader.pending == 0 and not reader.rejected


def test_a_datagram_cut_short_does_not_swallow_the_next_one() -> None:  # D6
    frame = _pack(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    reader = FrameReader({SYSTEM})
    for _ in range(3):
        assert reader.feed(frame[:15], datagram=True).bad_reason == "truncated"
        assert len(reader.feed(frame, datagram=True).messages) == 1
    assert reader.rejected == {"truncated": 3}


def test_unknown_message_ids_are_not_foreign() -> None:  # D11
    header = struct.pack("<BBBBBBBHB", 0xFD, 1, 0, 0, 0, SYSTEM, 1, 0xBEEF, 0x7F)
    reader = FrameReader({SYSTEM})
    assert reader.feed(header + b"\0\0\0", datagram=True).bad_reason == "unknown_message"
    assert reader.rejected == {"unknown_message": 1}


# -- the cap on frames -------------------------------------------------------------------------

@settings(max_examples=300, deadline=None)
@given(datagrams, st.integers(1, 8))
def test_a_datagram_is_read_up_to_its_cap_and_the_rest_skipped_unread_counted_once(items, cap):
    reader = FrameReader({SYSTEM})
    got = reader.feed(b"".join(d for _, d, _ in items), datagram=True, max_frames=cap)
    # Every item but garbage (which holds no start byte) is one frame to read.
    frame_at = [i for i, (kind, _, _) in enumerate(items) if kind != "garbage"]
    read = items if len(frame_at) <= cap else items[:frame_at[cap]]
    assert got.messages == [msg for kind, _, msg in read if kind == "valid"]
    expected = expected_rejections(read)
    expected["frame_cap"] = int(len(read) < len(items))
    assert _broken(reader.rejected) == +expected
    assert got.frames == min(cap, len(frame_at))
    assert got.cut == (len(read) < len(items))


def _heartbeats(n: int, system: int = SYSTEM) -> list[bytes]:
    return [_pack(mavlink.MAVLink_heartbeat_message(6, 8, 0, k, 4, 3), system, seq=k % 256)
            for k in range(n)]


def test_a_64_kB_datagram_costs_the_cap_in_frames_whatever_it_holds() -> None:
    frames = _heartbeats(3119)  # 21 bytes each: 65,499 bytes
    reader = FrameReader({SYSTEM})
    got = reader.feed(b"".join(frames), datagram=True)
    assert [bytes(m.get_msgbuf()) for m in got.messages] == frames[:MAX_FRAMES_PER_DATAGRAM]
    assert reader.rejected == {"frame_cap": 1} and got.bad_reason == "frame_cap"
    # Frames skipped on their header count as read: the cap bounds the work, not the output.
    reader = FrameReader({SYSTEM})
    got = reader.feed(b"".join(_heartbeats(3119, system=42)), datagram=True)
    assert got.messages == [] and got.frames == MAX_FRAMES_PER_DATAGRAM
    assert reader.rejected == {"foreign": MAX_FRAMES_PER_DATAGRAM, "frame_cap": 1}
    # The next datagram is read afresh.
    assert len(reader.feed(frames[0], datagram=True).messages) == 1
    assert reader.rejected == {"foreign": MAX_FRAMES_PER_DATAGRAM, "frame_cap": 1}


def test_a_datagram_as_large_as_an_ethernet_mtu_is_read_whole() -> None:
    # The smallest MAVLink 2 frame: a payload of zeros is sent as one byte (13 bytes in all).
    smallest = _pack(mavlink.MAVLink_heartbeat_message(0, 0, 0, 0, 0, 0))
    assert len(smallest) == 13
    datagram = smallest * (1472 // len(smallest))  # 1,472 bytes: an MTU less IP and UDP headers
    reader = FrameReader({SYSTEM})
    got = reader.feed(datagram, datagram=True)
    assert len(got.messages) == 1472 // 13 and not got.cut and not reader.rejected


def test_a_stream_read_over_the_cap_is_cut_and_the_stream_picks_up_at_the_next_frame() -> None:
    frames = _heartbeats(10)
    reader = FrameReader({SYSTEM})
    piece = b"".join(frames[:6]) + frames[6][:9]  # six frames and the start of a seventh
    got = reader.feed(piece, datagram=False, max_frames=4)
    assert [bytes(m.get_msgbuf()) for m in got.messages] == frames[:4] and got.cut
    assert reader.pending == 0  # the cut frame is not kept
    # The next piece begins with the rest of the seventh frame: skipped, not counted again.
    assert not any(b in START for b in frames[6][9:])
    got = reader.feed(frames[6][9:] + b"".join(frames[7:]), datagram=False)
    assert [bytes(m.get_msgbuf()) for m in got.messages] == frames[7:]
    assert reader.rejected == {"frame_cap": 1}
def test_decode_datagram_reads_one_datagram_from_any_system() -> None:
    frames = [_pack(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3), system=s)
              for s in (1, 42)]
    got = decode_datagram(b"".join(frames))
    assert [m.get_srcSystem() for m in got.messages] == [1, 42] and got.bad_reason is None


# -- signing ------------------------------------------------------------------------------------

class Sender:
    """A signing sender (system 1) with a simulated wall clock [s since the epoch]."""

    def __init__(self, key: bytes = KEY, system: int = SYSTEM) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=1)
        enable_signing(self.mav, key, 0.0)  # its stamps follow the simulated clock alone

    def frame(self, wall_s: float, stamp: int | None = None) -> bytes:
        """A signed HEARTBEAT sent at ``wall_s``, stamped ``stamp`` if given."""
        msg = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
        if stamp is None:
            return encode_frame(self.mav, msg, wall_s)
        self.mav.signing.timestamp = stamp
        return bytes(msg.pack(self.mav))


def _feed(reader: FrameReader, frame: bytes, wall_s: float = WALL0) -> str | None:
    got = reader.feed(frame, datagram=True, wall_s=wall_s)
    return None if got.messages else got.bad_reason


def test_unsigned_forged_replayed_and_stale_frames_are_rejected_by_reason() -> None:
    reader = FrameReader({SYSTEM}, KEY)
    sender = Sender()
    genuine = sender.frame(WALL0)
    assert _feed(reader, _pack(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))) \
        == "bad_signature"
    assert _feed(reader, Sender(bytes(32)).frame(WALL0)) == "bad_signature"
    assert _feed(reader, genuine) is None
    assert _feed(reader, genuine) == "replayed"  # the same frame again
    assert _feed(reader, sender.frame(WALL0, signing_time(WALL0) - 1)) == "replayed"  # older
    assert _feed(reader, sender.frame(WALL0 + 0.01), WALL0 + 0.01) is None
    # A stream never seen before, from more than 60 s ago.
    old = Sender(system=SYSTEM)
    old.mav.srcComponent = 2
    assert _feed(reader, old.frame(WALL0 - 61.0, signing_time(WALL0 - 61.0))) \
        == "stale_timestamp"
    assert reader.rejected == {"bad_signature": 2, "replayed": 2, "stale_timestamp": 1}
    assert reader.accepted == 2


def test_a_forged_frame_stamped_near_the_end_of_time_does_not_lock_out_the_vehicle() -> None:  # D4
    reader = FrameReader({SYSTEM}, KEY)
    assert _feed(reader, Sender(bytes(32)).frame(WALL0, 2**48 - 2)) == "bad_signature"
    sender = Sender()
    for k in range(50):
        assert _feed(reader, sender.frame(WALL0 + 0.01 * k), WALL0 + 0.01 * k) is None


def test_a_sender_at_200_frames_per_second_stays_accepted_for_two_minutes() -> None:  # D3
    rate_hz, duration_s = 200, 120.0
    reader = FrameReader({SYSTEM}, KEY)
    sender = Sender()
    frame = b""
    for k in range(int(rate_hz * duration_s)):
        wall = WALL0 + k / rate_hz
        frame = sender.frame(wall)
        assert _feed(reader, frame, wall) is None, f"frame {k} rejected"
    # A receiver that meets the stream only now (restarted) takes it too: its stamps follow
    # the wall clock, not the frame count.
    assert _feed(FrameReader({SYSTEM}, KEY), frame, WALL0 + duration_s) is None
