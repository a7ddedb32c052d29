"""The attitude transient's figures of a sweep flight (study/metrics.py): h switches and their
rate, sign changes of eta1 and the wasted rotation about the error axis, on hand-made flights with
known answers, as properties of the variation at a resolution, and in closed loop near 180 deg
(the hybrid law's hysteresis turns the long way when h0 says so; the discontinuous law never)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hst

from gcs_hybrid.config import load_config
from gcs_hybrid.runlog.schema import CONTROL
from gcs_hybrid.sim.lockstep import simulate_batch
from gcs_hybrid.study.chunks import cell
from gcs_hybrid.study.metrics import attitude_transient, flight_metrics, variation
from gcs_hybrid.study.report import format_table, sweep_summary
from gcs_hybrid.study.spec import load_spec

ROOT = Path(__file__).resolve().parent.parent
PAPER = str(ROOT / "config" / "scenarios" / "paper_yaw175_hpos.yaml")
RATE_HZ = 50.0


def _flight(phi_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], eta1) of control steps at 50 Hz with the error angle phi = 2 acos(eta1) [deg]."""
    return np.arange(len(phi_deg)) / RATE_HZ, np.cos(np.radians(phi_deg) / 2.0)


def test_a_flights_figures_resolve_the_error_angle_to_6_sigma_of_its_mocap_noise():
    """The chatter of the test below, through flight_metrics: its 2 deg reversals count at
    0.2 deg of mocap noise (1.2 deg resolution), and are noise at 0.5 deg (3 deg)."""
    phi = np.concatenate([np.tile([181.0, 179.0], 5), np.linspace(178.0, 0.0, 40)])
    t, eta1 = _flight(phi)
    table = np.zeros((len(t), CONTROL.width))
    table[:, CONTROL.index("t")], table[:, CONTROL.index("eta1")] = t, eta1
    table[:, CONTROL.index("h")] = np.sign(eta1)
    summary = {"converged": False, "convergence_time_s": None, "jumps": 9}
    wasted = {noise: flight_metrics(load_config(PAPER, {"mocap.attitude_noise_deg": noise}),
                                    table, summary)["wasted_rotation_deg"]
              for noise in (0.2, 0.5)}
    assert wasted == {0.2: pytest.approx(18.0), 0.5: pytest.approx(2.0)}


def test_a_rotation_the_long_way_wastes_twice_the_distance_to_180_deg():
    """From 185 deg (175 deg the short way) down to 0 in 1 s, then held: the error crosses 180
    deg once, h never changes, and 2 x 5 deg are wasted."""
    t, eta1 = _flight(np.concatenate([np.linspace(185.0, 0.0, 51), np.zeros(50)]))
    m = attitude_transient(t, np.ones(len(t)), eta1, 0.0)
    end = np.flatnonzero(np.abs(eta1) > 0.99)[0]  # the error first under 16.2 deg
    assert m["attitude_transient_s"] == pytest.approx(t[end])
    assert m["wasted_rotation_deg"] == pytest.approx(10.0)
    assert m["h_switches"] == 0 and m["h_switches_per_s"] == 0.0
    assert m["eta1_sign_changes"] == 1


def test_chatter_about_180_deg_counts_each_reversal_and_its_rotation():
    """Ten steps at 181 / 179 deg alternately, h = sign(eta1) (the discontinuous law), then down
    to 0: 9 switches in the transient and 9 reversals of 2 deg, 18 deg wasted at resolution 0;
    at a resolution of 3 deg the 2 deg reversals are noise, and only the 2 deg from 181 to
    the short way's 179 deg remain."""
    phi = np.concatenate([np.tile([181.0, 179.0], 5), np.linspace(178.0, 0.0, 40)])
    t, eta1 = _flight(phi)
    m = attitude_transient(t, np.sign(eta1), eta1, 0.0)
    assert m["h_switches"] == 9 and m["eta1_sign_changes"] == 9
    assert m["h_switches_per_s"] == pytest.approx(9 / m["attitude_transient_s"])
    assert m["wasted_rotation_deg"] == pytest.approx(18.0)
    coarse = attitude_transient(t, np.sign(eta1), eta1, math.radians(3.0))
    assert coarse["wasted_rotation_deg"] == pytest.approx(2.0)
    assert coarse["h_switches"] == 9  # the controller's switches are not resolved away


