"""The bench's report (issue 20, "the bench prints ratios"): rows printed as they are measured
under one header, the columns aligned whatever the names, a summary of the targets, a JSON
document of every row and the machine, and ``--only`` / ``--quick`` choosing the sections.

The sections here are stand-ins (no measuring), except the last test's, which runs the real
``python -m bench`` on its cheapest section and reads only the document's shape."""

from __future__ import annotations

import io
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from bench.runner import Section, main, plan
from bench.table import Report, meets

ROOT = Path(__file__).resolve().parent.parent


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def _report(err: io.StringIO | None = None) -> tuple[Report, io.StringIO]:
    out = io.StringIO()
    return Report(out, err or io.StringIO()), out


def test_a_target_is_met_by_a_value_on_its_side_of_the_bound_and_never_by_nan():
    assert meets(3.0, "<= 3") and not meets(3.1, "<= 3")
    assert meets(100.0, ">= 100") and not meets(99.9, ">= 100")
    assert not meets(math.nan, "<= 3") and not meets(math.nan, ">= 100")


def test_the_header_is_printed_once_and_every_column_starts_where_its_header_does():
    report, out = _report()
    report.section("a", "first")
    report.row(("short", 1.5, "us", "<= 3"))
    report.row(("a much longer name of a figure, still within the column", 12345.678, "1/min",
                ">= 5000"))
    report.section("b", "second")
    report.row(("ratio", 17.0, "x", "<= 3"))
    lines = out.getvalue().splitlines()
    header = lines[0]
    assert [line for line in lines if line.startswith("figure")] == [header]
    assert [line for line in lines if line.startswith("==")] == ["== first", "== second"]
    rows = [line for line in lines if not line.startswith(("figure", "=="))]
    assert len(rows) == 3
    for line, unit, met in zip(rows, ("us", "1/min", "x"), ("yes", "yes", "NO"), strict=True):
        assert line.index(f" {unit} ") + 1 == header.index("unit")
        assert line.endswith(met) and line.rindex(met) == header.index("met")


def test_a_name_longer_than_its_column_is_wrapped_and_its_values_stay_in_their_columns():
    report, out = _report()
    report.section("a", "")
    name = "update, HybridController.update / kernel call (kinematic), medians, " * 2
    report.row((name.strip(), 17.25, "x", "<= 3"))
    header, *lines = out.getvalue().splitlines()
    assert len(lines) > 1
    # All of the name, in order, then the values.
    assert " ".join(" ".join(lines).split()) == f"{name.strip()} 17.250 x <= 3 NO"
    assert lines[-1].index(" x ") + 1 == header.index("unit")
    assert all(len(line) < header.index("measured") for line in lines[:-1])


def test_rows_appear_as_they_are_measured_and_progress_goes_to_the_error_stream():
    out, err = io.StringIO(), io.StringIO()
    seen_before: list[str] = []

    def measured(ctx):
        ctx.note("first figure")
        yield ("first", 1.0, "us")
        seen_before.append(out.getvalue())  # what was printed before the second is measured
        yield ("second", 2.0, "us")

    main([], [Section("s", "stand-in", measured)], out, err)
    assert "first" in seen_before[0] and "second" not in seen_before[0]
    assert "bench: s: first figure" in err.getvalue().splitlines()
    assert "first" not in err.getvalue().replace("first figure", "")


def test_on_a_terminal_the_progress_line_is_cleared_before_a_row_and_drawn_again_after():
    err = _Terminal()
    report, out = _report(err)
    report.section("s", "t")
    report.note("measuring")
    report.row(("x", 1.0, "us"))
    report.clear_note()
    assert "\n" not in err.getvalue()
    assert err.getvalue().split("\r\033[K") == ["", "bench: measuring", "bench: measuring", ""]


def test_the_summary_counts_the_targets_names_those_missed_and_what_was_skipped():
    report, out = _report()
    report.section("ratios", "ratios")
    report.row(("update / kernel call", 17.0, "x", "<= 3"))
    report.row(("kernel call", 2.5, "us"))
    report.row(("lockstep speed", 120.0, "x real time", ">= 100"))
    report.skip("ratios", "latency", "--quick")
    report.skip("soak", "soak", "--quick: long")
    report.summary(12.0)
    summary = out.getvalue().split("== summary")[1].splitlines()
    assert summary[0] == ": 1 of 2 targets met, 1 not met; 2 skipped; 12 s"
    assert summary[1].split() == ["not", "met:", "ratios:", "update", "/", "kernel", "call:",
                                  "17", "x", "(target", "<=", "3)"]
    assert summary[2].split() == ["skipped:", "ratios:", "latency;", "soak"]


