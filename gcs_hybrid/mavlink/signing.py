"""MAVLink 2 signing (shared by the ground station and the SITL vehicle): keys, the time stamps
of what is sent, and the check of what is received (signature, then replay).

Signing time stamps count 10 us units since 2015-01-01 (MAVLink 2 signing spec). Senders stamp
each frame with max(last + 1, wall time now): pymavlink's own scheme (wall time once, then +1 per
frame) falls 1 s behind per second at 100 frames/s, and a receiver that meets the stream anew
(``NEW_STREAM_WINDOW``) drops everything after about a minute of flight.
"""

from __future__ import annotations

import binascii
import hashlib
import hmac
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.errors import SigningKeyError

#: 2015-01-01 00:00:00 UTC [s since the Unix epoch].
_EPOCH_2015 = 1420070400
#: Signing time stamp units per second (10 us).
_TICKS_PER_S = 100_000
#: How far behind the local signing time a stream never seen before may start (60 s, spec).
NEW_STREAM_WINDOW = 60 * _TICKS_PER_S


def read_signing_key(path: str | Path) -> bytes:
    """A 32-byte key from a file holding 32 raw bytes or 64 hex characters."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise SigningKeyError(f"signing key {path}: cannot read ({exc.strerror})") from None
    text = data.strip()
    if len(text) == 64:
        try:
            return binascii.unhexlify(text)
        except binascii.Error:
            pass
    if len(data) == 32:
        return data
    raise SigningKeyError(f"signing key {path}: expected 32 bytes or 64 hex characters, "
                          f"got {len(data)} bytes")


def signing_time(wall_s: float) -> int:
    """The signing time stamp [10 us since 2015] of wall time ``wall_s`` [s since the epoch]."""
    return int((max(wall_s, _EPOCH_2015) - _EPOCH_2015) * _TICKS_PER_S)


def enable_signing(mav: Any, key: bytes, wall_s: float, link_id: int = 0) -> None:
    """Sign everything ``mav`` (a pymavlink MAVLink object) sends, stamped from wall time
    ``wall_s`` [s since the epoch: the caller's clock's] on (call :func:`stamp_outgoing` before
    each frame to keep the stamps on that clock), and make pymavlink's own parser, where one is
    used, reject unsigned or wrongly signed frames."""
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = True
    mav.signing.allow_unsigned_callback = None
    mav.signing.link_id = link_id
    mav.signing.timestamp = signing_time(wall_s)


def stamp_outgoing(mav: Any, wall_s: float) -> None:
    """Before ``mav`` signs its next frame: its time stamp becomes max(last + 1, wall time
    ``wall_s`` [s since the epoch]) (pymavlink adds the 1 after each frame it signs)."""
    mav.signing.timestamp = max(mav.signing.timestamp, signing_time(wall_s))


@dataclass
class SignedStreams:
    """The receiving side of signing for one link: the key and, per stream (link id, system,
    component), the time stamp of its last accepted frame; the local signing time."""

    key: bytes
    last: dict[tuple[int, int, int], int] = field(default_factory=dict)
    local_time: int = 0  #: [10 us since 2015]: the newest of wall time and accepted stamps

    def check(self, frame: bytes | memoryview, system: int, component: int,
              now: int) -> str | None:
        """None if signed ``frame`` (a whole MAVLink 2 frame with its signature block) from
        ``system``/``component`` is genuine and new at signing time ``now`` [10 us since 2015],
        then its time stamp is kept; else the reason: ``bad_signature``, ``replayed`` (not newer
        than the stream's last frame) or ``stale_timestamp`` (a new stream more than 60 s behind
        the local time). The signature is checked first: nothing unverified is kept."""
        digest = hashlib.sha256(self.key)
        digest.update(frame[:-6])
        if not hmac.compare_digest(digest.digest()[:6], bytes(frame[-6:])):
            return "bad_signature"
        stamp = int.from_bytes(frame[-12:-6], "little")
        stream = (frame[-mavlink.MAVLINK_SIGNATURE_BLOCK_LEN], system, component)
        local = max(self.local_time, now)
        last = self.last.get(stream)
        if last is not None and stamp <= last:
            return "replayed"
        if last is None and stamp + NEW_STREAM_WINDOW < local:
            return "stale_timestamp"
        self.last[stream] = stamp
        self.local_time = max(local, stamp)
        return None
