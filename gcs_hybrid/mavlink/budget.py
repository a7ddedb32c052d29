"""Link budget: the bytes per second the configured rates need against a radio's capacity (pure).

MAVLink 2 frames: 10 header + payload + 2 CRC bytes (+ 13 with signing). Payloads are the largest
the message can have (MAVLink 2 trims trailing zeros, so real traffic is at most this). A radio
on 8N1 serial carries baud / 10 bytes per second, shared by both directions on the half-duplex
radios (SiK) used with small vehicles; the check compares uplink + measured downlink against
``budget_margin`` of it: over capacity refuses, over the margin warns.

The downlink is measured on the ground, where MAVLink 2 trims the zero body rates and
velocities off the vehicle's messages (ATTITUDE: 28 bytes on the floor, 40 in flight), so it is
counted by message at the largest frame each can have (:func:`downlink_Bps`), as the uplink is.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import Config
from gcs_hybrid.mavlink.endpoint import Kind

#: A MAVLink 2 frame's bytes around its payload: header and checksum (2 bytes).
_HEADER_CRC = mavlink.HEADER_LEN_V2 + 2
#: A MAVLink 2 payload's most bytes (for a message this dialect does not know).
_MAX_PAYLOAD = 255
TIMESYNC_HZ = 5.0


@dataclass(frozen=True)
class LinkBudget:
    """Bytes per second up (ground -> vehicle), down (measured), and the radio's capacity."""

    uplink_Bps: float
    downlink_Bps: float
    capacity_Bps: float | None  #: None: not a radio (no budget to check)
    margin: float

    @property
    def load(self) -> float | None:
        if self.capacity_Bps is None:
            return None
        return (self.uplink_Bps + self.downlink_Bps) / self.capacity_Bps

    @property
    def verdict(self) -> str:
        """'ok', 'warn' (over the margin) or 'refuse' (over capacity)."""
        load = self.load
        if load is None or load <= self.margin:
            return "ok"
        return "warn" if load <= 1.0 else "refuse"

    def text(self) -> str:
        need = f"{self.uplink_Bps:.0f} B/s up + {self.downlink_Bps:.0f} B/s down"
        if self.capacity_Bps is None:
            return f"link budget: {need} (not a radio link: no limit checked)"
        return (f"link budget: {need} = {100 * self.load:.0f}% of the radio's "
                f"{self.capacity_Bps:.0f} B/s (margin {100 * self.margin:.0f}%): {self.verdict}")


def frame_bytes(msg_type: str, signed: bool) -> int:
    """The largest frame of ``msg_type`` [bytes]: pymavlink's full payload, extensions included
    (the most a message this dialect does not know can have)."""
    cls = getattr(mavlink, f"MAVLink_{msg_type.lower()}_message", None)
    payload = cls.unpacker.size if cls is not None else _MAX_PAYLOAD
    return payload + _HEADER_CRC + (mavlink.MAVLINK_SIGNATURE_BLOCK_LEN if signed else 0)


def downlink_Bps(received: Mapping[str, int], seconds: float, signed: bool) -> float:
    """Bytes per second of the messages ``received`` (counts by type) over ``seconds``, each at
    its largest frame (pymavlink's full payload, extensions included)."""
    return sum(count * frame_bytes(name, signed) for name, count in received.items()) / seconds


def radio_baud(cfg: Config) -> int:
    """The radio's baud rate: ``link.radio_baud``, else a serial URL's, else 0 (no radio)."""
    if cfg.link.radio_baud > 0:
        return cfg.link.radio_baud
    endpoint = cfg.link.endpoint()
    return endpoint.baud if endpoint.kind is Kind.SERIAL else 0


def link_budget(cfg: Config, downlink_Bps: float = 0.0) -> LinkBudget:
    """The budget of the configured rates, with the measured downlink."""
    signed = cfg.link.signing_key_file is not None
    up = (frame_bytes("SET_ATTITUDE_TARGET", signed) * cfg.controller.rate_hz
          + frame_bytes("HEARTBEAT", signed) * cfg.link.heartbeat_hz
          + frame_bytes("TIMESYNC", signed) * TIMESYNC_HZ)
    if cfg.link.forward_mocap != "none":
        name = "ODOMETRY" if cfg.link.forward_mocap == "odometry" else "VISION_POSITION_ESTIMATE"
        up += frame_bytes(name, signed) * cfg.controller.rate_hz
    baud = radio_baud(cfg)
    return LinkBudget(up, downlink_Bps, baud / 10.0 if baud else None, cfg.link.budget_margin)
