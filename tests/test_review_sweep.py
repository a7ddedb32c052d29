"""``gcs-hybrid review SWEEP_DIR``: a sweep directory is recognised and reviewed as a sweep (its
summary table, its failure cases each with the command that replays it alone, its figures, --json
and --html), a run directory as before; the Pareto front keeps exactly the undominated points."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as hst
from matplotlib.image import imread

from gcs_hybrid.cli import main
from gcs_hybrid.review.sweep_plots import fig_tracking_vs_chatter, pareto_front
from gcs_hybrid.study.chunks import read_rows
from gcs_hybrid.study.execution import in_process
from gcs_hybrid.study.expand import replay_command
from gcs_hybrid.study.report import by_controller
from gcs_hybrid.study.runner import identity, run_sweep, spec_from_identity
from gcs_hybrid.study.spec import load_spec
from tests import review_synthetic as syn

#: Its module-scoped fixtures are computed once: the whole module on one worker.
pytestmark = pytest.mark.xdist_group("test_review_sweep")

ROOT = Path(__file__).resolve().parent.parent
HOVER = str(ROOT / "config" / "scenarios" / "upside_down.yaml")

#: 2 starts at each of 4 grid points (2 gains x 2 levels), 14 s each (about 1 s to fly):
#: ``converged`` asks for the last 10 s within 10 cm: the first start (rolled 9 deg) converges
#: in under 3 s, the second (58 deg) takes 7-12 s, so its four flights fail.
GRID = {"base": HOVER, "samples": 2, "seed": 0, "chunk_size": 8,
        "set": {"sim.duration_s": 14.0, "plant.floor": False},
        "grid": {"gains.kw": [20.0, 40.0], "controller.level": ["full", "kinematic"]},
        "random": {"plant.initial_position_m": {"ball": 0.5},
                   "controller.h0": {"choice": [-1, 1]}, "mocap.seed": {"integers": [0, 999]},
                   "gains.kq": {"uniform": [3.5, 4.5]}, "gains.kp": {"log_uniform": [2.5, 3.5]}},
        "attitude": {"axis": [1, 0, 0], "angle_deg": [0.0, 180.0]}}
FIGURES = {"convergence_cdf", "convergence_vs_attitude", "tracking_vs_chatter", "wasted_rotation"}


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    base = tmp_path_factory.mktemp("sweep")
    spec_file = base / "grid.yaml"
    spec_file.write_text(yaml.safe_dump(GRID, sort_keys=False))
    spec = load_spec(spec_file)
    run_sweep(spec, base / "out", in_process)
    return spec, base / "out"


def _not_converged(out: Path) -> list[int]:
    return [int(r["flight"]) for r in read_rows(out / "results.csv") if r["converged"] != "true"]


def test_the_sweep_has_converged_and_failed_flights(sweep):
    _, out = sweep
    assert _not_converged(out) == [4, 5, 6, 7]


def test_a_sweep_dir_spec_is_read_back_as_the_spec_it_was_flown_from(sweep):
    spec, _ = sweep
    data = json.loads(json.dumps(identity(spec)))
    assert spec_from_identity(data, spec.name, spec.base) == spec


def test_review_shows_the_summary_and_every_failure_with_its_replay(sweep, capsys, tmp_path):
    spec, out = sweep
    assert main(["review", str(out), "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert text.startswith(f"sweep {spec.name}: 8 of 8 flights")
    for name in ("all", "full", "kinematic"):
        assert any(line.startswith(name) for line in text.splitlines()), name
    failed = _not_converged(out)
    assert f"failures: {len(failed)}" in text
    for i in failed:
        assert f"flight {i} (not converged): {replay_command(spec, i)}" in text


def test_the_figures_are_written_into_the_sweep_dir_and_not_blank(sweep, capsys):
    _, out = sweep
    assert main(["review", str(out)]) == 0
    assert {p.stem for p in (out / "review").glob("*.png")} == FIGURES
    for path in (out / "review").glob("*.png"):
        img = imread(path)[..., :3]
        assert img.shape[0] > 300 and img.shape[1] > 300, path.name
        assert np.ptp(img) > 0.5 and img.std() > 0.02, f"{path.name} is blank"
        rgb = np.round(255 * img).astype(np.int32) @ np.array([1 << 16, 1 << 8, 1])
        assert len(np.unique(rgb)) > 50, f"{path.name} has hardly any colours"


def test_json_prints_the_summary_and_the_failures_with_their_replays(sweep, capsys, tmp_path):
    spec, out = sweep
    assert main(["review", str(out), "--json", "--out", str(tmp_path)]) == 0
    data = json.loads(capsys.readouterr().out)
    summary = json.loads((out / "summary.json").read_text())
    assert {k: v for k, v in data.items() if k != "failures"} == summary
    assert set(summary["controllers"]) == {"full", "kinematic"}
    assert data["failures"] == [{"flight": i, "reason": "not converged",
                                 "replay": replay_command(spec, i)} for i in _not_converged(out)]


def test_html_is_one_file_with_the_figures_and_the_failures(sweep, capsys, tmp_path):
    spec, out = sweep
    assert main(["review", str(out), "--html", "--out", str(tmp_path)]) == 0
    page = (tmp_path / "review.html").read_text()
    assert page.count('src="data:image/png;base64,') == len(FIGURES)
    assert f"<h2>Failures ({len(_not_converged(out))})</h2>" in page
    assert "gcs-hybrid sim " in page and "src=\"http" not in page


def test_tracking_against_chatter_has_one_point_per_grid_point_with_converged_flights(sweep):
    spec, out = sweep
    rows = read_rows(out / "results.csv")
    points = {int(r["flight"]) % spec.grid_size for r in rows if r["converged"] == "true"}
    fig = fig_tracking_vs_chatter(spec, rows)
    assert sum(len(line.get_xdata()) for line in fig.axes[0].get_lines()) == len(points)


def test_rows_group_by_the_controller_keys_they_vary():
    rows = [{"controller.kind": "hybrid", "controller.level": "full"},
            {"controller.kind": "geometric", "controller.level": "full"},
            {"controller.kind": "hybrid", "controller.level": "full"}]
    assert by_controller(rows) == {"hybrid/full": [rows[0], rows[2]],
                                   "geometric/full": [rows[1]]}
    assert by_controller([{"flight": "0"}]) == {}


def test_a_sweep_dir_beside_other_paths_is_one_line_and_exit_status_2(sweep, capsys):
    _, out = sweep
    assert main(["review", str(out), str(out)]) == 2
    assert capsys.readouterr().err.strip().endswith("expected it alone, got 2 paths")


def test_an_unfinished_sweep_dir_is_one_line_and_exit_status_2(tmp_path, capsys):
    (tmp_path / "sweep.json").write_text("{}")
    assert main(["review", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "summary.json" in err and len(err.splitlines()) == 1


def test_a_run_dir_is_still_reviewed_as_a_run(tmp_path, capsys):
    run = syn.write_run(tmp_path / "run", h0=1)
    assert main(["review", str(run.path)]) == 0
    text = capsys.readouterr().out
    assert text.splitlines()[0].startswith("run ") and "failures" not in text
    assert (run.path / "review" / "attitude.png").is_file()


_coords = hst.lists(hst.tuples(hst.integers(0, 6), hst.integers(0, 6)), min_size=0, max_size=30)


@settings(max_examples=200, deadline=None)
@given(points=_coords)
def test_the_pareto_front_keeps_exactly_the_undominated_points(points):
    x = np.array([p[0] for p in points], dtype=float)
    y = np.array([p[1] for p in points], dtype=float)
    keep = pareto_front(x, y)

    def dominates(j: int, i: int) -> bool:
        return x[j] <= x[i] and y[j] <= y[i] and (x[j] < x[i] or y[j] < y[i])

    for i in range(len(points)):
        if keep[i]:
            assert not any(dominates(j, i) for j in range(len(points))), (i, points)
        else:
            assert any(keep[j] and dominates(j, i) for j in range(len(points))), (i, points)
