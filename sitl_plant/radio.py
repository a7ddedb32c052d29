"""A SiK-class telemetry radio, one direction of a pair. Pure: times [s] are arguments.

A byte written to the sending radio's serial port goes through, in order:

1. the sender's serial line at ``baud`` (8N1: 10 bits a byte) into the radio's buffer of
   ``buffer_bytes``; what does not fit is dropped and counted (SiK's serial.c drops bytes when
   its receive buffer is full: 1850 bytes on the Si1000 radios);
2. an air packet: when the air is free, the radio takes the whole MAVLink frames waiting, up to
   ``packet_bytes`` (SiK's packet.c with MAVLINK=1: a frame's length is read from its header,
   a frame is never split unless it is longer than a packet; bytes that do not start a frame go
   as they are; a frame still arriving waits, at most its own serial time from its first byte);
3. the air, shared by the two directions (half duplex: SiK's time-division with yield, tdm.c,
   so one direction may use the time the other does not): see :class:`AirTiming`;
4. loss: the whole packet with probability ``loss`` (SiK resends nothing by default,
   OPPRESEND=0); else it reaches the other radio ``latency_s`` + U(0, ``jitter_s``) after its air
   time, never before the packet ahead of it (a radio link does not reorder);
5. the receiving radio's serial line at ``baud``.

The waits for a transmit window, its frequency hops and the radio's own processing are not
modelled one by one: ``latency_s`` and ``jitter_s`` stand for them.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

#: Bits on the serial line per byte: 8N1 (start, 8 data, stop).
BITS_PER_BYTE = 10
#: SiK's timer tick [s] (tdm.c counts in 16 us ticks).
_TICK_S = 16e-6
#: SiK's largest air packet [bytes] (radio.h MAX_PACKET_LENGTH) and its TDM trailer (tdm.c).
SIK_MAX_PACKET = 252
SIK_TRAILER = 4
#: MAVLink start bytes and frame overheads (header + 2-byte CRC around the payload; the
#: signature of a signed v2 frame).
_STX_V2, _STX_V1 = mavlink.PROTOCOL_MARKER_V2, mavlink.PROTOCOL_MARKER_V1
_V2_OVERHEAD, _V1_OVERHEAD = mavlink.HEADER_LEN_V2 + 2, mavlink.HEADER_LEN_V1 + 2
_V2_SIGNATURE = mavlink.MAVLINK_SIGNATURE_BLOCK_LEN
_V2_SIGNED_FLAG = mavlink.MAVLINK_IFLAG_SIGNED


@dataclass(frozen=True)
class AirTiming:
    """How long a packet occupies the air, from SiK's tdm.c (``tdm_init``).

    ``byte_s``: one byte at the air speed, ``ticks_per_byte`` = (8 + 8e6 / air_rate) / 16 + 1
    ticks; ``packet_s``: a packet's fixed cost (preamble, sync, header), ``packet_latency`` =
    13 ticks_per_byte + 13 ticks; golay ECC doubles the byte time and adds 4 bytes to it.
    A packet of n bytes takes packet_s + (n + 4) byte_s on the air and is followed by a gap of
    packet_s (``transmit_wait``); the transmit windows (three full packets) alternate with
    silences of 2 packet_s, so only ``window_share`` of the time carries packets.
    At 64 kbps (SiK's AIR_SPEED default) without ECC: 144 us a byte, 2.08 ms a packet, 248
    bytes of data a packet, 96.5% in windows: at most 5.9 kB/s of data, both directions together.
    """

    byte_s: float
    packet_s: float
    window_share: float
    max_data_bytes: int

    @classmethod
    def sik(cls, air_speed_kbps: float, ecc: bool = False) -> AirTiming:
        ticks_per_byte = math.floor((8 + 8000.0 / air_speed_kbps) / 16) + 1
        packet_ticks = (8 + 10 // 2) * ticks_per_byte + 13
        max_data = SIK_MAX_PACKET - SIK_TRAILER
        if ecc:
            max_data = SIK_MAX_PACKET // 2 - (6 + SIK_TRAILER)
            ticks_per_byte *= 2
            packet_ticks += 4 * ticks_per_byte
        window = 3 * (packet_ticks + max_data * ticks_per_byte)
        silence = 2 * packet_ticks
        return cls(ticks_per_byte * _TICK_S, packet_ticks * _TICK_S, window / (window + silence),
                   max_data)

    def airtime(self, n: int) -> float:
        """Time [s] an ``n``-byte packet keeps the air, its gap and its share of silence."""
        return (2 * self.packet_s + (n + SIK_TRAILER) * self.byte_s) / self.window_share


class Air:
    """The channel the two directions of a radio pair transmit on, one packet at a time.

    When it is free, the direction with the earliest packet ready goes; when both have one
    ready, the one that did not send last (SiK's windows alternate; a radio with nothing to
    send yields its window to the other).
    """

    def __init__(self, timing: AirTiming) -> None:
        self.timing = timing
        self.free_at = -math.inf  #: when the packet now on the air ends [s]
        self.radios: list[Radio] = []
        self._last: Radio | None = None

    def advance(self, t: float) -> None:
        """Send every packet the air can start by ``t``."""
        for radio in self.radios:
            radio.flush_partial(t)
        while True:
            best: tuple[tuple[float, bool], Radio] | None = None
            for radio in self.radios:
                ready = radio.ready_at()
                if ready is not None:
                    key = (max(self.free_at, ready), radio is self._last)
                    if best is None or key < best[0]:
                        best = (key, radio)
            if best is None or best[0][0] > t:
                return
            (start, _), radio = best
            self._last = radio
            self.free_at = start + self.timing.airtime(radio.transmit(start))


@dataclass
class RadioStats:
    """What one direction carried [bytes, packets]."""

    offered_bytes: int = 0
    overflow_bytes: int = 0  #: dropped: the sending radio's buffer was full
    packets: int = 0
    lost_packets: int = 0
    lost_bytes: int = 0
    delivered_bytes: int = 0  #: out of the receiving radio's serial port

    def as_dict(self) -> dict[str, int]:
        return dict(vars(self))


def frame_length(head: bytes) -> int | None:
    """The length of the MAVLink frame starting at ``head[0]`` (which is a start byte), read
    from its header as SiK does, or None while too little of the header has arrived."""
    if head[0] == _STX_V1:
        return head[1] + _V1_OVERHEAD if len(head) >= 2 else None
    if len(head) < 3:
        return None
    signed = head[2] & _V2_SIGNED_FLAG
    return head[1] + _V2_OVERHEAD + (_V2_SIGNATURE if signed else 0)


def _is_start(byte: int) -> bool:
    return byte in (_STX_V2, _STX_V1)


class Radio:
    """One direction: ``offer(t, data)`` at the sender, ``due(t)`` at the receiver.

    ``air`` is shared with the opposite direction (each radio joins it); ``rng`` draws loss and
    jitter. Calls come in time order, on either direction; a packet is formed when it gets the
    air, from the frames that have arrived by then.
    """

    def __init__(self, baud: int, air: Air, rng: np.random.Generator, packet_bytes: int,
                 buffer_bytes: int, latency_s: float = 0.0, jitter_s: float = 0.0,
                 loss: float = 0.0) -> None:
        self.byte_s = BITS_PER_BYTE / baud  #: one byte on either serial line [s]
        self.air, self._rng = air, rng
        air.radios.append(self)
        self.packet_bytes = min(packet_bytes, air.timing.max_data_bytes)
        self.buffer_bytes = buffer_bytes
        self.latency_s, self.jitter_s, self.loss = latency_s, jitter_s, loss
        self.stats = RadioStats()
        self._serial_free = -math.inf  # when the sender's serial line is idle again
        self._units: collections.deque[list] = collections.deque()  # [ready time, bytes]
        self._partial = bytearray()  # a frame still arriving (the stream's tail)
        self._partial_t0 = 0.0  # when its first byte began to arrive
        self._partial_deadline = math.inf  # SiK sends it as it is after its serial time
        self._buffered = 0  # bytes in the radio, not yet on the air
        self._out_free = -math.inf  # when the receiver's serial line is idle again
        self._flight: collections.deque[tuple[float, bytes]] = collections.deque()

    @property
    def buffered(self) -> int:
        """Bytes waiting in the sending radio (on its serial line or in its buffer)."""
        return self._buffered

    @property
    def empty(self) -> bool:
        """Nothing in the sending radio, on the air or on the receiver's serial line."""
        return not (self._units or self._partial or self._flight)

    def offer(self, t: float, data: bytes) -> None:
        """Bytes written to the sending radio's serial port at ``t``."""
        self.air.advance(t)
        self.stats.offered_bytes += len(data)
        room = max(0, self.buffer_bytes - self._buffered)
        if len(data) > room:
            self.stats.overflow_bytes += len(data) - room
            data = data[:room]
        if not data:
            return
        start = max(t, self._serial_free)
        self._serial_free = start + len(data) * self.byte_s
        self._buffered += len(data)
        self._frame(start, data)

    def due(self, t: float) -> list[tuple[float, bytes]]:
        """The packets out of the receiving radio's serial port by ``t``: (time, bytes), in
        order."""
        self.air.advance(t)
        out = []
        while self._flight and self._flight[0][0] <= t:
            out.append(self._flight.popleft())
            self.stats.delivered_bytes += len(out[-1][1])
        return out

    # -- inside ------------------------------------------------------------------------------

    def _frame(self, start: float, data: bytes) -> None:
        """Split the stream into units (whole frames, or bytes that start none) ready when
        their last byte has crossed the serial line (byte k of ``data`` at start + (k+1) b)."""
        stream = self._partial + data
        first = -len(self._partial)  # the index in data of stream[0]
        i = 0
        while i < len(stream):
            if not _is_start(stream[i]):
                j = i
                while j < len(stream) and not _is_start(stream[j]):
                    j += 1
                self._unit(start + (first + j) * self.byte_s, stream[i:j])
                i = j
                continue
            n = frame_length(stream[i:i + 3])
            if n is None or i + n > len(stream):
                if i > 0 or not self._partial:
                    self._partial_t0 = start + (first + i) * self.byte_s
                need = n if n is not None else _V2_OVERHEAD
                self._partial_deadline = self._partial_t0 + need * self.byte_s
                self._partial = bytearray(stream[i:])
                return
            self._unit(start + (first + i + n) * self.byte_s, stream[i:i + n])
            i += n
        self._partial = bytearray()
        self._partial_deadline = math.inf

    def _unit(self, ready: float, data: bytes) -> None:
        self._units.append([ready, bytes(data)])

    def flush_partial(self, t: float) -> None:
        """A frame that has not completed within its serial time goes as it is (SiK)."""
        if self._partial and self._partial_deadline <= t:
            self._unit(self._partial_deadline, self._partial)
            self._partial = bytearray()
            self._partial_deadline = math.inf

    def ready_at(self) -> float | None:
        """When the next packet's first frame is in the radio (None: nothing waits)."""
        return self._units[0][0] if self._units else None

    def transmit(self, start: float) -> int:
        """Put the next packet on the air at ``start``; its size."""
        packet = self._take(start)
        self._buffered -= len(packet)
        self._deliver(start + self.air.timing.airtime(len(packet)), packet)
        return len(packet)

    def _take(self, start: float) -> bytes:
        """The units ready by ``start`` that fit one packet (a longer unit is split)."""
        head = self._units[0]
        if len(head[1]) >= self.packet_bytes:
            packet, head[1] = head[1][:self.packet_bytes], head[1][self.packet_bytes:]
            if not head[1]:
                self._units.popleft()
            return packet
        parts = []
        size = 0
        while self._units and self._units[0][0] <= start \
                and size + len(self._units[0][1]) <= self.packet_bytes:
            unit = self._units.popleft()[1]
            parts.append(unit)
            size += len(unit)
        return b"".join(parts)

    def _deliver(self, air_end: float, packet: bytes) -> None:
        self.stats.packets += 1
        if self.loss > 0 and self._rng.random() < self.loss:
            self.stats.lost_packets += 1
            self.stats.lost_bytes += len(packet)
            return
        jitter = self.jitter_s * self._rng.random() if self.jitter_s > 0 else 0.0
        arrive = air_end + self.latency_s + jitter
        self._out_free = max(arrive, self._out_free) + len(packet) * self.byte_s
        self._flight.append((self._out_free, packet))
