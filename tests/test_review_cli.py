"""``gcs-hybrid review``: the table, the figures in RUN_DIR/review, --json with summary.json's
keys, one self-contained --html file, a real ``gcs-hybrid sim`` run, and one-line errors."""

from __future__ import annotations

import json

import pytest

from gcs_hybrid.cli import main
from gcs_hybrid.review.metrics import run_metrics
from gcs_hybrid.review.plots import PLOTS
from gcs_hybrid.review.report import format_table
from gcs_hybrid.review.run_reader import read_run
from tests import review_synthetic as syn

#: Its module-scoped fixtures are computed once: the whole module on one worker.
pytestmark = pytest.mark.xdist_group("test_review_cli")


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "run"
    assert main(["sim", "config/scenarios/paper_yaw175_hneg.yaml", "--out", str(out),
                 "--set", "sim.duration_s=12", "--set", "controller.level=kinematic"]) == 0
    return out


def test_review_of_a_sim_run_prints_the_table_and_writes_the_figures(sim_run, capsys):
    capsys.readouterr()
    assert main(["review", str(sim_run)]) == 0
    text = capsys.readouterr().out
    for row in ("convergence time [s]", "max |e| after 10 s [mm]", "jumps of h",
                "thrust at a limit [%]", "latency p50/p99/max [ms]", "failsafe events"):
        assert row in text
    assert "link.tlog: not present" in text
    assert {p.stem for p in (sim_run / "review").glob("*.png")} == {n for n, _ in PLOTS}


def test_json_has_the_values_of_summary_json_under_its_keys(sim_run, capsys):
    capsys.readouterr()
    assert main(["review", str(sim_run), "--json", "--out", str(sim_run / "j")]) == 0
    metrics = json.loads(capsys.readouterr().out)
    summary = json.loads((sim_run / "summary.json").read_text())
    shared = set(metrics) & set(summary)
    assert {"max_abs_err_after_10s_m", "rms_err_after_10s_m", "jumps", "yaw_travel_deg",
            "thrust_cmd_min_N", "thrust_cmd_max_N", "duration_s", "converged"} <= shared
    for key in shared:  # control.csv holds 9 significant digits
        if isinstance(summary[key], str | bool):
            assert metrics[key] == summary[key], key
        else:
            assert metrics[key] == pytest.approx(summary[key], rel=1e-6, abs=1e-8), key
    assert metrics["yaw_travel_deg"] > 90  # h0 = -1 from 175 deg: the long way round


def test_several_runs_and_html_make_one_self_contained_file(tmp_path, capsys):
    a = syn.write_run(tmp_path / "hpos", h0=1).path
    b = syn.write_run(tmp_path / "hneg", h0=-1).path
    out = tmp_path / "cmp"
    assert main(["review", str(a), str(b), "--out", str(out), "--html", "--json"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert [m["label"] for m in metrics] == ["hpos (h0 = +1)", "hneg (h0 = -1)"]
    page = (out / "review.html").read_text()
    assert page.count('src="data:image/png;base64,') == len(PLOTS)
    assert "hneg (h0 = -1)" in page and "<img" in page and 'src="http' not in page


def test_a_tlog_file_is_reviewed_beside_itself(tmp_path, capsys):
    path = tmp_path / "flight.tlog"
    syn.write_link_tlog(path)
    assert main(["review", str(path)]) == 0
    assert "tlog ATTITUDE" in capsys.readouterr().out
    assert (tmp_path / "flight-review" / "attitude.png").exists()


def test_a_cut_log_is_reported_in_the_table(tmp_path):
    run = syn.write_run(tmp_path / "run").path
    text = (run / "control.csv").read_text()
    (run / "control.csv").write_text(text[: len(text) // 2])
    table = format_table([run_metrics(read_run(run))])
    assert "log cut short             YES" in table and "control.csv: cut mid-row" in table


def _write(path, data: bytes):
    path.write_bytes(data)
    return path


@pytest.mark.parametrize(("make", "message"), [
    (lambda d: d / "nothing", "nothing: no such file or directory; expected a run directory"),
    (lambda d: d, "expected a run directory with control.csv, or a single .tlog (found 0)"),
    (lambda d: _write(d / "x.tlog", b"\x00" * 8 + b"no frame"),
     "x.tlog: cannot read: no MAVLink records (8-byte time + frame); expected a MAVLink tlog"),
])
def test_bad_input_is_one_line_naming_the_file_and_exit_status_2(tmp_path, capsys, make,
                                                                 message):
    assert main(["review", str(make(tmp_path))]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
