"""The mocap's checks: rate and jitter against ``mocap.rate_hz``, the latency estimate, frames
rejected by reason, the configured rigid body seen, its attitude against the vehicle's own
ATTITUDE, and a vehicle at rest that looks level (pure).

The rate is taken from the capture time stamps on the source's own clock (with
``mocap_input.time_base: receive``, the receive times), so a step of the TIMESYNC clock mapping
does not count. The jitter is the arrivals' (the kernel's stamps, on the ground station's clock):
how regularly the frames reach the ground station, which is what its loop runs on (a loaded
mocap host, the network, a bridge that sends in bursts), while a stall of the ground station's
own process does not count (its frames keep their arrival times). A
mismatch of axes between the mocap and the vehicle (a wrong ``mocap_input.frame``) shows as a
disagreement with the vehicle's ATTITUDE (the vertical is gravity's, the heading the vehicle's
estimate: compared with ``flight.compare_heading``), and as a vehicle at rest that looks tilted
or inverted.
"""

from __future__ import annotations

import math

import numpy as np

from gcs_hybrid.config import Config
from gcs_hybrid.mocap.pipeline import PoseFrame
from gcs_hybrid.preflight.observations import AttitudeSample, MocapSeen, Observations
from gcs_hybrid.preflight.verdict import CheckResult, judge
from gcs_hybrid.rotations import euler_zyx_to_matrix

#: The least rate accepted, as a share of ``mocap.rate_hz``.
MIN_RATE_SHARE = 0.9
#: The largest jitter accepted (95th percentile of |interval - median interval|), in periods.
MAX_JITTER_PERIODS = 0.5
#: The largest median latency accepted, as a share of ``mocap_input.max_latency_s`` (older
#: frames are rejected ``stamp_stale``).
MAX_LATENCY_SHARE = 0.5
#: The largest share of the received frames that may be rejected ...
MAX_REJECTED_SHARE = 0.05
#: ... not counting these: a sane pose whose capture time did not advance because the clock
#: mapping appeared or stepped back (TIMESYNC settling: over a radio, several in the first
#: second); a datagram the ground station dropped from its own backlog (it was behind, which the
#: rate shows).
UNCOUNTED_REASONS = ("capture_time_backwards", "backlog")
#: A body that moved less than this over the window [m], turning slower than REST_RATE_RAD_S
#: (the vehicle's gyros, when it reports them), is at rest.
REST_SPAN_M = 0.05
REST_RATE_RAD_S = 0.2
#: ATTITUDE and mocap samples are paired when their times differ by at most this many periods.
PAIR_PERIODS = 2.0
#: The percentile of the pairs' disagreements compared with the tolerance.
PAIR_PERCENTILE = 90.0
FRAME_HINT = ("check mocap_input.frame (ned, zup or yup) against the mocap system's axes "
              "(a mocap that moves opposite to the vehicle)")


def _captures(frames: tuple[PoseFrame, ...]) -> np.ndarray:
    """The frames' capture times on the ground station's clock [s]."""
    return np.array([f.t_capture for f in frames])


def _stamps(frames: tuple[PoseFrame, ...]) -> np.ndarray:
    """The frames' capture stamps on the source's clock [s] (the capture times where a frame has
    none)."""
    return np.array([f.t_capture if f.stamp is None else f.stamp for f in frames])


def rate_check(mocap: MocapSeen, cfg: Config) -> CheckResult:
    """Accepted frames per second of capture time, at least MIN_RATE_SHARE of ``mocap.rate_hz``."""
    want = cfg.mocap.rate_hz
    limit = f">= {MIN_RATE_SHARE * want:.1f} Hz ({100 * MIN_RATE_SHARE:.0f}% of mocap.rate_hz)"
    t = _stamps(mocap.frames)
    rate = (len(t) - 1) / (t[-1] - t[0]) if len(t) >= 2 and t[-1] > t[0] else 0.0
    return CheckResult("mocap_rate", judge(rate >= MIN_RATE_SHARE * want),
                       f"{rate:.1f} Hz ({len(t)} frames)", limit,
                       f"frames are missing: is the mocap streaming at mocap.rate_hz = "
                       f"{want:g} Hz?")


