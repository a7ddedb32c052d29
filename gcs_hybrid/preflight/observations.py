"""What the dry-run window observed of the vehicle and the mocap: plain data, so that every check
is a pure function of it (hand-made in the tests). Times are the ground station's clock [s]."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from gcs_hybrid.mocap.pipeline import PoseFrame


@dataclass(frozen=True)
class HeartbeatSeen:
    """The vehicle's last HEARTBEAT: MAV_TYPE and MAV_AUTOPILOT (numbers), its mode's name, the
    armed flag, and how many came in the window."""

    type: int
    autopilot: int
    mode: str
    armed: bool
    count: int


@dataclass(frozen=True, eq=False)
class AttitudeSample:
    """One ATTITUDE of the vehicle at ``t`` [s, ground clock]: ZYX Euler angles [rad] of body
    FRD in NED and the body rates [rad/s, FRD]."""

    t: float
    roll: float
    pitch: float
    yaw: float
    rates: np.ndarray


@dataclass(frozen=True)
class LinkSeen:
    """The link over the window: the HEARTBEAT (None: none heard), the messages received by type
    over ``budget_s`` seconds after the first HEARTBEAT (the downlink of the budget), frames
    rejected by reason, whether signing is configured, and the TIMESYNC median round trip [s]
    (None: no answer) of ``exchanges`` round trips."""

    heartbeat: HeartbeatSeen | None
    received: Mapping[str, int]
    budget_s: float
    rejected: Mapping[str, int]
    signing: bool
    rtt_s: float | None
    exchanges: int


@dataclass(frozen=True)
class MocapSeen:
    """The mocap over the window: the frames accepted (oldest first) and the source's counts
    (``received`` = accepted + rejected; by reason; frames timed by the fallback)."""

    frames: tuple[PoseFrame, ...]
    received: int
    rejected: Mapping[str, int]
    time_fallbacks: int = 0


@dataclass(frozen=True)
class Observations:
    """Everything the checks judge: the link, the mocap, the vehicle's ATTITUDE samples, its
    battery voltage [V] (SYS_STATUS; None: not reported) and ArduPilot's GUID_OPTIONS (None:
    not read: PX4, or no answer)."""

    link: LinkSeen
    mocap: MocapSeen
    attitude: tuple[AttitudeSample, ...] = ()
    battery_v: float | None = None
    guid_options: float | None = None
