"""The frame codec (gcs_hybrid.mavlink.codec) is pymavlink's, for every message of the dialect:
a frame read by the link's FrameReader gives the message ``MAVLink.decode`` gives (fields, raw
buffers, CRC, header), and an unsigned message is packed to the bytes of ``msg.pack(mav)``, its
packed attributes set alike. The oracle is pymavlink itself, on frames built here from random
payloads with pymavlink's own header, CRC and signature layout."""

from __future__ import annotations

import struct

from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.mavlink.codec import pack_unsigned
from gcs_hybrid.mavlink.frames import FrameReader, encode_frame

MESSAGES = sorted(mavlink.mavlink_map.values(), key=lambda cls: cls.id)


def _frame(cls: type, payload: bytes, seq: int, system: int, component: int,
           signature: bytes | None) -> bytes:
    """A MAVLink 2 frame of ``payload`` (trailing zeros cut, as a MAVLink 2 sender does)."""
    body = payload.rstrip(b"\x00") or payload[:1]
    header = mavlink.MAVLink_header(cls.id, 0 if signature is None else 1, 0, len(body), seq,
                                    system, component).pack()
    crc = mavlink.x25crc(header[1:] + body)
    crc.accumulate(struct.pack("B", cls.crc_extra))
    return header + body + struct.pack("<H", crc.crc) + (signature or b"")


@st.composite
def frames(draw: st.DrawFn) -> tuple[type, bytes]:
    cls = draw(st.sampled_from(MESSAGES))
    payload = draw(st.binary(min_size=cls.unpacker.size, max_size=cls.unpacker.size))
    signature = draw(st.none() | st.binary(min_size=13, max_size=13))
    ids = st.integers(0, 255)
    return cls, _frame(cls, payload, draw(ids), draw(ids), draw(ids), signature)


def _fields(msg: mavlink.MAVLink_message) -> list[str]:
    """Each field's repr (NaN equals NaN there)."""
    return [repr(getattr(msg, name)) for name in msg.get_fieldnames()]


def _header(msg: mavlink.MAVLink_message) -> tuple:
    h = msg.get_header()
    return h.msgId, h.incompat_flags, h.compat_flags, h.mlen, h.seq, h.srcSystem, h.srcComponent


def _packed(msg: mavlink.MAVLink_message) -> tuple:
    return (bytes(msg.get_msgbuf()), bytes(msg.get_payload()), msg.get_crc(), _header(msg),
            msg.get_signed())


@settings(max_examples=400, deadline=None)
@given(frames())
def test_a_frame_read_gives_pymavlinks_message(case: tuple[type, bytes]) -> None:
    cls, frame = case
    got = FrameReader().feed(frame, datagram=True)
    expected = mavlink.MAVLink(None).decode(bytearray(frame))
    assert got.bad_reason is None and len(got.messages) == 1
    msg = got.messages[0]
    assert type(msg) is cls is type(expected)
    assert _fields(msg) == _fields(expected)
    assert _packed(msg) == _packed(expected)


@settings(max_examples=400, deadline=None)
@given(frames(), st.integers(0, 255), st.integers(0, 255), st.integers(0, 255))
def test_an_unsigned_message_packs_to_pymavlinks_bytes(case: tuple[type, bytes], seq: int,
                                                       system: int, component: int) -> None:
    _, frame = case
    ours, theirs = (mavlink.MAVLink(None).decode(bytearray(frame)) for _ in range(2))
    mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    mav.seq = seq
    expected = bytes(theirs.pack(mav))
    packed = pack_unsigned(mav, ours)
    if "char" in type(ours).fieldtypes:  # packed from a raw copy: left to pymavlink
        assert packed is None
        return
    assert packed == expected
    assert _packed(ours) == _packed(theirs)
    assert mav.seq == seq  # the caller advances it (encode_frame)


def test_encode_frame_advances_the_sequence_and_packs_what_pymavlink_packs() -> None:
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    ref = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    for seq in range(300):
        msg = mavlink.MAVLink_statustext_message(4, b"x" * (seq % 50)) if seq % 7 == 0 else \
            mavlink.MAVLink_att_pos_mocap_message(seq, [1.0, 0.0, 0.0, 0.0], 0.1 * seq, 0.0,
                                                  -1.0, [float("nan")] + [0.0] * 20)
        expected = bytes(msg.pack(ref))
        ref.seq = (ref.seq + 1) % 256
        assert encode_frame(mav, msg, 0.0) == expected
        assert mav.seq == ref.seq
