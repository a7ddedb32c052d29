"""How many bytes wait unread in the kernel on a file descriptor: what the lockstep needs to know
that everything the vehicle sent before its TICK has arrived, before any of it is acted on.

A byte stream (the radio's pseudo-terminal, TCP) says so at once (FIONREAD). A UDP socket's
FIONREAD is the first datagram's size only, so its queue is walked without consuming it: peeks
from a peek offset (Linux's SO_PEEK_OFF, which UDP honours since Linux 4.12) that advances by one
datagram each, then the offset is switched off again. Loopback UDP from another process is not
delivered the instant ``sendto`` returns, and two sockets' datagrams not in the order sent.
"""

from __future__ import annotations

import fcntl
import socket
import struct
import termios

#: SO_PEEK_OFF on Linux (asm-generic/socket.h); the socket module does not always export it.
SO_PEEK_OFF = getattr(socket, "SO_PEEK_OFF", 42)
_INT = struct.Struct("i")
_PEEK_BYTES = 65535


def stream_bytes(fd: int) -> int:
    """Bytes waiting on a byte stream ``fd``."""
    return _INT.unpack(fcntl.ioctl(fd, termios.FIONREAD, b"\0" * _INT.size))[0]


def datagram_bytes(sock: socket.socket, at_least: int) -> int:
    """Payload bytes of the datagrams waiting on the UDP socket ``sock`` (non-blocking), counted
    until ``at_least`` is reached (the rest is not walked)."""
    sock.setsockopt(socket.SOL_SOCKET, SO_PEEK_OFF, 0)
    total = 0
    try:
        while total < at_least:
            try:
                total += len(sock.recv(_PEEK_BYTES, socket.MSG_PEEK | socket.MSG_DONTWAIT))
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:  # an ICMP error queued on the socket: not data
                continue
    finally:
        sock.setsockopt(socket.SOL_SOCKET, SO_PEEK_OFF, -1)
    return total
