"""``gcs-hybrid sweep``: a spec is checked like a config (one line naming the key); each
flight's overrides are a pure function of (spec, index) that replays alone as ``gcs-hybrid sim``;
the attitude draws are uniform on SO(3); the figures are read from the control table by name;
a sweep writes each chunk as it finishes and, run again, flies only the chunks not done."""

from __future__ import annotations

import json
import math
import shlex
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as hst

from gcs_hybrid.cli import main
from gcs_hybrid.config import load_config, parse_overrides
from gcs_hybrid.errors import RunDirError
from gcs_hybrid.rotations import euler_zyx_to_matrix
from gcs_hybrid.runlog.schema import CONTROL
from gcs_hybrid.study.chunks import chunk_path, read_rows
from gcs_hybrid.study.execution import in_process
from gcs_hybrid.study.expand import check_spec, flight_config, flight_overrides, replay_command
from gcs_hybrid.study.metrics import flight_metrics
from gcs_hybrid.study.report import Progress, progress_line
from gcs_hybrid.study.runner import run_sweep
from gcs_hybrid.study.spec import load_spec

#: Its module-scoped fixtures are computed once: the whole module on one worker.
pytestmark = pytest.mark.xdist_group("test_sweep")

ROOT = Path(__file__).resolve().parent.parent
PAPER = str(ROOT / "config" / "scenarios" / "paper_yaw175_hpos.yaml")
HOVER = str(ROOT / "config" / "scenarios" / "upside_down.yaml")

#: A cheap sweep: 6 random starts of 2 s in chunks of 2 (about 1 s to fly).
CHEAP = {"base": HOVER, "samples": 6, "seed": 3, "chunk_size": 2,
         "set": {"sim.duration_s": 2.0, "plant.floor": False}, "attitude": "uniform",
         "random": {"plant.initial_position_m": {"ball": 1.0}, "controller.h0": {"choice": [-1, 1]},
                    "mocap.seed": {"integers": [0, 1000]}}}


def _spec_file(tmp_path: Path, data: dict, name: str = "spec") -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.mark.parametrize(("change", "message"), [
    ({"samples": 0}, "samples: expected an integer >= 1, got 0"),
    ({"gridd": {}}, "gridd: unknown key (expected one of: base, samples"),
    ({"base": None}, "base: expected the path of a scenario YAML, got None"),
    ({"base": "no/such.yaml"}, "/no/such.yaml: cannot read (No such file or directory)"),
    ({"grid": {"gains.kw": 3}}, "grid.gains.kw: expected a non-empty list of values, got 3"),
    ({"grid": {"gains.kw": [-1.0]}}, "flight 0: gains.kw: expected a gain > 0, got -1.0"),
    ({"grid": {"gains.kww": [1.0]}}, "flight 0: gains.kww: unknown key"),
    ({"random": {"gains.kq": {"uniform": [8, 2]}}},
     "random.gains.kq.uniform: expected [low, high], low <= high, got [8, 2]"),
    ({"random": {"gains.kq": {"normal": [0, 1]}}},
     "random.gains.kq: expected a mapping of one distribution: uniform, log_uniform"),
    ({"random": {"gains.kq": {"log_uniform": [0, 1]}}},
     "random.gains.kq.log_uniform: expected [low, high], 0 < low <= high, got [0, 1]"),
    ({"random": {"plant.nothing_m": {"ball": 1.0}}},
     "random.plant.nothing_m: expected a config key (section.key), got 'plant.nothing_m'"),
    ({"random": {"gains.kq": {"ball": 1.0}}},
     "random.gains.kq.center: expected a list of numbers (a vector config key), got 4.0"),
    ({"attitude": {"axis": [0, 0, 0], "angle_deg": [0, 1]}},
     "attitude.axis: expected a non-zero vector [x, y, z] (NED), got [0, 0, 0]"),
    ({"attitude": "random"}, "attitude: expected 'uniform' or {axis: [x, y, z], angle_deg"),
    ({"grid": {"sim.duration_s": [1.0]}},
     "grid.sim.duration_s: expected a key in one of set, grid and random, got it in set too"),
    ({"set": {"sim.duration_s": 2.0, "plant.initial_roll_deg": 10.0}},
     "set.plant.initial_roll_deg: expected no initial Euler angle beside attitude"),
])
def test_a_bad_spec_is_one_line_naming_the_key_and_exit_status_2(tmp_path, capsys, change,
                                                                 message):
    path = _spec_file(tmp_path, {**CHEAP, **change})
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gcs-hybrid: ") and message in err and err.count("\n") == 1, err
    assert not (tmp_path / "out").exists()  # nothing flown, nothing written