def jitter_check(mocap: MocapSeen, cfg: Config) -> CheckResult:
    """The 95th percentile of |interval - median interval| between arrival times, at most
    MAX_JITTER_PERIODS of the configured period."""
    bound = MAX_JITTER_PERIODS / cfg.mocap.rate_hz
    limit = f"<= {1e3 * bound:.1f} ms ({MAX_JITTER_PERIODS:g} period)"
    dt = np.diff([f.t_receive for f in mocap.frames])
    if len(dt) < 2:
        return CheckResult("mocap_jitter", judge(False), "too few frames", limit,
                           "no mocap stream to judge")
    jitter = float(np.percentile(np.abs(dt - np.median(dt)), 95))
    return CheckResult("mocap_jitter", judge(jitter <= bound), f"p95 {1e3 * jitter:.2f} ms",
                       limit, "frames arrive irregularly: frames dropped, or a loaded mocap host")


def latency_check(mocap: MocapSeen, cfg: Config) -> CheckResult:
    """The median of receive - capture time, at most MAX_LATENCY_SHARE of the pose gate's
    ``mocap_input.max_latency_s``; assumed (``mocap_input.latency_s``) without time stamps."""
    mi = cfg.mocap_input
    bound = MAX_LATENCY_SHARE * mi.max_latency_s
    limit = f"<= {1e3 * bound:.0f} ms (half mocap_input.max_latency_s)"
    if not mocap.frames:
        return CheckResult("mocap_latency", judge(False), "no frames", limit,
                           "no mocap stream to judge")
    if mi.time_base == "receive" or mocap.time_fallbacks >= len(mocap.frames):
        return CheckResult("mocap_latency", judge(mi.latency_s <= bound),
                           f"{1e3 * mi.latency_s:.1f} ms assumed (mocap_input.latency_s)", limit,
                           "mocap_input.latency_s exceeds the limit")
    latency = float(np.median([f.t_receive - f.t_capture for f in mocap.frames]))
    return CheckResult("mocap_latency", judge(latency <= bound), f"median {1e3 * latency:.1f} ms",
                       limit, "the mocap's frames arrive late (its host, the network)")


def rejected_check(mocap: MocapSeen, cfg: Config) -> CheckResult:
    """Frames rejected (by reason) at most MAX_REJECTED_SHARE of those received, those of
    UNCOUNTED_REASONS aside."""
    total = sum(mocap.rejected.values())
    counted = total - sum(mocap.rejected.get(r, 0) for r in UNCOUNTED_REASONS)
    reasons = ", ".join(f"{r} {n}" for r, n in sorted(mocap.rejected.items(),
                                                      key=lambda kv: -kv[1]))
    share = counted / mocap.received if mocap.received else 0.0
    measured = f"{total} of {mocap.received}" + (f": {reasons}" if total else "")
    return CheckResult("mocap_rejected", judge(share <= MAX_REJECTED_SHARE), measured,
                       f"<= {100 * MAX_REJECTED_SHARE:.0f}% of the frames received "
                       f"({', '.join(UNCOUNTED_REASONS)} aside)",
                       "see the reasons (mocap_input: source_hosts, system_id, max_speed_m_s, "
                       "time_base)")


def rigid_body_check(mocap: MocapSeen, cfg: Config) -> CheckResult:
    """The configured rigid body seen: at least one frame accepted; where it is."""
    mi = cfg.mocap_input
    if mi.source == "mavlink":
        body = f"the pose of system {mi.system_id or cfg.link.target_system} on {mi.url}"
    else:
        body = f"rigid body {mi.rigid_body!r} ({mi.backend} at {mi.hostname})"
    if not mocap.frames:
        return CheckResult("rigid_body", judge(False),
                           f"not seen ({mocap.received} frames received)", f"seen: {body}",
                           "is the body tracked (markers visible) and streamed? "
                           "(mocap_input.rigid_body, mocap_input.system_id, mocap_input.url)")
    p = mocap.frames[-1].position
    return CheckResult("rigid_body", judge(True),
                       f"seen at [{p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f}] m NED",
                       f"seen: {body}")


