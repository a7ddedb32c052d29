"""MAVLink endpoint URLs, parsed once: ``udpin:HOST:PORT``, ``udpout:HOST:PORT``,
``tcp:HOST:PORT``, ``serial:PATH:BAUD``.

Config validation parses every URL with :func:`parse_endpoint` (a :class:`ConfigError` naming the
key and the forms expected); the code that opens a link takes the parsed :class:`Endpoint`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

from gcs_hybrid.errors import ConfigError

#: Highest UDP / TCP port.
MAX_PORT = 65535
#: Receive buffer asked of the OS for the UDP sockets that take a stream (mocap, the vehicle's
#: link) [bytes]: a process starved of CPU for a moment keeps what arrived meanwhile instead of
#: the OS dropping it (Linux caps the request at net.core.rmem_max).
UDP_RCVBUF_BYTES = 1 << 22


class Kind(Enum):
    """How an endpoint is reached."""

    UDPIN = "udpin"  #: bind HOST:PORT, reply to the last sender (port 0: any free port)
    UDPOUT = "udpout"  #: send to HOST:PORT, take replies on the same socket
    TCP = "tcp"  #: connect to HOST:PORT
    SERIAL = "serial"  #: a serial device (or pseudo-terminal) at PATH, at BAUD


@dataclass(frozen=True)
class Endpoint:
    """A parsed endpoint URL: ``host``, ``port`` for UDP / TCP; ``device``, ``baud`` for serial."""

    kind: Kind
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    @classmethod
    def serial(cls, device: str, baud: int) -> Endpoint:
        return cls(Kind.SERIAL, device=device, baud=baud)

    def __str__(self) -> str:
        """The URL (what :func:`parse_endpoint` parses back to this endpoint)."""
        if self.kind is Kind.SERIAL:
            return f"serial:{self.device}:{self.baud}"
        return f"{self.kind.value}:{self.host}:{self.port}"


_FORMS = {Kind.UDPIN: "'udpin:HOST:PORT'", Kind.UDPOUT: "'udpout:HOST:PORT'",
          Kind.TCP: "'tcp:HOST:PORT'", Kind.SERIAL: "'serial:PATH:BAUD'"}


def _bounds(kind: Kind, bauds: tuple[int, int] | None) -> tuple[str, int, float]:
    """(name, low, high) of the number after the last colon: PORT, or BAUD for serial."""
    if kind is Kind.SERIAL:
        low, high = bauds or (1, math.inf)
        return "BAUD", low, high
    return "PORT", (0 if kind is Kind.UDPIN else 1), MAX_PORT


def _expected(kinds: Sequence[Kind], bauds: tuple[int, int] | None) -> str:
    """'FORM or FORM with PORT in [LOW, HIGH]; or FORM with ...': forms with one bound together."""
    groups: dict[str, list[str]] = {}
    for kind in kinds:
        name, low, high = _bounds(kind, bauds)
        bound = f"{name} > 0" if high == math.inf else f"{name} in [{low}, {high}]"
        groups.setdefault(bound, []).append(_FORMS[kind])
    return "; or ".join(f"{' or '.join(forms)} with {bound}" for bound, forms in groups.items())


def _number(text: str) -> int | None:
    return int(text) if text.isascii() and text.isdigit() else None


def parse_endpoint(url: str, key: str, kinds: Sequence[Kind] = tuple(Kind),
                   bauds: tuple[int, int] | None = None) -> Endpoint:
    """The endpoint of ``url``, one of ``kinds``; ``bauds``: the baud rates a serial one may
    have (inclusive; default any > 0). ConfigError naming ``key`` and the forms expected."""
    scheme, _, rest = url.partition(":")
    kind = next((k for k in kinds if k.value == scheme), None)
    head, _, tail = rest.rpartition(":")
    number = _number(tail)
    if kind is not None and head and number is not None:
        _, low, high = _bounds(kind, bauds)
        if low <= number <= high:
            if kind is Kind.SERIAL:
                return Endpoint.serial(head, number)
            return Endpoint(kind, host=head, port=number)
    raise ConfigError(f"{key}: expected {_expected([kind] if kind else kinds, bauds)}, "
                      f"got {url!r}")
