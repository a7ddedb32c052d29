"""The emulated SiK-class radio (sitl_plant.radio), with injected times: it never carries more
than its serial rate, a frame takes its serial times, its air time and the configured latency
(plus at most the jitter), packets are lost at the configured rate, a full buffer drops and
counts, nothing is reordered, and air packets hold whole MAVLink frames as SiK's do."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import ConfigError, RadioConfig, load_config
from sitl_plant.radio import Air, AirTiming, Radio, frame_length
from sitl_plant.serial_port import radio_pair

BAUD = 57600
BYTE_S = 10 / BAUD  # 8N1
SIK = AirTiming.sik(64.0)


def _radio(baud: int = BAUD, timing: AirTiming = SIK, seed: int = 0, **kw) -> Radio:
    args = {"packet_bytes": 248, "buffer_bytes": 1850} | kw
    return Radio(baud, Air(timing), np.random.default_rng(seed), **args)


def _frames(n: int, size_from: int = 0) -> list[bytes]:
    """``n`` MAVLink 2 frames of different lengths, numbered by their sequence byte."""
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    out = []
    for i in range(n):
        text = bytes(range(65, 65 + (size_from + 7 * i) % 50 + 1))
        out.append(bytes(mavlink.MAVLink_statustext_message(6, text).pack(mav)))
        mav.seq = (mav.seq + 1) % 256
    return out


def _run(radio: Radio, offers: list[tuple[float, bytes]], until: float,
         step_s: float = 1e-3) -> list[tuple[float, bytes]]:
    """Offer each (t, data) at its time and collect what comes out, polling every step."""
    out, pending = [], sorted(offers, key=lambda o: o[0])
    for k in range(math.ceil(until / step_s) + 1):
        t = k * step_s
        while pending and pending[0][0] <= t:
            radio.offer(*pending.pop(0))
        out += radio.due(t)
    return out


def test_sik_air_timing_is_tdm_c_at_the_default_air_speed():
    # 64 kbps: 9 ticks of 16 us a byte, 13 * 9 + 13 ticks a packet, 248 data bytes a packet,
    # windows of 3 full packets against silences of 2 packet latencies.
    assert SIK.byte_s == pytest.approx(144e-6)
    assert SIK.packet_s == pytest.approx(130 * 16e-6)
    assert SIK.max_data_bytes == 248
    assert SIK.window_share == pytest.approx(7086 / (7086 + 260))
    # ECC (golay) halves the packet and doubles a byte's time.
    ecc = AirTiming.sik(64.0, ecc=True)
    assert (ecc.max_data_bytes, ecc.byte_s) == (116, pytest.approx(288e-6))
    # Full packets back to back carry just above the 57600-baud serial rate, both ways together.
    assert 248 / SIK.airtime(248) == pytest.approx(5914, rel=1e-3)


def test_throughput_never_exceeds_the_serial_rate():
    """Offered twice what 57600 baud carries, on an air fast enough not to be the limit: in
    every interval between two deliveries no more than baud / 10 bytes per second come out."""
    radio = _radio(timing=AirTiming.sik(250.0))
    frames = _frames(2000)
    rate = 2 * BAUD / 10
    t, offers = 0.0, []
    for f in frames:
        offers.append((t, f))
        t += len(f) / rate
    out = _run(radio, offers, until=t + 1.0)
    times = np.array([o[0] for o in out])
    sizes = np.cumsum([len(o[1]) for o in out])
    # C_j b - t_j never increases: (C_j - C_i) b <= t_j - t_i for every i < j.
    slack = sizes * BYTE_S - times
    assert np.all(np.diff(slack) <= 1e-9)
    assert radio.stats.overflow_bytes > 0  # the rest was dropped at the full buffer
    mean = (sizes[-1] - sizes[0]) / (times[-1] - times[0])
    assert 0.95 * BAUD / 10 < mean <= BAUD / 10


def test_both_directions_share_the_air():
    """Saturated both ways, the pair carries no more than the air does (5.9 kB/s at 64 kbps),
    in halves."""
    up, down = radio_pair(BAUD, RadioConfig(latency_s=0.0, jitter_s=0.0))
    frames = _frames(1500)
    got = {"up": 0, "down": 0}
    k = 0
    for step in range(6000):
        t = step * 1e-3
        while k < len(frames) and k * 0.0085 <= t:  # ~5.9 kB/s offered each way
            up.offer(t, frames[k])
            down.offer(t, frames[k])
            k += 1
        got["up"] += sum(len(p) for _, p in up.due(t))
        got["down"] += sum(len(p) for _, p in down.due(t))
    total = (got["up"] + got["down"]) / 6.0
    assert total <= 248 / SIK.airtime(248) * 1.01
    assert total > 0.8 * 248 / SIK.airtime(248)
    assert got["up"] == pytest.approx(got["down"], rel=0.1)


def test_a_frame_takes_its_serial_times_its_air_time_and_the_latency():
    """Alone on the link: serial in, one packet on the air, the configured latency, serial out."""
    frame = _frames(1)[0]
    n = len(frame)
    radio = _radio(latency_s=0.02)
    radio.offer(1.0, frame)
    assert radio.due(1.0 + 0.02) == []
    (t, data), = radio.due(2.0)
    assert data == frame
    assert t == pytest.approx(1.0 + n * BYTE_S + SIK.airtime(n) + 0.02 + n * BYTE_S)


def test_jitter_stays_within_its_bound_and_spreads_over_it():
    radio = _radio(latency_s=0.02, jitter_s=0.03, seed=3)
    frame = _frames(1)[0]
    n = len(frame)
    base = n * BYTE_S + SIK.airtime(n) + 0.02 + n * BYTE_S
    extra = []
    for i in range(400):  # frames 0.2 s apart: each alone on the link
        t0 = 0.2 * i
        radio.offer(t0, frame)
        (t, _), = radio.due(t0 + 0.19)
        extra.append(t - t0 - base)
    extra = np.array(extra)
    assert extra.min() >= -1e-9 and extra.max() <= 0.03 + 1e-9
    assert extra.max() - extra.min() > 0.9 * 0.03


def test_a_frame_still_arriving_waits_for_the_rest_of_it():
    frame = _frames(1)[0]
    radio = _radio()
    radio.offer(0.0, frame[:10])
    radio.offer(0.001, frame[10:])
    (_, data), = radio.due(1.0)
    assert data == frame


def test_bytes_that_never_complete_a_frame_go_out_after_its_serial_time():
    frame = _frames(1)[0]
    radio = _radio()
    radio.offer(0.0, frame[:10])  # the rest never comes
    assert radio.due(len(frame) * BYTE_S * 0.9) == []
    (t, data), = radio.due(1.0)
    assert data == frame[:10]
    assert t >= len(frame) * BYTE_S


def test_packet_loss_matches_the_configured_probability():
    radio = _radio(loss=0.1, seed=7)
    frame = _frames(1)[0]
    n = 10000
    delivered = 0
    for i in range(n):  # 20 ms apart: one frame a packet
        radio.offer(0.02 * i, frame)
        delivered += len(radio.due(0.02 * i + 0.019))
    s = radio.stats
    assert s.packets == n and s.lost_packets + delivered == n
    # 10% of 10,000: 3 standard deviations are 0.9%.
    assert s.lost_packets / n == pytest.approx(0.1, abs=3 * math.sqrt(0.1 * 0.9 / n))
    assert s.offered_bytes == s.delivered_bytes + s.lost_bytes + s.overflow_bytes


def test_a_full_buffer_drops_what_does_not_fit_and_counts_it():
    radio = _radio(buffer_bytes=1850)
    data = b"".join(_frames(80))
    radio.offer(0.0, data)
    assert radio.stats.overflow_bytes == len(data) - 1850
    out = b"".join(p for _, p in radio.due(10.0))
    assert out == data[:1850]  # the head went through; the tail was never sent
    assert radio.stats.delivered_bytes == 1850


def test_order_is_kept_within_a_direction_under_jitter():
    frames = _frames(600)
    radio = _radio(jitter_s=0.1, seed=1)
    offers = [(0.01 * i, f) for i, f in enumerate(frames)]  # ~3.9 kB/s
    out = _run(radio, offers, until=7.0)
    assert radio.stats.overflow_bytes == 0
    assert b"".join(p for _, p in out) == b"".join(frames)
    times = [t for t, _ in out]
    assert times == sorted(times)


def test_air_packets_hold_whole_frames_however_the_bytes_arrive():
    """Written in random pieces, the stream comes out in packets of whole frames, as SiK's
    MAVLINK=1 framing sends them (what a datagram reader of each packet needs)."""
    frames = _frames(150)
    stream = b"".join(frames)
    rng = np.random.default_rng(5)
    cuts = np.sort(rng.choice(np.arange(1, len(stream)), size=300, replace=False))
    pieces = [p.tobytes() for p in np.split(np.frombuffer(stream, dtype=np.uint8), cuts)]
    # Written faster than the line carries them, so each piece comes before the rest of its
    # frame is due; the air is fast enough for nothing to overflow.
    offsets = np.cumsum([0] + [len(p) for p in pieces[:-1]]) * BYTE_S / 1.2
    radio = _radio(timing=AirTiming.sik(250.0))
    out = _run(radio, list(zip(offsets, pieces, strict=True)), until=3.0)
    assert radio.stats.overflow_bytes == 0
    assert b"".join(p for _, p in out) == stream
    sizes = {len(f) for f in frames}
    for _, packet in out:
        i = 0
        while i < len(packet):
            n = frame_length(packet[i:i + 3])
            assert n in sizes
            i += n
        assert i == len(packet)


@pytest.mark.parametrize(("key", "value", "expected"), [
    ("plant.mavlink_url", "serial:/tmp/x", "'serial:PATH:BAUD' with BAUD in [1200, 230400]"),
    ("plant.mavlink_url", "serial::57600", "'serial:PATH:BAUD'"),
    ("plant.mavlink_url", "serial:/tmp/x:300", "BAUD in [1200, 230400]"),
    ("plant.radio.loss", 1.0, "a probability in [0, 1)"),
    ("plant.radio.packet_bytes", 300, "a size in [16, 248] bytes"),
    ("plant.radio.jitter_s", -0.1, "a time in [0, 10] s"),
])
def test_bad_serial_and_radio_settings_are_one_line_errors(key, value, expected):
    with pytest.raises(ConfigError) as err:
        load_config("config/sitl.yaml", {key: value})
    assert str(err.value).startswith(f"{key}: expected") and expected in str(err.value)


def test_a_serial_url_is_a_valid_plant_endpoint():
    cfg = load_config("config/sitl.yaml", {"plant.mavlink_url": "serial:/tmp/radio.tty:57600"})
    assert cfg.plant.mavlink_url == "serial:/tmp/radio.tty:57600"