def test_switches_after_the_transient_count_in_the_flight_not_in_the_rate():
    """Settled at 0 deg after 1 s, then h flips twice (h is the controller's, the error is
    small): 2 switches over the flight, none per second of the transient."""
    t, eta1 = _flight(np.concatenate([np.linspace(90.0, 0.0, 51), np.zeros(50)]))
    h = np.where((t > 1.5) & (t < 1.7), -1.0, 1.0)
    m = attitude_transient(t, h, eta1, 0.0)
    assert m["h_switches"] == 2 and m["h_switches_per_s"] == 0.0


def test_a_baseline_without_h_has_no_switches_and_a_wasted_rotation():
    """The baselines log h as NaN and eta1 >= 0: h switches are NaN, not 0, and going past 180
    deg (the error angle rising from 175 to 180 deg, then falling) still counts as 10 deg."""
    phi = np.concatenate([np.linspace(175.0, 180.0, 6), np.linspace(179.0, 0.0, 60)])
    t, eta1 = _flight(np.minimum(phi, 360.0 - phi))
    m = attitude_transient(t, np.full(len(t), np.nan), eta1, 0.0)
    assert math.isnan(m["h_switches"]) and math.isnan(m["h_switches_per_s"])
    assert m["eta1_sign_changes"] == 0
    assert m["wasted_rotation_deg"] == pytest.approx(10.0)


steps = hst.lists(hst.floats(-1.0, 1.0), min_size=1, max_size=200)


@settings(max_examples=200, deadline=None)
@given(x=steps, r=hst.floats(0.0, 2.0))
def test_the_variation_at_a_resolution_lies_between_the_net_change_and_the_full_variation(x, r):
    x = np.cumsum(x)
    assert abs(x[-1] - x[0]) - 1e-9 <= variation(x, r) <= variation(x, 0.0) + 1e-9
    assert variation(x, 0.0) == pytest.approx(float(np.sum(np.abs(np.diff(x)))))
    assert variation(np.sort(x), r) == pytest.approx(float(np.ptp(x)))


@settings(max_examples=200, deadline=None)
@given(n=hst.integers(2, 2000), seed=hst.integers(0, 2**32 - 1), b=hst.floats(0.0, 1.0))
def test_noise_under_half_the_resolution_adds_at_most_6_b_however_long_the_flight(n, seed, b):
    """A monotone signal with noise |noise| <= b, at resolution 2.5 b: within 6 b of its net
    change for any length (at resolution 0 the noise would add about b per sample)."""
    rng = np.random.default_rng(seed)
    s = np.cumsum(rng.uniform(0.0, 0.1, n))
    x = s + rng.uniform(-b, b, n)
    assert abs(variation(x, 2.5 * b) - (s[-1] - s[0])) <= 6.0 * b + 1e-9


@settings(max_examples=200, deadline=None)
@given(eta1=hst.lists(hst.floats(-1.0, 1.0), min_size=1, max_size=100),
       r=hst.floats(0.0, 0.1))
def test_no_flight_wastes_less_than_nothing(eta1, r):
    """The variation of phi is at least |phi(end) - phi(0)|, and theta = min(phi, 2 pi - phi)
    moves no more than phi: the wasted rotation is >= 0 for any sequence of eta1."""
    eta1 = np.array(eta1)
    t = np.arange(len(eta1)) / RATE_HZ
    assert attitude_transient(t, np.ones(len(t)), eta1, r)["wasted_rotation_deg"] >= -1e-9


