"""A run log outlives its disk: a write or flush that fails (a full disk, ENOSPC; a file size
limit, EFBIG; EIO) loses that file, not the flight. The writer warns once (one line naming the
file and the error), writes no more to it, keeps its last bytes in memory and raises nothing;
the flight's summary is made from memory and goes to summary.json, or to stderr if that cannot
be written; the ending names the files lost (exit status 4 for a flight otherwise as planned).
A directory that cannot be a run directory is one line (RunDirError) before anything is flown.

The disk is failed by the file objects themselves: each file of a given name, once opened, raises
the error at its N-th write (or flush) and at every one after, as a full disk does.
"""

from __future__ import annotations

import errno
import itertools
import json
import os
from pathlib import Path

import pytest

from gcs_hybrid.config import config_from_dict
from gcs_hybrid.errors import RunDirError
from gcs_hybrid.flight.ending import EXIT_FAILSAFE, EXIT_LOG_LOST, Ending, log_lost_ending
from gcs_hybrid.flight.report import with_lost_logs
from gcs_hybrid.runlog.flight_log import FlightLog
from gcs_hybrid.runlog.run_dir import new_run_dir, write_config
from gcs_hybrid.runlog.tlog import TlogWriter
from gcs_hybrid.runlog.writer import TAIL_BYTES, CsvWriter, JsonLinesWriter

ENOSPC = f"[Errno {errno.ENOSPC}] {os.strerror(errno.ENOSPC)}"


def fail_disk(monkeypatch: pytest.MonkeyPatch, name: str, at: int, method: str = "write",
              code: int = errno.ENOSPC) -> None:
    """Every file named ``name`` opened from now on raises OSError(``code``) at its ``at``-th
    call of ``method`` and at each one after."""
    real_open = Path.open

    def opening(self: Path, *args, **kwargs):  # type: ignore[no-untyped-def]
        f = real_open(self, *args, **kwargs)
        if self.name == name:
            real, calls = getattr(f, method), itertools.count(1)

            def failing(*a):  # type: ignore[no-untyped-def]
                if next(calls) >= at:
                    raise OSError(code, os.strerror(code))
                return real(*a)

            setattr(f, method, failing)
        return f

    monkeypatch.setattr(Path, "open", opening)


def _warnings(capsys: pytest.CaptureFixture) -> list[str]:
    return capsys.readouterr().err.splitlines()


# -- the writers ---------------------------------------------------------------------------------

def test_a_table_whose_disk_fills_warns_once_and_keeps_its_rows_in_memory(
        tmp_path, monkeypatch, capsys) -> None:
    fail_disk(monkeypatch, "t.csv", at=4)  # the header's write and flush go through
    log = CsvWriter(tmp_path / "t.csv", ("t", "x"), lambda: 0.0, flush_s=0.0)
    for k in range(10):
        log.row([k, 2 * k])  # the third row's write fails: no error reaches the caller
    log.close()
    assert isinstance(log.lost, OSError) and log.lost.errno == errno.ENOSPC
    [warning] = _warnings(capsys)
    assert str(tmp_path / "t.csv") in warning and ENOSPC in warning
    assert (tmp_path / "t.csv").read_text().splitlines() == ["t,x", "0,0", "1,2"]
    assert list(log.tail.chunks) == [f"{k},{2 * k}\n" for k in range(10)]
    assert log.rows == 10


def test_a_flush_that_fails_loses_the_log_as_a_write_does(tmp_path, monkeypatch, capsys) -> None:
    fail_disk(monkeypatch, "t.csv", at=2, method="flush", code=errno.EFBIG)  # 1: the header
    now = [0.0]
    log = CsvWriter(tmp_path / "t.csv", ("t",), lambda: now[0], flush_s=0.1)
    log.row([0.0])
    now[0] = 0.1
    log.row([0.1])  # flushes: EFBIG
    log.row([0.2])
    log.close()
    assert log.lost.errno == errno.EFBIG
    assert len(_warnings(capsys)) == 1
    assert [c.strip() for c in log.tail.chunks] == ["0", "0.1", "0.2"]


