"""The logs of a run: one schema per table, written and read by name, and one writer that
streams them, flushed on a period of the caller's clock, so that a reader of a running process or
what a SIGKILL leaves holds every row but those of the last period."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gcs_hybrid.runlog.schema import CONTROL, STATE
from gcs_hybrid.runlog.writer import CsvWriter, JsonLinesWriter

ROOT = Path(__file__).resolve().parents[1]


# -- the schemas ---------------------------------------------------------------------------------

def test_the_log_formats_are_those_of_the_readme() -> None:
    assert ",".join(CONTROL.columns) == (
        "t,p_x,p_y,p_z,v_x,v_y,v_z,q_w,q_x,q_y,q_z,pd_x,pd_y,pd_z,h,eta1,thrust_cmd_N,"
        "w_cmd_x,w_cmd_y,w_cmd_z,est_p_x,est_p_y,est_p_z,est_v_x,est_v_y,est_v_z,w_x,w_y,w_z,"
        "thrust_N,z_x,z_y,z_z,b1_x,b1_y,b1_z,b2_x,b2_y,b2_z,lyapunov,t_capture_s,t_receive_s,"
        "t_send_s")
    assert ",".join(STATE.columns) == (
        "t_s,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s,qw,qx,qy,qz,p_rad_s,q_rad_s,r_rad_s,thrust_N,"
        "cmd_thrust_N,cmd_p_rad_s,cmd_q_rad_s,cmd_r_rad_s,armed,main_mode,sub_mode,landed")


def _values(schema, rows: int):
    """A strategy: every quantity of ``schema``, ``rows`` of it (its own shape per row)."""
    finite = st.floats(-1e6, 1e6, allow_nan=False)
    return st.fixed_dictionaries({
        name: arrays(float, (rows, *((len(cols),) if len(cols) > 1 else ())), elements=finite)
        for name, cols in schema.quantities})


@settings(max_examples=30, deadline=None)
@given(st.sampled_from([CONTROL, STATE]).flatmap(
    lambda s: st.tuples(st.just(s), _values(s, 3))))
def test_what_is_filled_by_name_is_read_back_by_name(case) -> None:
    schema, values = case
    block = np.empty((3, schema.width))
    schema.fill(block, **values)
    for name, value in values.items():
        np.testing.assert_array_equal(schema.quantity(block, name), value, err_msg=name)
        cols = dict(schema.quantities)[name]
        for j, col in enumerate(cols):
            np.testing.assert_array_equal(schema.column(block, col),
                                          value if len(cols) == 1 else value[:, j], err_msg=col)
    one = schema.row(**{name: value[0] for name, value in values.items()})
    np.testing.assert_array_equal(one, block[0])


def test_a_row_names_every_quantity_and_nothing_else() -> None:
    given = {name: 0.0 for name, _ in STATE.quantities}
    without = {k: v for k, v in given.items() if k != "landed"}
    with pytest.raises(KeyError, match=r"missing \['landed'\], unknown \[\]"):
        STATE.row(**without)
    with pytest.raises(KeyError, match=r"missing \[\], unknown \['speed'\]"):
        STATE.row(**given, speed=1.0)
    with pytest.raises(KeyError, match="no quantity"):
        CONTROL.select("t", "speed")


def test_a_selection_keeps_the_quantities_in_schema_order() -> None:
    part = CONTROL.select("eta1", "t", "p")
    assert part.columns == ("t", "p_x", "p_y", "p_z", "eta1")


# -- the writer ----------------------------------------------------------------------------------

def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines()


def test_the_writer_flushes_once_its_period_has_passed_on_its_clock_and_not_before(
        tmp_path) -> None:
    now = [0.0]
    log = CsvWriter(tmp_path / "t.csv", ("t", "x"), lambda: now[0], flush_s=0.1)
    assert _lines(tmp_path / "t.csv") == ["t,x"]  # the header at once
    log.row([0.0, 1.0])
    now[0] = 0.099
    log.poll()
    assert _lines(tmp_path / "t.csv") == ["t,x"]
    now[0] = 0.1  # a row and then silence: the poll of the caller's loop flushes it
    log.poll()
    assert _lines(tmp_path / "t.csv") == ["t,x", "0,1"]
    now[0] = 0.15
    log.row([0.15, None])
    now[0] = 0.199
    log.poll()
    assert _lines(tmp_path / "t.csv")[-1] == "0,1"
    now[0] = 0.2
    log.row([0.2, float("nan")])  # a write after the period flushes too
    assert _lines(tmp_path / "t.csv")[-2:] == ["0.15,nan", "0.2,nan"]
    log.row([0.2, 3.0])
    log.close()  # and the close
    assert _lines(tmp_path / "t.csv")[-1] == "0.2,3"
    assert log.rows == 4


def test_a_row_of_the_wrong_width_is_refused(tmp_path) -> None:
    log = CsvWriter(tmp_path / "t.csv", ("t", "x"), lambda: 0.0)
    with pytest.raises(ValueError, match=r"t.csv: a row of 3 values, expected 2 \(t,x\)"):
        log.row([0.0, 1.0, 2.0])


def test_with_a_period_of_zero_every_line_is_on_disk_at_once(tmp_path) -> None:
    log = JsonLinesWriter(tmp_path / "e.jsonl", lambda: 0.0, flush_s=0.0)
    log.line({"t": 0.0, "event": "phase"})
    assert _lines(tmp_path / "e.jsonl") == ['{"t": 0.0, "event": "phase"}']


#: The child: a row per ``ROW_S`` through the writer (its default period, on time.monotonic),
#: each row's stamp first written unbuffered to a second file (what was written by then);
#: "ready" on stdout after ``READY_S``.
CHILD = """
import os, sys, time
from gcs_hybrid.runlog.writer import CsvWriter
log = CsvWriter(sys.argv[1], ("t",), time.monotonic)
truth = os.open(sys.argv[2], os.O_WRONLY | os.O_CREAT)
t0 = time.monotonic()
ready = False
while True:
    t = time.monotonic()
    os.write(truth, f"{t:.9g}\\n".encode())
    log.row([t])
    if not ready and t - t0 >= float(sys.argv[3]):
        print("ready", flush=True)
        ready = True
    time.sleep(float(sys.argv[4]))
"""
ROW_S, READY_S = 0.002, 0.35
#: What a SIGKILL may lose: the rows of the last 100 ms [s], and a margin for a preemption
#: between a row's stamp and its flush [s].
LOSS_S, MARGIN_S = 0.1, 0.05


def test_a_sigkilled_writer_leaves_rows_at_most_its_period_old(tmp_path) -> None:
    table, truth = tmp_path / "t.csv", tmp_path / "written"
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(table), str(truth), str(READY_S),
                              str(ROW_S)], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline() == "ready\n"
    finally:
        child.send_signal(signal.SIGKILL)
        child.communicate()
    assert child.returncode == -signal.SIGKILL
    lines = table.read_text().split("\n")
    on_disk = [float(x) for x in lines[1:-1]]  # complete rows: the last one may be cut
    written = [float(x) for x in truth.read_text().split()]
    assert len(on_disk) >= 10 and on_disk == written[:len(on_disk)]
    assert written[-1] - on_disk[-1] <= LOSS_S + MARGIN_S, (
        f"{len(written) - len(on_disk)} rows lost, over {written[-1] - on_disk[-1]:.3f} s")