def _pairs(obs: Observations, period_s: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """(mocap rotation, vehicle rotation) of each ATTITUDE sample and the mocap frame nearest
    it in time, if within PAIR_PERIODS periods."""
    t = _captures(obs.mocap.frames)
    pairs = []
    for a in obs.attitude:
        i = int(np.argmin(np.abs(t - a.t)))
        if abs(t[i] - a.t) <= PAIR_PERIODS * period_s:
            pairs.append((obs.mocap.frames[i].rotation, _vehicle_rotation(a)))
    return pairs


def _vehicle_rotation(a: AttitudeSample) -> np.ndarray:
    return euler_zyx_to_matrix(a.yaw, a.pitch, a.roll)


def vertical_angle(r_mocap: np.ndarray, r_vehicle: np.ndarray) -> float:
    """The angle [rad] between the world's down axis as each rotation (body FRD -> NED) puts it
    in the body: what an accelerometer would tell, whatever the heading."""
    cos = float(np.dot(r_mocap[2], r_vehicle[2]))
    return math.acos(max(-1.0, min(1.0, cos)))


def heading_angle(r_mocap: np.ndarray, r_vehicle: np.ndarray) -> float:
    """The difference of the two headings [rad, in [0, pi]] (body x projected on the floor)."""
    yaw_m = math.atan2(r_mocap[1, 0], r_mocap[0, 0])
    yaw_v = math.atan2(r_vehicle[1, 0], r_vehicle[0, 0])
    return abs(math.remainder(yaw_m - yaw_v, math.tau))


def attitude_check(obs: Observations, cfg: Config) -> CheckResult:
    """The mocap's attitude against the vehicle's ATTITUDE over the window: the PAIR_PERCENTILE
    percentile of their disagreement in the vertical (and in heading with
    ``flight.compare_heading``) within ``flight.attitude_tolerance_deg``."""
    fl = cfg.flight
    what = "vertical and heading" if fl.compare_heading else "vertical"
    limit = f"{what} <= {fl.attitude_tolerance_deg:g} deg (flight.attitude_tolerance_deg)"
    if not obs.attitude:
        return CheckResult("mocap_attitude", judge(True), "not compared: no ATTITUDE", limit)
    pairs = _pairs(obs, 1.0 / cfg.mocap.rate_hz) if obs.mocap.frames else []
    if not pairs:
        return CheckResult("mocap_attitude", judge(False), "no mocap frame beside ATTITUDE",
                           limit, "no mocap stream to compare")
    vertical = math.degrees(np.percentile([vertical_angle(m, v) for m, v in pairs],
                                          PAIR_PERCENTILE))
    heading = math.degrees(np.percentile([heading_angle(m, v) for m, v in pairs],
                                         PAIR_PERCENTILE))
    worst = max(vertical, heading) if fl.compare_heading else vertical
    return CheckResult("mocap_attitude", judge(worst <= fl.attitude_tolerance_deg),
                       f"vertical {vertical:.1f} deg, heading {heading:.1f} deg", limit,
                       FRAME_HINT)


def at_rest(obs: Observations) -> bool:
    """Whether the body stayed within REST_SPAN_M and, where the vehicle reports its rates,
    turned slower than REST_RATE_RAD_S."""
    p = np.array([f.position for f in obs.mocap.frames])
    still = bool(np.all(np.ptp(p, axis=0) <= REST_SPAN_M))
    return still and all(float(np.linalg.norm(a.rates)) <= REST_RATE_RAD_S
                         for a in obs.attitude)


def level_check(obs: Observations, cfg: Config) -> CheckResult:
    """A vehicle at rest looks level in the mocap: tilt (the angle between the body's and the
    world's down axes) at most ``flight.max_rest_tilt_deg``."""
    limit = f"tilt <= {cfg.flight.max_rest_tilt_deg:g} deg at rest (flight.max_rest_tilt_deg)"
    if not obs.mocap.frames:
        return CheckResult("level_at_rest", judge(False), "no frames", limit,
                           "no mocap stream to judge")
    if not at_rest(obs):
        return CheckResult("level_at_rest", judge(True), "moving: not judged", limit)
    r = obs.mocap.frames[-1].rotation
    tilt = math.degrees(vertical_angle(r, np.eye(3)))  # against level
    looks = "inverted, " if tilt > 90.0 else ""
    return CheckResult("level_at_rest", judge(tilt <= cfg.flight.max_rest_tilt_deg),
                       f"{looks}tilt {tilt:.1f} deg", limit, FRAME_HINT)


def mocap_checks(obs: Observations, cfg: Config) -> list[CheckResult]:
    m = obs.mocap
    return [rate_check(m, cfg), jitter_check(m, cfg), latency_check(m, cfg),
            rejected_check(m, cfg), rigid_body_check(m, cfg), attitude_check(obs, cfg),
            level_check(obs, cfg)]
