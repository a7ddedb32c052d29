"""Fuzz in flight: the paper's experiment flown in simulated time while 10,000 bad datagrams go
into each of the ground station's link, its mocap port and the vehicle's own input (a fault of
the vehicle's, ``plant.inject_file``, at vehicle times over 8 s from the takeoff: the same every
run). Nothing crashes, every bad datagram is counted where it arrived, and the flight converges
and ends on the floor, disarmed, with no failsafe. (The real-time bench flies the same through a
relay on the wall clock: bench/bench_fuzz.py.)"""

from __future__ import annotations

from gcs_hybrid.config import load_config
from tests.fuzz import fly_fuzzed_simulated

SCENARIO = "config/scenarios/sitl_paper.yaml"
N_FRAMES = 10_000
#: The takeoff's vehicle time [s] (the pre-flight window and the arming before it) ...
TAKEOFF_S = 4.0
#: ... and how much of the flight from it the fuzz is spread over [s].
SPREAD_S = 8.0
#: RMS of the tracking-error norm after 10 s [m]: the bound of the unfuzzed SITL flights.
RMS_ERR_AFTER_10S_M = 0.01


def test_the_paper_flight_converges_through_10k_bad_datagrams_at_each_port(tmp_path):
    cfg = load_config(SCENARIO, {"flight.duration_s": 12.0, "flight.status_hz": 0.5,
                                 "trajectory.landing_s": 2.5})  # the landing is not under test
    f = fly_fuzzed_simulated(cfg, tmp_path / "run", N_FRAMES, TAKEOFF_S, SPREAD_S)
    s, counts = f.summary, f.vehicle_counts
    print(f"RMS after 10 s {1e3 * s['rms_err_after_10s_m']:.2f} mm; GS link rejected "
          f"{s['link_rejected']}; mocap rejected {s['mocap_rejected']}; vehicle rejected "
          f"{counts['input']['rejected']}")
    assert counts["injected"] == {"link": N_FRAMES, "mocap": N_FRAMES, "vehicle": N_FRAMES}
    assert s["ending"]["exit_status"] == 0, s["ending"]
    assert s["converged"] and s["failsafes"] == []
    assert s["rms_err_after_10s_m"] <= RMS_ERR_AFTER_10S_M
    # Every datagram is counted where it arrived: the vehicle's, one reason each (the ground
    # station's messages are all taken); the ground station's link, each frame taken or refused
    # (a datagram of random bytes may hold several runs of bad bytes) beside the vehicle's own
    # messages; its mocap port, each bad datagram refused.
    assert counts["input"]["datagrams_rejected"] == N_FRAMES, counts["input"]
    link_counted = s["link_messages"] + sum(s["link_rejected"].values())
    assert link_counted >= counts["messages_sent"] + N_FRAMES, (link_counted, counts)
    assert sum(s["mocap_rejected"].values()) >= N_FRAMES, s["mocap_rejected"]
