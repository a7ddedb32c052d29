"""What crossed the link, counted: messages by type each way, frames rejected by reason, bytes."""

from __future__ import annotations

import collections
from dataclasses import dataclass, field


@dataclass
class LinkStats:
    """Counts of what crossed the link."""

    received: collections.Counter = field(default_factory=collections.Counter)
    sent: collections.Counter = field(default_factory=collections.Counter)
    #: Frames rejected, by reason (the frame reader's, ``frame_cap`` one per datagram cut short
    #: at a cap on frames; and, one per datagram dropped unread, ``other_address``: from another
    #: address than the locked peer, ``wakeup_cap``: read once a callback's frames were spent).
    rejected: collections.Counter = field(default_factory=collections.Counter)
    bytes_in: int = 0  #: bytes read from the link
    bytes_out: int = 0
    send_errors: int = 0  #: frames the OS refused to send

    @property
    def foreign(self) -> int:
        """Frames from another system than the target."""
        return self.rejected["foreign"]

    @property
    def bad(self) -> int:
        """Frames rejected for any other reason (framing, CRC, unknown id, signature, ...)."""
        return sum(self.rejected.values()) - self.foreign
