"""Fuzz in flight: the paper's experiment flown through a relay that injects 10,000 bad datagrams
into each of the ground station's link, its mocap port and the vehicle's link, while the ground
station (``gcs-hybrid fly``), the vehicle (``sitl-plant``) and the relay are three processes.

Nothing crashes, every bad datagram is counted where it arrived, and the flight converges and
ends on the floor, disarmed, with no failsafe."""

from __future__ import annotations

import pytest

from gcs_hybrid.config import load_config
from tests.fuzz import fly_fuzzed

pytestmark = pytest.mark.xdist_group("wallclock")

SCENARIO = "config/scenarios/sitl_paper.yaml"
N_FRAMES = 10_000
#: The fuzz is spread over this much of the flight, from the takeoff [s].
SPREAD_S = 8.0
#: RMS of the tracking-error norm after 10 s [m]: the bound of the unfuzzed SITL flights.
RMS_ERR_AFTER_10S_M = 0.01


def test_the_paper_flight_converges_through_10k_bad_datagrams_at_each_port(tmp_path):
    cfg = load_config(SCENARIO, {"flight.duration_s": 12.0, "flight.status_hz": 0.5,
                                 "trajectory.landing_s": 2.5})  # the landing is not under test
    f = fly_fuzzed(cfg, tmp_path / "run", N_FRAMES, SPREAD_S)
    assert f.returncode == 0, f.output
    assert f.fuzz_done and not f.relay.errors, f.relay
    s, counts = f.summary, f.vehicle_counts
    print(f"RMS after 10 s {1e3 * s['rms_err_after_10s_m']:.2f} mm; GS link rejected "
          f"{s['link_rejected']}; mocap rejected {s['mocap_rejected']}; vehicle rejected "
          f"{counts['input']['rejected']}")
    assert s["converged"] and s["failsafes"] == []
    assert s["rms_err_after_10s_m"] <= RMS_ERR_AFTER_10S_M
    # Every datagram is counted where it arrived: the vehicle's, one reason each (the ground
    # station's messages are all taken); the ground station's link, each frame taken or refused
    # (a datagram of random bytes may hold several runs of bad bytes); its mocap port, each
    # bad datagram refused.
    assert counts["input"]["datagrams_rejected"] == N_FRAMES, counts["input"]
    link_counted = s["link_messages"] + sum(s["link_rejected"].values())
    assert link_counted >= f.relay.to_gcs + N_FRAMES, (link_counted, f.relay)
    assert sum(s["mocap_rejected"].values()) >= N_FRAMES, s["mocap_rejected"]
