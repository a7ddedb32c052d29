"""MAVLink frames in and out: one :class:`FrameReader` per link turns received bytes (MAVLink 2
or 1) into messages and counts everything else by reason; :func:`encode_frame` packs what a link
sends (signed, with wall-clock time stamps, when signing is on).

The reader scans the bytes itself and reads each frame's header with ``struct``: a frame from a
system that is not accepted (``foreign``) or with a message id no dialect defines
(``unknown_message``) is skipped whole on its header alone; only then are the CRC, the signature
and the payload checked and decoded (pymavlink's message, by :mod:`gcs_hybrid.mavlink.codec`
for MAVLink 2: pymavlink's decode would parse the header and check the CRC again). Done by
hand because pymavlink decodes (and its robust parser builds an object per bad byte) before any
system-id check: at 20k foreign frames/s that stalled the ground station's loop for 7.5 s, and
at 1.1k random frames/s the SITL vehicle missed 61% of its 1 kHz physics deadlines.

What is rejected is counted once per unit, under one reason: a run of bytes before a start byte
(``bad_bytes``); a frame skipped whole (``foreign``, ``unknown_message``, ``bad_signature``,
``replayed``, ``stale_timestamp``); a candidate frame that failed (``bad_flags``, ``bad_length``,
``bad_crc``, ``undecodable``, ``truncated``) together with the bytes after its start byte up to
the next start byte (the scan resumes right after a failed start byte, so a frame cut short does
not swallow the genuine frames behind it).

The work per feed is bounded: at most ``max_frames`` frames are read from it (every frame whose
header was read counts, accepted or not; by default :data:`MAX_FRAMES_PER_DATAGRAM`), and the
rest of it is skipped unread, in bulk, counted once as ``frame_cap`` (by datagram: one count per
feed cut, whatever it held). A 64 kB datagram holds 3,119 HEARTBEATs or 1,250 ATT_POS_MOCAP
frames: read whole, one cost the SITL vehicle 65 ms, the ground station's mocap port 60 ms.
"""

from __future__ import annotations

import collections
import re
import struct
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.mavlink.codec import V2_HEADER as _V2_HEADER
from gcs_hybrid.mavlink.codec import pack_unsigned, unpack_v2
from gcs_hybrid.mavlink.signing import SignedStreams, signing_time, stamp_outgoing

#: magic, length, seq, system, component, msgid.
_V1_HEADER = struct.Struct("<BBBBBB")
_CRC = struct.Struct("<H")
_STX = bytes((mavlink.PROTOCOL_MARKER_V2, mavlink.PROTOCOL_MARKER_V1))
_START = re.compile(b"[" + re.escape(_STX) + b"]")

#: Frames read from one datagram at most. Real senders put one frame in a datagram: PX4's
#: mavlink module sends from a one-packet buffer (``_network_buf[MAVLINK_MAX_PACKET_LEN]``),
#: mavlink-router and pymavlink (MAVProxy, this project) send each message on its own, and so
#: does a mocap forwarder. A bridge that packs a serial link's bytes into datagrams fills at
#: most an Ethernet MTU, 1,472 bytes of UDP payload: at most 113 MAVLink 2 frames of the
#: smallest kind (13 bytes, one payload byte). Only a flooder sends more.
MAX_FRAMES_PER_DATAGRAM = 128


@dataclass(frozen=True)
class Received:
    """What one feed of bytes gave: the valid messages and, if some bytes were rejected, the
    first reason; ``frames``: the frames read (accepted or not); ``cut``: whether the rest was
    skipped at the cap on frames (``frame_cap``)."""

    messages: list[mavlink.MAVLink_message]
    bad_reason: str | None
    frames: int = 0
    cut: bool = False


