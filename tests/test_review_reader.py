"""Reading a run for review: a log cut short by a crash is read up to its last complete row,
line or frame and the cut is reported; missing optional files are reported, not fatal; input
that cannot be reviewed at all is one ReviewError naming the file."""

from __future__ import annotations

import shutil

import pytest

from gcs_hybrid.review.metrics import run_metrics
from gcs_hybrid.review.run_reader import ReviewError, read_run
from gcs_hybrid.review.tlog import read_tlog
from tests import review_synthetic as syn

#: Its module-scoped fixtures are computed once: the whole module on one worker.
pytestmark = pytest.mark.xdist_group("test_review_reader")


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    return syn.write_run(tmp_path_factory.mktemp("src") / "run").path


@pytest.fixture
def run_dir(source, tmp_path):
    return shutil.copytree(source, tmp_path / "run")


def _cut_inside_line(path, line_no, keep):
    """Keep ``path`` up to ``keep`` characters into its line ``line_no`` (0 = first)."""
    lines = path.read_text().split("\n")
    path.write_text("\n".join(lines[:line_no]) + "\n" + lines[line_no][:keep])


def test_a_control_csv_cut_mid_row_is_reviewed_up_to_its_last_complete_row(run_dir):
    _cut_inside_line(run_dir / "control.csv", 1001, 40)  # header + 1000 rows, then 40 chars
    run = read_run(run_dir)
    assert len(run.table["t"]) == 1000 and run.table["t"][-1] == 999 * syn.DT
    (cut,) = run.cuts
    assert cut.file == "control.csv" and "cut mid-row" in cut.message
    assert "reviewed up to row 1000, t = 15.609 s" in cut.message
    m = run_metrics(run)
    assert m["cut"] is True and m["duration_s"] == 999 * syn.DT
    assert m["convergence_time_s"] == 6.0 + syn.DT
    assert any("control.csv: cut mid-row" in n for n in m["notes"])


def test_a_last_row_without_its_line_end_counts_as_cut(run_dir):
    path = run_dir / "control.csv"
    path.write_text(path.read_text()[:-1])  # all fields there, but the last one may be short
    run = read_run(run_dir)
    assert len(run.table["t"]) == syn.N - 1 and [c.file for c in run.cuts] == ["control.csv"]


def test_an_events_file_cut_mid_line_keeps_the_events_before(run_dir):
    _cut_inside_line(run_dir / "events.jsonl", 10, 20)  # inside the failsafe event
    run = read_run(run_dir)
    assert len(run.events) == 10 and run.events[-1]["phase"] == "landing"
    assert [(c.file, c.kind) for c in run.cuts] == [("events.jsonl", "cut")]


def test_a_tlog_cut_mid_frame_is_read_up_to_its_last_complete_frame(run_dir):
    path = run_dir / "link.tlog"
    whole = read_tlog(path)
    data = path.read_bytes()
    path.write_bytes(data[:-7])  # the last record is SET_ATTITUDE_TARGET
    cut = read_tlog(path)
    assert cut.cut and not whole.cut
    assert len(cut.messages["SET_ATTITUDE_TARGET"].t) == syn.LINK_SETPOINTS - 1
    assert len(cut.messages["ATTITUDE"].t) == len(whole.messages["ATTITUDE"].t)
    (note,) = read_run(run_dir).cuts
    assert note.file == "link.tlog" and "cut mid-frame" in note.message
    assert f"reviewed up to byte {cut.complete_bytes}" in note.message
    assert cut.complete_bytes < len(data) - 7


def test_missing_optional_files_and_columns_are_reported_not_fatal(run_dir):
    for name in ("events.jsonl", "summary.json", "config.yaml", "link.tlog"):
        (run_dir / name).unlink()
    lines = (run_dir / "control.csv").read_text().splitlines()
    cols = lines[0].split(",")
    keep = [i for i, c in enumerate(cols) if not c.startswith(("b1_", "b2_", "t_"))]
    (run_dir / "control.csv").write_text(
        "\n".join(",".join(row.split(",")[i] for i in keep) for row in lines) + "\n")
    run = read_run(run_dir)
    missing = {n.file for n in run.notes if n.kind == "missing"}
    assert missing == {"events.jsonl", "summary.json", "config.yaml", "link.tlog", "control.csv"}
    m = run_metrics(run)
    assert "latency_p50_ms" not in m and "thrust_at_limit_share" not in m  # no t_*, no limits
    assert m["convergence_time_s"] == 6.0 + syn.DT
    assert any("no column(s) b1_x" in n for n in m["notes"])


def test_a_malformed_events_line_is_skipped_and_reported(run_dir):
    path = run_dir / "events.jsonl"
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0], "not json", *lines[1:]]) + "\n")
    run = read_run(run_dir)
    assert len(run.events) == len(syn.EVENTS)
    assert [str(n) for n in run.notes if n.kind == "bad"] == [
        "events.jsonl: line(s) 2 are not objects with 't' and 'event'; skipped"]


@pytest.mark.parametrize(("setup", "message"), [
    (lambda d: shutil.rmtree(d), "no such file or directory; expected a run directory"),
    (lambda d: [(d / n).unlink() for n in ("control.csv", "link.tlog")],
     "expected a run directory with control.csv, or a single .tlog (found 0)"),
    (lambda d: (d / "control.csv").write_text("1,2,3\n4,5,6\n"),
     "control.csv: expected a header row of column names (t, p_x, ...)"),
])
def test_input_that_cannot_be_reviewed_names_the_file(run_dir, setup, message):
    setup(run_dir)
    with pytest.raises(ReviewError, match=message.replace("(", r"\(").replace(")", r"\)")
                       .replace(".", r"\.")):
        read_run(run_dir)


def test_a_directory_holding_only_a_tlog_is_reviewed_for_what_it_holds(run_dir, tmp_path):
    only = tmp_path / "flight"
    only.mkdir()
    shutil.copy(run_dir / "link.tlog", only / "flight.tlog")
    m = run_metrics(read_run(only))
    assert m["label"] == "flight"
    assert m["attitude_source"] == f"tlog ATTITUDE ({syn.LINK_ATTITUDE_FRAMES} samples)"
    assert m["position_source"] == (f"tlog LOCAL_POSITION_NED ({syn.LINK_POSITION_FRAMES} "
                                    "samples)")
    assert m["thrust_setpoint_min"] == m["thrust_setpoint_max"] == pytest.approx(0.55)
    assert m["set_attitude_target_count"] == syn.LINK_SETPOINTS
    assert "convergence_time_s" not in m and "failsafe_events" not in m