def test_event_lines_whose_disk_fills_warn_once_and_are_kept(tmp_path, monkeypatch,
                                                            capsys) -> None:
    fail_disk(monkeypatch, "e.jsonl", at=3)
    log = JsonLinesWriter(tmp_path / "e.jsonl", lambda: 0.0, flush_s=0.0)
    for k in range(5):
        log.line({"t": k, "event": "phase"})
    log.close()
    assert log.lost.errno == errno.ENOSPC and len(_warnings(capsys)) == 1
    assert [json.loads(x)["t"] for x in (tmp_path / "e.jsonl").read_text().splitlines()] == [0, 1]
    assert [json.loads(c)["t"] for c in log.tail.chunks] == [0, 1, 2, 3, 4]


def test_a_tlog_whose_disk_fails_warns_once_and_keeps_its_frames(tmp_path, monkeypatch,
                                                                 capsys) -> None:
    fail_disk(monkeypatch, "link.tlog", at=2, code=errno.EIO)
    log = TlogWriter(tmp_path / "link.tlog", lambda: 0.0, flush_s=0.0)
    for k in range(4):
        log.write(1.0 + k, bytes([0xFD, k]))
    log.close()
    assert log.lost.errno == errno.EIO and log.frames == 4
    [warning] = _warnings(capsys)
    assert "link.tlog" in warning and "Input/output error" in warning
    assert (tmp_path / "link.tlog").read_bytes() == (1_000_000).to_bytes(8, "big") + b"\xfd\x00"
    assert [c[8:] for c in log.tail.chunks] == [bytes([0xFD, k]) for k in range(4)]


def test_the_memory_tail_is_bounded_and_keeps_the_newest_rows(tmp_path) -> None:
    log = CsvWriter(tmp_path / "t.csv", ("t",), lambda: 0.0, tail_bytes=12)
    for k in range(100, 110):
        log.row([k])  # "100\n" ... "109\n": 4 bytes each
    assert list(log.tail.chunks) == ["107\n", "108\n", "109\n"]
    assert log.tail.size == 12 and log.tail.dropped == 7
    assert TAIL_BYTES >= 5 * 60 * 50 * 520  # 5 min of control.csv at 50 Hz, 520 B a row


# -- the flight's log ----------------------------------------------------------------------------

def _flight_log(path: Path, tail_bytes: int = TAIL_BYTES) -> FlightLog:
    return FlightLog(path, config_from_dict({}), ("t", "x"), clock=lambda: 0.0, flush_s=0.0,
                     tail_bytes=tail_bytes)


def test_a_flight_log_whose_table_is_lost_reads_it_back_from_memory_and_says_so(
        tmp_path, monkeypatch, capsys) -> None:
    fail_disk(monkeypatch, "control.csv", at=5)
    log = _flight_log(tmp_path)
    for k in range(8):
        log.row([k, -k])
    log.event(1.0, "phase", phase="track")
    assert log.table_rows() == [f"{k},{-k}" for k in range(8)]
    assert log.lost == {"control.csv": ENOSPC}
    summary = {"ending": {"exit_status": 0, "text": None}}
    log.close(summary, with_lost_logs)
    written = json.loads((tmp_path / "summary.json").read_text())
    assert written == summary
    assert written["log_lost"] == {"control.csv": ENOSPC}
    assert written["ending"] == {"exit_status": EXIT_LOG_LOST,
                                 "text": f"the run log was lost: control.csv ({ENOSPC})"}
    [warning] = _warnings(capsys)
    assert "control.csv" in warning
    assert json.loads((tmp_path / "events.jsonl").read_text())["phase"] == "track"


