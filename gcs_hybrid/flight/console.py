"""The one-line flight status, printed at ``flight.status_hz`` (pure formatting)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Status:
    phase: str
    t: float  #: flight time [s]
    error_m: float  #: position error norm [m]
    h: float  #: the hybrid law's h, +1 or -1; NaN for a law without one (the baselines)
    mocap_hz: float
    link_hz: float  #: messages per second from the vehicle
    loop_ms: float  #: frame received -> setpoint sent, median over the last second [ms]
    mode: str


def status_line(s: Status) -> str:
    h = f"{int(s.h):+d}" if math.isfinite(s.h) else " -"
    return (f"{s.phase:<9} t={s.t:6.1f}s  |e|={100 * s.error_m:6.1f}cm  h={h}  "
            f"mocap {s.mocap_hz:5.1f}Hz  link {s.link_hz:5.1f}msg/s  loop {s.loop_ms:5.2f}ms  "
            f"{s.mode}")
