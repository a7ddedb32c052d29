"""MAVLink 2 signing on receipt (``gcs_hybrid.mavlink.signing.SignedStreams``, behind every
signed link's FrameReader), as the signing spec (mavlink.io, "Message Signing") has it:

- the 13-byte signature block is link id (1 byte), time stamp (6 bytes, 10 us since 2015) and the
  signature, the first 6 bytes of SHA-256(key + header + payload + CRC + link id + time stamp):
  a frame whose signature differs in any one of its 6 bytes, or whose link id or time stamp was
  changed after signing, is refused (``bad_signature``);
- time stamps increase per stream, a stream being (system, component, link id): a stamp accepted
  on one link does not block an older, fresh stamp on another (a second radio, a Wi-Fi link
  lagging behind), and a (link, stamp) seen before is refused (``replayed``).
"""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as hst
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.mavlink.frames import FrameReader
from gcs_hybrid.mavlink.signing import SignedStreams, enable_signing, signing_time

KEY = bytes(range(1, 33))
WALL0 = 1.7e9  #: a wall time [s since the epoch]
NOW = signing_time(WALL0)
SYSTEM, COMPONENT = 1, 1
SIGNATURE, STAMP, LINK = slice(-6, None), slice(-12, -6), -13  #: in a signed frame


def _signed(link: int, stamp: int, system: int = SYSTEM, component: int = COMPONENT,
            key: bytes = KEY) -> bytes:
    """A HEARTBEAT from ``system``/``component`` signed on link ``link`` with time stamp
    ``stamp`` [10 us since 2015]."""
    mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    enable_signing(mav, key, WALL0, link_id=link)
    mav.signing.timestamp = stamp
    frame = bytes(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav))
    assert frame[LINK] == link and int.from_bytes(frame[STAMP], "little") == stamp
    return frame


def _check(streams: SignedStreams, frame: bytes, system: int = SYSTEM,
           component: int = COMPONENT) -> str | None:
    return streams.check(frame, system, component, NOW)


_links = hst.lists(hst.integers(0, 255), min_size=2, max_size=2, unique=True)
_lag = hst.integers(1, 59 * 100_000)  #: how far behind [10 us]: inside the 60 s window


@settings(max_examples=100, deadline=None)
@given(links=_links, lag=_lag)
def test_a_stamp_accepted_on_one_link_does_not_block_an_older_fresh_stamp_on_another(links, lag):
    a, b = links
    streams = SignedStreams(KEY)
    assert _check(streams, _signed(a, NOW)) is None
    assert _check(streams, _signed(b, NOW - lag)) is None  # B's own first frame
    assert _check(streams, _signed(b, NOW - lag + 1)) is None  # and its next
    assert _check(streams, _signed(a, NOW + 1)) is None


@settings(max_examples=100, deadline=None)
@given(links=_links, lag=_lag)
def test_a_replayed_link_and_stamp_is_refused_on_its_own_link(links, lag):
    a, b = links
    streams = SignedStreams(KEY)
    first_a, first_b = _signed(a, NOW), _signed(b, NOW - lag)
    assert _check(streams, first_a) is None and _check(streams, first_b) is None
    assert _check(streams, first_a) == "replayed"
    assert _check(streams, first_b) == "replayed"
    assert _check(streams, _signed(a, NOW - 1)) == "replayed"  # older than A's last
    assert _check(streams, _signed(b, NOW - lag - 1)) == "replayed"  # older than B's last
    # Replayed on the other link, a frame is re-signed or it is forged.
    moved = bytearray(first_a)
    moved[LINK] = b
    assert _check(streams, bytes(moved)) == "bad_signature"


def test_system_and_component_are_parts_of_the_stream_too():
    streams = SignedStreams(KEY)
    assert _check(streams, _signed(0, NOW)) is None
    other_component = _signed(0, NOW - 10, component=COMPONENT + 1)
    assert _check(streams, other_component, component=COMPONENT + 1) is None
    other_system = _signed(0, NOW - 10, system=SYSTEM + 1)
    assert _check(streams, other_system, system=SYSTEM + 1) is None
    assert _check(streams, other_component, component=COMPONENT + 1) == "replayed"


@settings(max_examples=60, deadline=None)
@given(link=hst.integers(0, 255), mask=hst.integers(1, 255))
def test_a_signature_differing_in_any_one_of_its_six_bytes_is_refused(link, mask):
    genuine = _signed(link, NOW)
    streams = SignedStreams(KEY)
    for i in range(6):
        forged = bytearray(genuine)
        forged[SIGNATURE.start + i] ^= mask
        assert _check(streams, bytes(forged)) == "bad_signature", f"signature byte {i}"
    assert _check(streams, genuine) is None  # nothing of the forgeries was kept


@settings(max_examples=60, deadline=None)
@given(link=hst.integers(0, 255), byte=hst.integers(0, 5), mask=hst.integers(1, 255))
def test_a_time_stamp_changed_after_signing_is_refused(link, byte, mask):
    forged = bytearray(_signed(link, NOW))
    forged[STAMP.start + byte] ^= mask
    assert _check(SignedStreams(KEY), bytes(forged)) == "bad_signature"


def test_a_signature_made_with_another_key_is_refused():
    assert _check(SignedStreams(KEY), _signed(0, NOW, key=bytes(32))) == "bad_signature"


def test_the_link_reader_keeps_the_streams_of_two_links_apart_and_refuses_a_flipped_byte():
    """The same, through a link's FrameReader: the CRC does not cover the signature block, so
    a flipped signature byte reaches the signature check and is counted as bad_signature."""
    reader = FrameReader({SYSTEM}, KEY)

    def feed(frame: bytes) -> str | None:
        got = reader.feed(frame, datagram=True, wall_s=WALL0)
        return None if got.messages else got.bad_reason

    assert feed(_signed(3, NOW)) is None
    assert feed(_signed(7, NOW - 100_000)) is None  # 1 s behind, on link 7
    assert feed(_signed(7, NOW - 100_000)) == "replayed"
    for i in range(6):
        forged = bytearray(_signed(3, NOW + 1 + i))
        forged[SIGNATURE.start + i] ^= 0x01
        assert feed(bytes(forged)) == "bad_signature", f"signature byte {i}"
    assert feed(_signed(3, NOW + 1)) is None
    assert reader.rejected == {"replayed": 1, "bad_signature": 6} and reader.accepted == 3