def test_a_summary_that_cannot_be_written_goes_to_stderr_as_one_json_line(
        tmp_path, monkeypatch, capsys) -> None:
    log = _flight_log(tmp_path)
    log.row([0.0, 1.0])
    fail_disk(monkeypatch, "summary.json", at=1)
    summary = {"converged": True, "ending": {"exit_status": 0, "text": None}}
    log.close(summary, with_lost_logs)
    assert not (tmp_path / "summary.json").exists()  # no cut JSON file either
    [line] = _warnings(capsys)
    assert line.startswith(f"gcs-hybrid: {tmp_path / 'summary.json'}: {ENOSPC}: ")
    printed = json.loads(line.split(": the summary here instead: ", 1)[1])
    assert printed["converged"] is True and printed["log_lost"] == {"summary.json": ENOSPC}
    assert printed["ending"]["exit_status"] == EXIT_LOG_LOST and summary == printed


def test_a_table_longer_than_memory_says_how_much_the_summary_is_made_of(tmp_path, monkeypatch,
                                                                       capsys) -> None:
    fail_disk(monkeypatch, "control.csv", at=2)  # the header is on disk, no row
    log = _flight_log(tmp_path, tail_bytes=6)
    for k in range(5):
        log.row([k, k])  # "k,k\n": 4 bytes, one row kept
    assert log.table_rows() == ["4,4"]
    assert log.lost == {"control.csv": f"{ENOSPC}; the summary from its last 1 of 5 rows"}
    assert len(_warnings(capsys)) == 1


# -- the ending ----------------------------------------------------------------------------------

def test_a_lost_log_makes_a_planned_flight_exit_4_and_keeps_a_failsafes_status() -> None:
    lost = {"control.csv": ENOSPC, "link.tlog": "[Errno 27] File too large"}
    planned = log_lost_ending(Ending(0, None), lost)
    assert planned == Ending(EXIT_LOG_LOST, f"the run log was lost: control.csv ({ENOSPC}), "
                                            f"link.tlog ([Errno 27] File too large)")
    failsafe = log_lost_ending(Ending(EXIT_FAILSAFE, "flight ended by failsafe geofence"), lost)
    assert failsafe.exit_status == EXIT_FAILSAFE
    assert failsafe.text.startswith("flight ended by failsafe geofence; and the run log was lost")
    assert log_lost_ending(Ending(0, None), {}) == Ending(0, None)
    assert EXIT_LOG_LOST not in (0, 1, 2, EXIT_FAILSAFE) and EXIT_LOG_LOST < 128


# -- the run directory ---------------------------------------------------------------------------

def _a_file(d: Path) -> Path:
    (d / "f").write_text("x")
    return d / "f"


def _under_a_file(d: Path) -> Path:
    return _a_file(d) / "run"


def _not_empty(d: Path) -> Path:
    (d / "full").mkdir()
    (d / "full" / "x").write_text("")
    return d / "full"


@pytest.mark.parametrize(("make", "why"), [
    (_a_file, "cannot be the run directory: it is a file"),
    (_under_a_file, "cannot be the run directory: {d}/f is a file"),
    (_not_empty, "expected an empty or new directory"),
])
def test_an_out_that_cannot_be_a_run_directory_is_one_line(tmp_path, make, why) -> None:
    out = make(tmp_path)
    with pytest.raises(RunDirError) as err:
        new_run_dir(config_from_dict({}), out)
    assert str(err.value) == f"--out {out}: {why.format(d=tmp_path)}"


def test_a_config_that_cannot_be_written_at_the_start_is_a_run_dir_error(tmp_path,
                                                                        monkeypatch) -> None:
    fail_disk(monkeypatch, "config.yaml", at=1)
    with pytest.raises(RunDirError) as err:
        write_config(tmp_path, config_from_dict({}))
    assert str(err.value) == (f"run directory {tmp_path}: cannot write config.yaml: "
                              f"{os.strerror(errno.ENOSPC)}")


def test_a_log_that_cannot_be_started_is_a_run_dir_error(tmp_path, monkeypatch) -> None:
    fail_disk(monkeypatch, "control.csv", at=1, method="flush")  # its header, before the flight
    with pytest.raises(RunDirError) as err:
        _flight_log(tmp_path)
    assert str(err.value) == (f"run directory {tmp_path}: cannot write control.csv, "
                              f"events.jsonl, link.tlog: {os.strerror(errno.ENOSPC)}")