class FrameReader:
    """The frame reader of one link (its signing replay state lives here, for the link's life).

    ``systems``: the source system ids accepted (None: any). ``signing_key``: with a key, only
    frames correctly signed and newer than their stream's last are accepted. ``rejected`` counts
    by reason, ``accepted`` the messages returned.
    """

    def __init__(self, systems: set[int] | frozenset[int] | None = None,
                 signing_key: bytes | None = None) -> None:
        self.systems = None if systems is None else frozenset(systems)
        self.signing = None if signing_key is None else SignedStreams(signing_key)
        self.rejected: collections.Counter[str] = collections.Counter()
        self.accepted = 0
        self._decoder = mavlink.MAVLink(None)
        self._pending = b""  # stream mode: the start of a frame not yet complete
        self._skipping = False  # the bytes being skipped are already counted

    @property
    def pending(self) -> int:
        """Bytes held for the next feed (stream mode: an incomplete frame, < 281 bytes)."""
        return len(self._pending)

    def feed(self, data: bytes, *, datagram: bool, wall_s: float | None = None,
             max_frames: int = MAX_FRAMES_PER_DATAGRAM) -> Received:
        """The messages in ``data``, counting the rest. ``datagram``: ``data`` is one whole UDP
        datagram (a frame never spans datagrams: an incomplete frame is ``truncated``); else a
        piece of a byte stream (serial, TCP: an incomplete frame at the end waits for the next
        feed). ``wall_s`` [s since the epoch]: the wall time now, needed with signing.
        ``max_frames`` (>= 1): the frames read at most; what follows them is skipped unread and
        counted once, ``frame_cap`` (in a stream, with the frame left incomplete before it)."""
        if self.signing is not None and wall_s is None:
            raise ValueError("FrameReader.feed: a signed link needs wall_s (the wall time now)")
        now = 0 if wall_s is None else signing_time(wall_s)
        if datagram:
            buf, self._skipping = data, False
        else:
            buf, self._pending = self._pending + data, b""
        messages: list[mavlink.MAVLink_message] = []
        first: str | None = None
        pos, n, frames = 0, len(buf), 0
        while pos < n:
            if buf[pos] not in _STX:
                if not self._skipping:
                    self.rejected["bad_bytes"] += 1
                    first = first or "bad_bytes"
                    self._skipping = True
                found = _START.search(buf, pos)
                pos = n if found is None else found.start()
                continue
            if frames >= max_frames:
                self.rejected["frame_cap"] += 1
                # The bytes up to the next start byte (a stream's next feed) are the cut's.
                self._skipping = True
                return Received(messages, first or "frame_cap", frames, cut=True)
            frames += 1
            end, reason, msg = self._frame(buf, pos, now)
            if msg is not None:
                messages.append(msg)
                self.accepted += 1
                self._skipping = False
                pos = end
                continue
            if not reason:  # incomplete
                if not datagram:
                    self._pending = buf[pos:]
                    frames -= 1  # read again, whole, with the next feed
                    break
                reason = "truncated"
            self.rejected[reason] += 1
            first = first or reason
            if reason in _WHOLE:
                self._skipping = False
                pos = end
            else:
                self._skipping = True
                pos += 1
        return Received(messages, first, frames)

    def _frame(self, buf: bytes, pos: int, now: int
               ) -> tuple[int, str, mavlink.MAVLink_message | None]:
        """The frame starting at ``buf[pos]``: (its end, "", message) if accepted, (its end,
        reason, None) if skipped whole (``_WHOLE``), (0, reason, None) if it failed, (0, "",
        None) if ``buf`` ends before it does."""
        n = len(buf)
        if buf[pos] == mavlink.PROTOCOL_MARKER_V2:
            header_len = _V2_HEADER.size
            if n - pos < header_len:
                return 0, "", None
            _, length, incompat, _, _, system, component, low, high = _V2_HEADER.unpack_from(
                buf, pos)
            msg_id = low | high << 16
            if incompat & ~mavlink.MAVLINK_IFLAG_SIGNED:
                return 0, "bad_flags", None
            signed = bool(incompat)
        else:
            header_len = _V1_HEADER.size
            if n - pos < header_len:
                return 0, "", None
            _, length, _, system, component, msg_id = _V1_HEADER.unpack_from(buf, pos)
            signed = False
        crc_at = pos + header_len + length
        end = crc_at + 2 + (mavlink.MAVLINK_SIGNATURE_BLOCK_LEN if signed else 0)
        if end > n:
            return 0, "", None
        if self.systems is not None and system not in self.systems:
            return end, "foreign", None
        msg_type = mavlink.mavlink_map.get(msg_id)
        if msg_type is None:
            return end, "unknown_message", None
        if length > msg_type.unpacker.size:
            return 0, "bad_length", None
        crc = mavlink.x25crc(buf[pos + 1:crc_at] + bytes((msg_type.crc_extra,))).crc
        if crc != _CRC.unpack_from(buf, crc_at)[0]:
            return 0, "bad_crc", None
        if self.signing is not None:
            reason = (self.signing.check(memoryview(buf)[pos:end], system, component, now)
                      if signed else "bad_signature")
            if reason is not None:
                return end, reason, None
        try:
            if header_len == _V2_HEADER.size:  # pymavlink's decode, less what was checked here
                return end, "", unpack_v2(msg_type, buf[pos:end], crc)
            return end, "", self._decoder.decode(bytearray(buf[pos:end]))
        except mavlink.MAVError:
            return 0, "undecodable", None


#: Reasons for which a frame is skipped whole (its header was sound).
_WHOLE = frozenset({"foreign", "unknown_message", "bad_signature", "replayed", "stale_timestamp"})


def decode_datagram(data: bytes) -> Received:
    """The messages of one datagram of MAVLink (2 or 1) frames from any system, unsigned input
    (a one-datagram reader keeps no replay state: a signed link uses one :class:`FrameReader`
    for its life)."""
    return FrameReader().feed(data, datagram=True)


def encode_frame(mav: Any, msg: mavlink.MAVLink_message, wall_s: float) -> bytes:
    """``msg`` packed by ``mav`` (a pymavlink MAVLink object: its system, component, sequence
    number and signing) at wall time ``wall_s`` [s since the epoch]; the sequence advances."""
    frame = None
    if mav.signing.sign_outgoing:
        stamp_outgoing(mav, wall_s)
    else:
        frame = pack_unsigned(mav, msg)
    if frame is None:
        frame = bytes(msg.pack(mav))
    mav.seq = (mav.seq + 1) % 256
    return frame
