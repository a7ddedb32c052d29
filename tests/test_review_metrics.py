"""Review metrics come out exactly on a synthetic run with known trajectories, errors, commands,
timing and link log (tests/review_synthetic.py describes it), and the pure functions behave as
their definitions say."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs_hybrid.review.metrics import (
    PhaseSpan,
    convergence_time,
    jump_times,
    phases,
    run_metrics,
    sequence_losses,
    share_at_limit,
)
from gcs_hybrid.review.run_reader import read_run
from tests import review_synthetic as syn

#: Its module-scoped fixtures are computed once: the whole module on one worker.
pytestmark = pytest.mark.xdist_group("test_review_metrics")

EXACT = {"rel": 1e-12, "abs": 1e-15}


@pytest.fixture(scope="module")
def metrics(tmp_path_factory):
    return run_metrics(read_run(syn.write_run(tmp_path_factory.mktemp("m") / "run").path))


def test_duration_and_phases(metrics):
    assert metrics["duration_s"] == 29.984375
    assert metrics["phases"] == [
        {"phase": "takeoff", "start_s": 0.0, "end_s": 1.0, "duration_s": 1.0},
        {"phase": "flight", "start_s": 1.0, "end_s": 25.0, "duration_s": 24.0},
        {"phase": "landing", "start_s": 25.0, "end_s": 29.984375, "duration_s": 4.984375}]


def test_convergence_time_is_after_the_last_sample_over_10_cm(metrics):
    # under 10 cm from 4 s, but the 12.5 cm spike at t = 6 s restarts the clock
    assert metrics["convergence_time_s"] == 6.0 + syn.DT


def test_errors_after_convergence_per_axis(metrics):
    n_mid, n_late = 640 - 385, 1280  # samples from convergence to 10 s, and after 10 s
    rms_x = math.sqrt((n_mid * 0.0625**2 + n_late / 4 * (0.03125**2 + 0.0625**2))
                      / (n_mid + n_late))
    rms_y = math.sqrt((n_mid * 0.03125**2 + n_late / 2 * 0.015625**2) / (n_mid + n_late))
    rms_z = math.sqrt(n_late * 0.0078125**2 / (n_mid + n_late))
    assert metrics["max_abs_err_after_convergence_m"] == [0.0625, 0.03125, 0.0078125]
    assert metrics["rms_err_after_convergence_xyz_m"] == pytest.approx(
        [rms_x, rms_y, rms_z], **EXACT)


def test_errors_after_10_s_with_the_summary_keys(metrics):
    rms = [math.sqrt((0.03125**2 + 0.0625**2) / 4), math.sqrt(0.015625**2 / 2), 0.0078125]
    assert metrics["max_abs_err_after_10s_m"] == [0.0625, 0.015625, 0.0078125]
    assert metrics["rms_err_after_10s_xyz_m"] == pytest.approx(rms, **EXACT)
    assert metrics["rms_err_after_10s_m"] == pytest.approx(math.sqrt(sum(r * r for r in rms)),
                                                           **EXACT)
    assert metrics["max_abs_err_last_10s_m"] == [0.0625, 0.015625, 0.0078125]
    assert metrics["converged"] is True
    assert metrics["yaw_travel_deg"] == pytest.approx(math.degrees(5.0), rel=1e-12)


def test_jumps_of_h(metrics):
    assert metrics["jump_times_s"] == [2.0, 3.0]
    assert metrics["jumps"] == 2 and metrics["jump_events"] == 2


def test_a_law_without_h_has_no_jumps():
    """The baselines (controller.kind geometric, cascade) log h as NaN at every step."""
    t = np.arange(5) * 0.02
    assert len(jump_times(t, np.full(5, np.nan))) == 0
    assert jump_times(t, np.array([1.0, 1.0, -1.0, -1.0, 1.0])).tolist() == [0.04, 0.08]


def test_thrust_range_and_share_of_time_at_a_limit(metrics):
    held = (syn.N - 1) * syn.DT  # the last row is held for no time
    assert metrics["thrust_cmd_min_N"] == 0.0
    assert metrics["thrust_cmd_max_N"] == syn.MAX_THRUST_N
    assert metrics["thrust_at_limit_share"] == pytest.approx((32 + 16) * syn.DT / held, **EXACT)


def test_share_of_rate_commands_at_a_limit(metrics):
    held = (syn.N - 1) * syn.DT
    assert metrics["rate_cmd_at_limit_share_xyz"] == pytest.approx(
        [20 * syn.DT / held, 20 * syn.DT / held, 0.0], **EXACT)
    assert metrics["rate_cmd_at_limit_share"] == pytest.approx(30 * syn.DT / held, **EXACT)
    assert metrics["rate_cmd_max_abs_deg_s"] == pytest.approx([200.0, 200.0, 300.0], **EXACT)


def test_mocap_frames_dropouts_and_rejections(metrics):
    assert metrics["mocap_rate_hz"] == 100.0 and metrics["missed_frames"] == 3
    assert metrics["stale_steps"] == 29  # rows 64, 128, ..., 1856 reuse the previous frame
    assert metrics["frames_used"] == syn.N - 29
    assert metrics["frame_gap_max_s"] == 2 * syn.DT
    assert metrics["rejected_frames"] == 3
    assert metrics["rejected_by_reason"] == {"jump": 2, "stale": 1}


def test_loop_latency_percentiles(metrics):
    # receive -> send is half the capture -> send latency of the synthetic run
    assert metrics["latency_p50_ms"] == 0.5e3 * syn.DT
    assert metrics["latency_p99_ms"] == 1e3 * syn.DT  # 30 of 1920 rows at 2/64 s
    assert metrics["latency_max_ms"] == 1e3 * syn.DT


def test_link_losses_and_rates_from_the_tlog(metrics):
    vehicle, gcs = metrics["link"]
    assert (vehicle["system"], vehicle["component"]) == (1, 1)
    assert vehicle["received"] == syn.LINK_VEHICLE_FRAMES - len(syn.LINK_DROPPED)
    assert vehicle["lost"] == len(syn.LINK_DROPPED) and vehicle["duplicates"] == 0
    assert vehicle["loss_share"] == len(syn.LINK_DROPPED) / syn.LINK_VEHICLE_FRAMES
    assert (gcs["system"], gcs["received"], gcs["lost"]) == (255, syn.LINK_SETPOINTS, 0)
    rates = {(r["message"], r["system"]): r for r in metrics["message_rates"]}
    assert rates["SET_ATTITUDE_TARGET", 255]["rate_hz"] == pytest.approx(50.0, rel=1e-9)
    assert rates["HEARTBEAT", 1]["count"] == 3
    assert rates["HEARTBEAT", 1]["rate_hz"] == pytest.approx(1.0, rel=1e-9)
    assert metrics["set_attitude_target_count"] == syn.LINK_SETPOINTS
    assert metrics["tlog_modes"] == [{"t": 0.0, "system": 1, "mode": "GUIDED"}]


def test_every_failsafe_mode_and_warning_event_is_kept(metrics):
    assert metrics["failsafe_events"] == [
        {"t": 26.0, "event": "failsafe", "kind": "mocap_lost", "action": "land"}]
    assert [e["mode"] for e in metrics["mode_events"]] == ["OFFBOARD"]
    assert [e["message"] for e in metrics["warning_events"]] == ["battery low"]
    assert metrics["cut"] is False


def test_convergence_time_edge_cases():
    t = np.arange(5.0)
    assert convergence_time(t, np.full(5, 0.01)) == 0.0  # always under
    assert convergence_time(t, np.array([0.2, 0.01, 0.01, 0.2, 0.01])) == 4.0
    assert convergence_time(t, np.array([0.01, 0.01, 0.01, 0.01, 0.1])) is None  # not at the end


def test_share_at_limit_holds_each_command_until_the_next_row():
    t = np.array([0.0, 1.0, 3.0, 4.0])
    x = np.array([[1.0], [0.5], [0.0], [1.0]])  # at the upper limit 1 for 1 s of 4
    assert share_at_limit(t, x, np.zeros(1), np.ones(1))[0] == 0.25 + 0.25  # and at 0 for 1 s


def test_sequence_losses_count_gaps_across_the_8_bit_wrap():
    assert sequence_losses(np.array([253, 254, 0, 1, 1, 4])) == (1 + 2, 1)


def test_a_phase_named_end_only_closes_the_previous_one():
    events = [{"t": 0.0, "event": "phase", "phase": "flight"},
              {"t": 9.0, "event": "phase", "phase": "end"}]
    assert phases(events, 9.5) == [PhaseSpan("flight", 0.0, 9.0)]
