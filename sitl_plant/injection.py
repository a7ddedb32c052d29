"""Datagrams injected at vehicle times (``plant.inject_file``): a bad radio's or a hostile peer's
traffic, replayed the same every run (in simulated time, at the same steps).

The file has one JSON object a line: ``{"t": s, "to": where, "hex": bytes}`` with ``to`` one of
``link`` (to the ground station's link, from the vehicle's link socket, as a bad radio's
garbage arrives from the peer's address), ``mocap`` (to the ground station's mocap port, from the
mocap socket) and ``vehicle`` (into the vehicle's own input, as if it had arrived on its link).
"""

from __future__ import annotations

import json
import math
from collections import deque
from dataclasses import dataclass
from pathlib import Path

from gcs_hybrid.errors import ConfigError

TARGETS = ("link", "mocap", "vehicle")


@dataclass(frozen=True)
class Injected:
    """One datagram: when [s, vehicle time], where (:data:`TARGETS`), its bytes."""

    t: float
    to: str
    data: bytes


def load_injection(path: str | Path) -> deque[Injected]:
    """The datagrams of ``path`` in time order; ConfigError naming the file and line if it is
    not such a file."""
    out = []
    try:
        lines = Path(path).read_text().splitlines()
    except OSError as exc:
        raise ConfigError(f"plant.inject_file: cannot read {path} ({exc.strerror})") from None
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            item = json.loads(line)
            injected = Injected(float(item["t"]), str(item["to"]), bytes.fromhex(item["hex"]))
        except (ValueError, KeyError, TypeError) as exc:
            raise ConfigError(f"plant.inject_file: {path}:{n}: expected "
                              f'{{"t": s, "to": {"|".join(TARGETS)}, "hex": bytes}} ({exc})'
                              ) from None
        if injected.to not in TARGETS:
            raise ConfigError(f"plant.inject_file: {path}:{n}: 'to' must be one of "
                              f"{', '.join(TARGETS)}, got {injected.to!r}")
        out.append(injected)
    return deque(sorted(out, key=lambda i: i.t))


class Injection:
    """The datagrams still to inject, released by time."""

    def __init__(self, path: str | Path | None) -> None:
        self._queue = deque() if path is None else load_injection(path)
        self.injected = dict.fromkeys(TARGETS, 0)

    def next_due(self) -> float:
        """The vehicle time [s] of the next datagram to inject (infinite: none left)."""
        return self._queue[0].t if self._queue else math.inf

    def due(self, t: float) -> list[Injected]:
        """Those due by vehicle time ``t`` [s] (counted in ``injected``), oldest first."""
        out = []
        while self._queue and self._queue[0].t <= t:
            item = self._queue.popleft()
            self.injected[item.to] += 1
            out.append(item)
        return out