def test_near_180_deg_the_hysteresis_turns_the_long_way_and_sign_feedback_never_does():
    """175 deg of yaw with h0 = -1, so h0 eta1(0) = -0.044, 3 s, the paper's mocap noise: the
    hybrid law keeps h (|h eta1| < delta) and turns 185 deg, 10 deg wasted (the noise resolved
    away); discontinuous feedback takes h = sign(eta1) at its first step (a jump, not a switch)
    and turns 175 deg."""
    base = load_config(PAPER, {"controller.h0": -1, "sim.duration_s": 3.0})
    cfgs = {kind: replace(base, controller=replace(base.controller, kind=kind))
            for kind in ("hybrid", "discontinuous")}
    got = {}
    for kind, cfg in cfgs.items():
        flight = simulate_batch([cfg], tables=True)[0]
        assert flight.table is not None
        got[kind] = flight_metrics(cfg, flight.table, flight.summary)
    hybrid, sign = got["hybrid"], got["discontinuous"]
    assert hybrid["h0_eta1_0"] == pytest.approx(-math.cos(math.radians(87.5)), abs=2e-3)
    assert hybrid["jumps"] == 0 and hybrid["h_switches"] == 0
    assert hybrid["wasted_rotation_deg"] == pytest.approx(10.0, abs=0.5)
    assert sign["jumps"] == 1 and sign["h_switches"] == 0 and sign["eta1_sign_changes"] == 0
    assert sign["wasted_rotation_deg"] < 0.5
    for m in got.values():  # the transient ends under 16 deg, well before 3 s
        assert 0.5 < m["attitude_transient_s"] < 2.0 and m["h_switches_per_s"] == 0.0


def test_the_summary_reports_the_transient_per_controller_and_reads_older_results():
    """Means, maxima and percentiles of the columns, per controller; a results table written
    before the columns existed summarises to None, shown as '-'."""
    base = {"feasible": "true", "converged": "true", "convergence_time_s": "4.0",
            "rms_err_after_10s_m": "0.003", "rate_cmd_step_rms_deg_s": "40.0",
            "altitude_lost_m": "0.1"}
    rows = [{**base, "flight": str(i), "controller.kind": kind, "jumps": cell(jumps),
             "h_switches": cell(sw), "h_switches_per_s": cell(rate),
             "eta1_sign_changes": cell(sc), "wasted_rotation_deg": cell(wasted)}
            for i, (kind, jumps, sw, rate, sc, wasted) in enumerate([
                ("hybrid", 0, 0, 0.0, 1, 10.0), ("hybrid", 0, 0, 0.0, 0, 0.0),
                ("discontinuous", 1, 0, 0.0, 0, 0.0), ("discontinuous", 3, 2, 4.0, 2, 6.0)])]
    spec = load_spec(ROOT / "config" / "sweeps" / "near_180.yaml")
    summary = sweep_summary(spec, rows, Path("out"))
    hybrid, sign = summary["controllers"]["hybrid"], summary["controllers"]["discontinuous"]
    assert hybrid["jumps_per_flight"] == 0.0 and sign["jumps_per_flight"] == 2.0
    assert hybrid["eta1_sign_changes_per_flight"] == 0.5
    assert sign["h_switches_per_s"] == {"mean": 2.0, "max": 4.0}
    assert sign["flights_with_h_switches"] == 1 and hybrid["flights_with_h_switches"] == 0
    assert hybrid["wasted_rotation_deg"] == {"median": 5.0, "p90": 9.0, "max": 10.0}
    lines = format_table(summary).splitlines()
    assert "wasted rot median / p90 / max [deg]" in lines[1]
    assert lines[3].split()[-9:] == ["0.00", "0.00", "/", "0.00", "5.0", "/", "9.0", "/", "10.0"]
    older = [{k: v for k, v in r.items() if k in base or k == "flight"} for r in rows]
    old = sweep_summary(spec, older, Path("out"))
    assert old["jumps_per_flight"] is None and old["wasted_rotation_deg"]["median"] is None
    assert format_table(old).splitlines()[2].split()[-9:] == ["-", "-", "/", "-", "-", "/", "-",
                                                             "/", "-"]
