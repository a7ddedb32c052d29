"""MAVLink 2 signing keys (shared by the ground station and the SITL vehicle)."""

from __future__ import annotations

import binascii
import time
from pathlib import Path
from typing import Any

#: Signing time stamps count 10 us units since 2015-01-01 (MAVLink 2 signing spec).
_EPOCH_2015 = 1420070400


class SigningKeyError(ValueError):
    """A key file that is missing or not a 32-byte key (one-line message naming the file)."""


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


def enable_signing(mav: Any, key: bytes, link_id: int = 0) -> None:
    """Sign everything ``mav`` (a pymavlink MAVLink object) sends, and make its parser reject
    unsigned or wrongly signed frames (they decode as BAD_DATA 'Invalid signature')."""
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = True
    mav.signing.allow_unsigned_callback = None
    mav.signing.link_id = link_id
    mav.signing.timestamp = int((max(time.time(), _EPOCH_2015) - _EPOCH_2015) * 1e5)