SPEC_AXES = {"base": PAPER, "samples": 50, "seed": 7,
             "grid": {"gains.kw": [20.0, 40.0], "controller.level": ["full", "kinematic"]},
             "random": {"gains.kq": {"log_uniform": [2.0, 8.0]},
                        "plant.initial_velocity_m_s": {"ball": 3.0, "center": [0, 0, 0]},
                        "plant.wind.gust_m_s": {"uniform": [0.0, 0.5]}},
             "attitude": {"axis": [0, 0, 1], "angle_deg": [175.0, 185.0]}}


@pytest.fixture(scope="module")
def spec_axes(tmp_path_factory):
    return load_spec(_spec_file(tmp_path_factory.mktemp("spec"), SPEC_AXES))


@settings(max_examples=40, deadline=None)
@given(i=hst.integers(0, 199), j=hst.integers(0, 199))
def test_a_flights_overrides_depend_on_the_spec_and_its_index_alone(spec_axes, i, j,
                                                                    tmp_path_factory):
    first = flight_overrides(spec_axes, i)
    flight_overrides(spec_axes, j)  # whatever was drawn before
    again = load_spec(_spec_file(tmp_path_factory.mktemp("again"), SPEC_AXES))
    assert flight_overrides(again, i) == first
    # The 4 grid points of one draw fly the same random values.
    same_draw = flight_overrides(spec_axes, 4 * (i // 4) + (i + 1) % 4)
    drawn = [k for k in first if not k.startswith(("gains.kw", "controller.level"))]
    assert {k: first[k] for k in drawn} == {k: same_draw[k] for k in drawn}


def test_the_grid_varies_fastest_and_every_point_is_flown(spec_axes):
    points = [(flight_overrides(spec_axes, i)["gains.kw"],
               flight_overrides(spec_axes, i)["controller.level"]) for i in range(4)]
    assert points == [(20.0, "full"), (20.0, "kinematic"), (40.0, "full"), (40.0, "kinematic")]
    assert spec_axes.flights == 200


def test_a_new_axis_leaves_the_others_draws_as_they_were(tmp_path):
    more = {**SPEC_AXES, "random": {**SPEC_AXES["random"],
                                    "vehicle.mass_kg": {"uniform": [0.07, 0.09]}}}
    a = load_spec(_spec_file(tmp_path, SPEC_AXES, "a"))
    b = load_spec(_spec_file(tmp_path, more, "b"))
    for i in (0, 17, 199):
        oa, ob = flight_overrides(a, i), flight_overrides(b, i)
        assert 0.07 <= ob.pop("vehicle.mass_kg") <= 0.09
        assert oa == ob


def test_any_flight_replays_alone_as_gcs_hybrid_sim_with_the_same_config(spec_axes):
    for i in (0, 3, 101):
        words = shlex.split(replay_command(spec_axes, i))
        assert words[:3] == ["gcs-hybrid", "sim", PAPER]
        sets = [w for k, w in zip(words, words[1:], strict=False) if k == "--set"]
        assert load_config(PAPER, parse_overrides(sets)) == flight_config(spec_axes, i)


def test_attitudes_about_an_axis_stay_about_it_within_the_range(spec_axes):
    for i in range(0, 200, 4):
        o = flight_overrides(spec_axes, i)
        R = euler_zyx_to_matrix(*np.radians([o["plant.initial_yaw_deg"],
                                             o["plant.initial_pitch_deg"],
                                             o["plant.initial_roll_deg"]]))
        assert R[:, 2] == pytest.approx([0.0, 0.0, 1.0], abs=1e-9)  # about NED z
        assert 175.0 <= math.degrees(math.atan2(R[1, 0], R[0, 0])) % 360.0 <= 185.0


def test_uniform_attitudes_are_uniform_on_so3(tmp_path):
    """Haar measure: the rotation angle has the CDF (theta - sin theta) / pi and E[R] = 0."""
    n = 3000
    spec = load_spec(_spec_file(tmp_path, {"base": PAPER, "samples": n, "attitude": "uniform"}))
    R = np.array([euler_zyx_to_matrix(*np.radians([o["plant.initial_yaw_deg"],
                                                   o["plant.initial_pitch_deg"],
                                                   o["plant.initial_roll_deg"]]))
                  for o in (flight_overrides(spec, i) for i in range(n))])
    theta = np.sort(np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    cdf = (theta - np.sin(theta)) / np.pi
    ks = np.max(np.abs(cdf - np.arange(1, n + 1) / n))
    assert ks < 1.63 / math.sqrt(n)  # Kolmogorov-Smirnov at 1 %
    assert np.max(np.abs(R.mean(axis=0))) < 5 * math.sqrt(1 / (3 * n))  # each entry: var 1/3


def test_a_ball_draw_is_uniform_in_the_ball_about_its_center(tmp_path):
    """Uniform in a 3-D ball of radius 2: inside it, and 1/8 of the draws within radius 1."""
    n = 4000
    spec = load_spec(_spec_file(tmp_path, {"base": HOVER, "samples": n, "random": {
        "plant.initial_position_m": {"ball": 2.0}}}))
    p = np.array([flight_overrides(spec, i)["plant.initial_position_m"] for i in range(n)])
    r = np.linalg.norm(p - [0.0, 0.0, -30.0], axis=1)  # the base's initial position
    assert np.all(r <= 2.0)
    assert np.mean(r <= 1.0) == pytest.approx(1 / 8, abs=5 * math.sqrt(1 / 8 * 7 / 8 / n))


def test_the_figures_are_read_from_the_control_table():
    """10 s at 50 Hz: the error 1 m until 4 s, then 2 cm; rolls +-10 deg/s alternating after
    4 s; two steps at the thrust limit and three at the roll-rate limit; 2 m up, lowest 1.5 m."""
    t = np.arange(501) / 50.0
    n = len(t)
    p = np.zeros((n, 3))
    p[:, 2] = -2.0 + 0.5 * np.sin(np.pi * t / 10.0)
    pd = p.copy()
    pd[:, 0] -= np.where(t < 4.0, 1.0, 0.02)
    w_cmd = np.zeros((n, 3))
    w_cmd[:, 0] = np.where(t < 4.0, 0.0, np.radians(10.0) * (-1.0) ** np.arange(n))
    w_cmd[[10, 20, 30], 0] = np.radians(250.0)
    thrust = np.full(n, 0.8)
    thrust[[5, 6]] = 1.37
    eta1 = np.full(n, 0.5)
    table = np.zeros((n, CONTROL.width))
    table[:, CONTROL.index("t")] = t
    table[:, CONTROL.span("p")], table[:, CONTROL.span("pd")] = p, pd
    table[:, CONTROL.span("w_cmd")], table[:, CONTROL.index("thrust_cmd_N")] = w_cmd, thrust
    table[:, CONTROL.index("eta1")] = eta1
    cfg = load_config(PAPER, {"controller.h0": -1})
    m = flight_metrics(cfg, table, {"converged": True, "convergence_time_s": 4.0, "jumps": 2})
    after = t >= 4.0
    assert m["convergence_time_s"] == 4.0 and m["jumps"] == 2 and m["converged"]
    assert m["rms_err_after_convergence_m"] == pytest.approx(0.02)
    assert m["max_err_after_convergence_m"] == pytest.approx(0.02)
    # Roll +-10 deg/s, pitch 0: RMS over both axes 10 / sqrt(2); steps of 20 deg/s.
    assert m["rate_cmd_rms_deg_s"] == pytest.approx(10.0 / math.sqrt(2))
    assert m["rate_cmd_step_rms_deg_s"] == pytest.approx(20.0 / math.sqrt(2))
    assert np.sum(after) > 100
    assert m["time_at_thrust_limit_s"] == pytest.approx(2 / 50.0)
    assert m["time_at_rate_limit_s"] == pytest.approx(3 / 50.0)
    assert m["min_altitude_m"] == pytest.approx(1.5)
    assert m["altitude_lost_m"] == pytest.approx(0.5)
    assert m["initial_attitude_error_deg"] == pytest.approx(120.0)  # 2 acos(0.5)
    assert m["h0_eta1_0"] == -0.5
    # The error stays at 120 deg with h = 0 throughout: a transient of the whole flight, no
    # switch, nothing wasted (the definitions: tests/test_attitude_transient.py).
    assert m["attitude_transient_s"] == 10.0 and m["h_switches"] == 0
    assert m["eta1_sign_changes"] == 0 and m["wasted_rotation_deg"] == 0.0


def test_the_progress_line_counts_and_gives_an_eta():
    line = progress_line(Progress(total=400, done=120, flown=100, elapsed_s=60.0))
    assert "120/400 flights" in line and "30%" in line
    assert "100.0 flights/min" in line and "ETA 2 min 48 s" in line  # 280 flights at 100 / min
    assert "ETA --" in progress_line(Progress(400, 0, 0, 0.0))


def _flown(counter: list[int]):
    def execute(fn, jobs):
        for job in jobs:
            counter.append(job.index)
            yield job, fn(job)
    return execute


def test_a_killed_sweep_resumes_without_flying_its_finished_chunks_again(tmp_path):
    spec = load_spec(_spec_file(tmp_path, CHEAP))
    whole = run_sweep(spec, tmp_path / "whole", in_process)
    assert (whole.chunks_flown, whole.chunks_done_before) == (3, 0)

    def killed_after_one(fn, jobs):
        yield jobs[0], fn(jobs[0])
        raise KeyboardInterrupt  # the operator's Ctrl-C, or a kill, while chunk 1 flies

    out = tmp_path / "killed"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out, killed_after_one)
    assert chunk_path(out, 0).is_file() and not chunk_path(out, 1).exists()
    assert not (out / "results.csv").exists()
    chunk_path(out, 1).with_suffix(".csv.tmp").write_text("flight\n2\n")  # a write cut short
    stamp = chunk_path(out, 0).stat().st_mtime_ns
    flown: list[int] = []
    run = run_sweep(spec, out, _flown(flown))
    assert flown == [1, 2] and (run.chunks_flown, run.chunks_done_before) == (2, 1)
    assert chunk_path(out, 0).stat().st_mtime_ns == stamp
    assert (out / "results.csv").read_text() == (tmp_path / "whole" / "results.csv").read_text()
    flown.clear()
    assert run_sweep(spec, out, _flown(flown)).chunks_flown == 0 and flown == []


def test_limit_flies_the_first_flights_and_a_later_run_completes_the_partial_chunk(tmp_path,
                                                                                  capsys):
    path, out = _spec_file(tmp_path, CHEAP), tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "0", "--limit", "3",
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["flights"] == 3 and summary["flights_in_spec"] == 6
    assert [r["flight"] for r in read_rows(Path(summary["results"]))] == ["0", "1", "2"]
    flown: list[int] = []
    run = run_sweep(load_spec(path), out, _flown(flown))
    assert flown == [1, 2] and run.summary["flights"] == 6  # chunk 1 held flight 2 only


def test_json_summary_has_the_counts_the_results_path_and_each_controller(tmp_path, capsys):
    spec = {**CHEAP, "samples": 2, "grid": {"controller.level": ["full", "kinematic"],
                                            "vehicle.mass_kg": [0.08, 0.2]}}
    out = tmp_path / "out"
    assert main(["sweep", str(_spec_file(tmp_path, spec)), "--out", str(out), "--workers", "1",
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["flights"] == 8 and isinstance(summary["converged"], int)
    assert summary["results"] == str(out / "results.csv") and (out / "summary.json").is_file()
    assert set(summary["controllers"]) == {"full", "kinematic"}
    assert [c["flights"] for c in summary["controllers"].values()] == [4, 4]
    rows = read_rows(out / "results.csv")
    # 0.2 kg needs more than the 1.37 N (eq. 59): such a flight is listed, not flown.
    assert {r["vehicle.mass_kg"]: r["feasible"] for r in rows} == {"0.08": "true",
                                                                   "0.2": "false"}
    assert summary["feasible"] == 4


def test_a_directory_of_another_sweep_is_refused(tmp_path):
    out = tmp_path / "out"
    run_sweep(load_spec(_spec_file(tmp_path, {**CHEAP, "samples": 2})), out, in_process)
    other = load_spec(_spec_file(tmp_path, {**CHEAP, "samples": 2, "seed": 4}, "other"))
    with pytest.raises(RunDirError, match="another sweep's"):
        run_sweep(other, out, in_process)


def test_ctrl_c_keeps_the_finished_chunks_says_so_and_exits_130(tmp_path, capsys, monkeypatch):
    import gcs_hybrid.study.command as command

    def interrupted(spec, out, execute, limit, progress):
        raise KeyboardInterrupt

    monkeypatch.setattr(command, "run_sweep", interrupted)
    out = tmp_path / "out"
    path = _spec_file(tmp_path, CHEAP)
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 130
    err = capsys.readouterr().err.strip()
    assert err == (f"gcs-hybrid: sweep interrupted; its finished chunks are kept in {out}, the "
                   "same command resumes it")


@pytest.mark.parametrize("path", sorted(Path("config/sweeps").glob("*.yaml")), ids=lambda p: p.stem)
def test_every_ready_sweep_spec_loads_and_builds_its_flights(path):
    spec = load_spec(path)
    check_spec(spec)  # every grid point's config, as a sweep does before it writes anything
    for i in (0, spec.flights - 1):
        assert flight_config(spec, i).sim.duration_s == spec.base_config.replace(
            dict(spec.fixed)).sim.duration_s
