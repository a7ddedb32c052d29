"""Decoding one datagram of MAVLink (2 or 1) frames, accounting for every byte: the valid
messages and, if some bytes were not a valid frame, the first reason (``bad_signature``,
``bad_crc``, ``bad_length``, ``bad_bytes``, ``unknown_message``, ``truncated``). Used by the SITL
vehicle's link and the ground station's mocap input (each datagram is decoded on its own: a frame
never spans datagrams on MAVLink's UDP links)."""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from .signing import enable_signing


def _bad_data_reason(msg: mavlink.MAVLink_bad_data) -> str:
    text = str(msg.reason)
    if "signature" in text:
        return "bad_signature"
    if "CRC" in text:
        return "bad_crc"
    if "length" in text:
        return "bad_length"
    return "bad_bytes"


@dataclass(frozen=True)
class Datagram:
    """One received datagram, decoded: its valid messages and, if some bytes were not a valid
    frame, the reason."""

    messages: list[mavlink.MAVLink_message]
    bad_reason: str | None


def decode_datagram(data: bytes, signing_key: bytes | None = None) -> Datagram:
    """Decode all frames in ``data`` (MAVLink 2 or 1) with a fresh parser; with a signing key,
    unsigned and wrongly signed frames are rejected (``bad_signature``)."""
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    if signing_key is not None:
        enable_signing(parser, signing_key)
    messages = []
    bad: str | None = None
    for msg in parser.parse_buffer(data) or []:
        if isinstance(msg, mavlink.MAVLink_bad_data):
            bad = bad or _bad_data_reason(msg)
        elif isinstance(msg, mavlink.MAVLink_unknown):
            bad = bad or "unknown_message"
        else:
            messages.append(msg)
    if parser.buf_len() > 0:
        bad = bad or "truncated"
    return Datagram(messages, bad)
