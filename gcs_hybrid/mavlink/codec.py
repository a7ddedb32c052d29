"""MAVLink 2 frames packed and unpacked as pymavlink does, for less: the bytes of
:func:`pack_unsigned` and the message of :func:`unpack_v2` are pymavlink's (``msg.pack(mav)``,
``MAVLink.decode``), field for field and attribute for attribute (tested against it on every
message of the dialect).

pymavlink's own ``_pack`` strips a payload's trailing zeros one byte at a time in Python and
parses its protocol version string on every call (ATT_POS_MOCAP, 80 zero bytes of covariance:
17 us); its ``decode`` parses the header and checks the CRC again after
:class:`~gcs_hybrid.mavlink.frames.FrameReader` has done both. In a SITL flight each side packs
or decodes some 27,000 frames. Only what these paths cover goes through them: unsigned MAVLink 2
out of messages without char fields; MAVLink 2 in, its header and CRC already checked. The rest
goes to pymavlink.
"""

from __future__ import annotations

import functools
import struct
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

#: magic, length, incompat flags, compat flags, seq, system, component, msgid (low 16, high 8).
V2_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")


@dataclass(frozen=True)
class _Layout:
    """Where a message type's fields sit in its payload: ``fields`` in wire order, each with its
    array length (0: a scalar); ``order``/``spans`` rebuild the fields in declaration order from
    the unpacked tuple as pymavlink's decode does (``spans`` None: no arrays)."""

    fields: tuple[tuple[str, int], ...]
    #: A message of this dialect without char fields (pymavlink packs those from a raw copy).
    packable: bool
    order: tuple[int, ...]
    spans: tuple[tuple[int, int], ...] | None


@functools.cache
def _layout(cls: Any) -> _Layout:
    """The layout of the message class ``cls`` (its class attributes, which pymavlink fixes)."""
    lengths = list(cls.lengths)
    spans = None if sum(lengths) == len(lengths) else tuple(
        (sum(lengths[:o]), lengths[o]) for o in cls.orders)
    return _Layout(tuple(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True)),
                   "char" not in cls.fieldtypes and mavlink.mavlink_map.get(cls.id) is cls,
                   tuple(cls.orders), spans)


def pack_unsigned(mav: Any, msg: mavlink.MAVLink_message) -> bytes | None:
    """``bytes(msg.pack(mav))`` for an unsigned MAVLink 2 ``mav`` (its sequence number, system
    and component), with the message's packed attributes set as pymavlink sets them; None where
    pymavlink must pack it (a message with char fields)."""
    cls = type(msg)
    layout = _layout(cls)
    if not layout.packable:
        return None
    values: list[Any] = []
    for name, length in layout.fields:
        value = getattr(msg, name)
        if length:
            values.extend(value[:length])
        else:
            values.append(value)
    payload = cls.unpacker.pack(*values)
    payload = payload[:max(len(payload.rstrip(b"\x00")), 1)]  # MAVLink 2: trailing zeros off
    msg_id = cls.id
    header = mavlink.MAVLink_header(msg_id, 0, 0, len(payload), mav.seq, mav.srcSystem,
                                    mav.srcComponent)
    body = V2_HEADER.pack(mavlink.PROTOCOL_MARKER_V2, len(payload), 0, 0, mav.seq,
                          mav.srcSystem, mav.srcComponent, msg_id & 0xFFFF, msg_id >> 16) + payload
    crc = mavlink.x25crc(body[1:] + bytes((cls.crc_extra,))).crc
    frame = body + _CRC.pack(crc)
    msg._payload, msg._header, msg._crc = payload, header, crc
    msg._msgbuf = bytearray(frame)
    return frame


def unpack_v2(msg_type: Any, frame: bytes, crc: int) -> mavlink.MAVLink_message:
    """The message of one whole MAVLink 2 ``frame`` of ``msg_type`` whose header and ``crc``
    were checked (signed or not), as ``MAVLink(None).decode`` gives it; MAVError if its fields
    do not make a message."""
    (_, length, incompat, compat, seq, system, component, low, high
     ) = V2_HEADER.unpack_from(frame)
    unpacker = msg_type.unpacker
    payload = frame[V2_HEADER.size:V2_HEADER.size + length]
    if length < unpacker.size:
        payload += bytes(unpacker.size - length)  # MAVLink 2's trailing zeros back
    t = unpacker.unpack(payload)
    layout = _layout(msg_type)
    if layout.spans is None:
        fields = [t[i] for i in layout.order]
    else:
        fields = [t[tip] if n == 1 or isinstance(t[tip], bytes) else list(t[tip:tip + n])
                  for tip, n in layout.spans]
    for i, value in enumerate(fields):
        if isinstance(value, bytes):
            fields[i] = value.rstrip(b"\x00")
    try:
        msg = msg_type(*fields)
    except Exception as exc:  # noqa: BLE001 - pymavlink's decode turns any failure into this
        raise mavlink.MAVError(f"Unable to instantiate MAVLink message of type {msg_type} : "
                               f"{exc}") from None
    msgbuf = bytearray(frame)
    trailer = 2 + (mavlink.MAVLINK_SIGNATURE_BLOCK_LEN
                   if incompat & mavlink.MAVLINK_IFLAG_SIGNED else 0)
    msg._signed = False  # pymavlink's decoder holds no key: it never calls a signature good
    msg._msgbuf = msgbuf
    msg._payload = msgbuf[6:-trailer]  # sic: pymavlink's offset, a MAVLink 1 header's length
    msg._crc = crc
    msg._header = mavlink.MAVLink_header(low | high << 16, incompat, compat, length, seq, system,
                                         component)
    return msg
