"""Every MAVLink URL is parsed by one parser: what it formats it parses back, and what it cannot
parse is a ConfigError naming the key and the forms expected."""

from __future__ import annotations

import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from gcs_hybrid.config import ConfigError, config_from_dict
from gcs_hybrid.mavlink.endpoint import MAX_PORT, Endpoint, Kind, parse_endpoint

_TEXT = st.text(st.characters(blacklist_categories=("Cs",)), min_size=1)
_NETWORK = st.builds(Endpoint, st.sampled_from([Kind.UDPIN, Kind.UDPOUT, Kind.TCP]),
                     host=_TEXT, port=st.integers(1, MAX_PORT))
_SERIAL = st.builds(Endpoint.serial, _TEXT, st.integers(1, 10**7))
_NOT_A_PORT = st.text().filter(lambda p: ":" not in p and not (p.isascii() and p.isdigit()))


@given(st.one_of(_NETWORK, _SERIAL))
def test_a_formatted_endpoint_parses_back_to_itself(endpoint: Endpoint) -> None:
    assert parse_endpoint(str(endpoint), "link.url") == endpoint


@given(st.one_of(
    st.text().filter(lambda u: u.count(":") < 2),  # no KIND:HOST:PORT
    st.builds(lambda s, r: f"{s}:{r}", st.sampled_from(["udpin", "udpout", "tcp", "serial"]),
              st.text().filter(lambda r: ":" not in r)),  # no HOST:PORT
    st.builds(lambda k, h, p: f"{k}:{h}:{p}", st.sampled_from(["udpin", "udpout", "serial"]),
              _TEXT, _NOT_A_PORT),
    st.builds(lambda k, p: f"{k}::{p}", st.sampled_from(["udpin", "tcp", "serial"]),
              st.integers(1, MAX_PORT)),  # no HOST
    st.builds(lambda p: f"udpout:127.0.0.1:{p}", st.integers(MAX_PORT + 1)),  # PORT too high
))
@example("udpin:127.0.0.1:\u00b2")  # a digit to str.isdigit, not to int(): was a ValueError
def test_a_malformed_url_is_a_config_error_naming_the_key(url: str) -> None:
    with pytest.raises(ConfigError, match=r"^plant\.mocap_url: expected '") as info:
        parse_endpoint(url, "plant.mocap_url")
    assert str(info.value).endswith(f", got {url!r}") and "\n" not in str(info.value)


@pytest.mark.parametrize(("url", "kinds", "message"), [
    ("udpout:h:0", (Kind.UDPOUT,), "expected 'udpout:HOST:PORT' with PORT in [1, 65535]"),
    ("udpin:h:0", (Kind.UDPIN,), None),
    ("tcp:h:1", (Kind.UDPOUT, Kind.UDPIN),
     "expected 'udpout:HOST:PORT' with PORT in [1, 65535]; or 'udpin:HOST:PORT' with PORT in "
     "[0, 65535], got 'tcp:h:1'"),
    ("serial:/dev/ttyUSB0:921600", (Kind.SERIAL,), None),
])
def test_only_the_kinds_a_key_takes_are_accepted(url, kinds, message) -> None:
    if message is None:
        assert str(parse_endpoint(url, "k", kinds)) == url
    else:
        with pytest.raises(ConfigError) as info:
            parse_endpoint(url, "k", kinds)
        assert str(info.value).startswith(f"k: {message}")


def test_the_config_validates_each_url_with_the_parser_the_runtime_uses() -> None:
    cfg = config_from_dict({}, {"link.url": "serial:/dev/ttyUSB0:57600",
                                "plant.mavlink_url": "serial:/tmp/radio.tty:57600"})
    assert cfg.link.endpoint() == Endpoint.serial("/dev/ttyUSB0", 57600)
    assert cfg.plant.mavlink_endpoint() == Endpoint.serial("/tmp/radio.tty", 57600)
    assert cfg.plant.mocap_endpoint() == Endpoint(Kind.UDPOUT, "127.0.0.1", 14541)
    assert cfg.mocap_input.endpoint() == Endpoint(Kind.UDPIN, "127.0.0.1", 14541)
    with pytest.raises(ConfigError, match=r"^link\.url: expected 'tcp:HOST:PORT' with PORT"):
        config_from_dict({}, {"link.url": "tcp:localhost"})