def _stand_ins(log: list[str]) -> list[Section]:
    """Three sections that log their key when they run: two quick, one --quick skips."""
    def rows_of(key: str, rows: list[tuple]):
        def run(ctx):
            log.append(key)
            yield from rows
        return run

    return [Section("ratios", "ratios", rows_of("ratios", [("update / kernel", 16.0, "x", "<= 3"),
                                                         ("lost", math.nan, "ms", "<= 1")])),
            Section("cheap", "cheap", rows_of("cheap", [("rate", 5.0, "1/s")])),
            Section("long", "long", rows_of("long", [("rss", 1.0, "MB")]), "a long flight")]


def test_json_holds_every_row_and_the_machine_with_nan_as_null(tmp_path: Path):
    log: list[str] = []
    path = tmp_path / "bench.json"
    main(["--json", str(path)], _stand_ins(log), io.StringIO(), io.StringIO())
    doc = json.loads(path.read_text())
    assert log == ["ratios", "cheap", "long"]
    assert doc["rows"] == [
        {"section": "ratios", "figure": "update / kernel", "value": 16.0, "unit": "x",
         "target": "<= 3", "met": False},
        {"section": "ratios", "figure": "lost", "value": None, "unit": "ms", "target": "<= 1",
         "met": False},
        {"section": "cheap", "figure": "rate", "value": 5.0, "unit": "1/s", "target": None,
         "met": None},
        {"section": "long", "figure": "rss", "value": 1.0, "unit": "MB", "target": None,
         "met": None}]
    m = doc["machine"]
    assert m["cpu_count"] == os.cpu_count() and len(m["load_average"]) == 3
    assert {"platform", "python", "commit", "dirty"} <= m.keys()
    assert doc["quick"] is False and doc["only"] == [] and doc["complete"] is True
    assert set(doc["section_wall_s"]) == {"ratios", "cheap", "long"} and doc["skipped"] == []


def test_quick_skips_the_long_sections_and_says_why(tmp_path: Path):
    log: list[str] = []
    out, path = io.StringIO(), tmp_path / "bench.json"
    main(["--quick", "--json", str(path)], _stand_ins(log), out, io.StringIO())
    assert log == ["ratios", "cheap"]
    assert "-- skipped: long (--quick: a long flight)" in out.getvalue().splitlines()
    assert json.loads(path.read_text())["skipped"] == [
        {"section": "long", "what": "long", "reason": "--quick: a long flight"}]


def test_only_runs_the_named_sections_in_the_bench_order_even_those_quick_would_skip():
    log: list[str] = []
    main(["--quick", "--only", "long", "ratios"], _stand_ins(log), io.StringIO(), io.StringIO())
    assert log == ["ratios", "long"]
    sections = _stand_ins([])
    assert [(s.key, why) for s, why in plan(sections, ["cheap"], quick=True)] == [("cheap", "")]
    with pytest.raises(SystemExit):
        main(["--only", "nonesuch"], sections, io.StringIO(), io.StringIO())


def test_the_json_is_written_even_when_a_section_fails(tmp_path: Path):
    def broken(ctx):
        yield ("before", 1.0, "us")
        raise RuntimeError("the vehicle did not land")

    path = tmp_path / "bench.json"
    with pytest.raises(RuntimeError, match="did not land"):
        main(["--json", str(path)], [Section("b", "broken", broken)], io.StringIO(),
             io.StringIO())
    doc = json.loads(path.read_text())
    assert doc["complete"] is False and [r["figure"] for r in doc["rows"]] == ["before"]


def test_python_m_bench_only_one_section_writes_just_its_rows(tmp_path: Path):
    """The real command on its cheapest section (the frame reader, a few seconds)."""
    path = tmp_path / "bench.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-m", "bench", "--quick", "--only", "frame-reader",
                           "--json", str(path)], cwd=ROOT, env=env, capture_output=True,
                          text=True, check=True)
    doc = json.loads(path.read_text())
    assert {r["section"] for r in doc["rows"]} == {"frame-reader"} and len(doc["rows"]) == 4
    assert doc["only"] == ["frame-reader"] and doc["skipped"] == [] and doc["complete"]
    assert proc.stdout.splitlines()[1] == "== frame reader"
    assert "== summary: " in proc.stdout
