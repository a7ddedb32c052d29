"""The command line: ``gcs-hybrid sim`` writes a run directory, ``gcs-hybrid check`` prints the
feasibility table, and bad input is one line on stderr with exit status 2."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.cli import main
from gcs_hybrid.config import load_config
from gcs_hybrid.errors import CommandError, GcsError, LinkError
from sitl_plant.__main__ import main as plant_main

REQUIRED_COLUMNS = ("t,p_x,p_y,p_z,v_x,v_y,v_z,q_w,q_x,q_y,q_z,pd_x,pd_y,pd_z,h,eta1,"
                    "thrust_cmd_N,w_cmd_x,w_cmd_y,w_cmd_z").split(",")
REQUIRED_SUMMARY = ("converged", "max_abs_err_after_10s_m", "rms_err_after_10s_m", "jumps",
                    "yaw_travel_deg", "thrust_cmd_min_N", "thrust_cmd_max_N", "wall_s")


def test_sim_writes_config_control_table_and_summary(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["sim", "config/scenarios/paper_yaw175_hneg.yaml", "--out", str(out),
               "--set", "sim.duration_s=12", "--set", "controller.level=kinematic"])
    assert rc == 0
    resolved = yaml.safe_load((out / "config.yaml").read_text())
    assert resolved["sim"]["duration_s"] == 12.0 and resolved["controller"]["h0"] == -1
    assert load_config(out / "config.yaml").controller.level == "kinematic"
    with (out / "control.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert set(REQUIRED_COLUMNS) <= set(rows[0])
    assert len(rows) == pytest.approx(12 * 50, abs=2)  # one row per 50 Hz control step
    summary = json.loads((out / "summary.json").read_text())
    assert set(REQUIRED_SUMMARY) <= set(summary)
    assert len(summary["max_abs_err_after_10s_m"]) == 3
    assert summary["yaw_travel_deg"] > 90  # h0 = -1 from 175 deg: the long way, positive
    assert "converged" in capsys.readouterr().out


def test_check_prints_each_condition(capsys):
    assert main(["check", "config/sitl.yaml"]) == 0
    text = capsys.readouterr().out
    assert "eq. (7)" in text and "eq. (59)" in text and "PASS" in text


@pytest.mark.parametrize(("args", "message"), [
    (["sim", "config/sitl.yaml", "--set", "gains.kp=-1"], "gains.kp: expected a gain > 0"),
    (["sim", "no/such.yaml"], "no/such.yaml: cannot read"),
    (["sim", "config/sitl.yaml", "--set", "vehicle.mass_kg=0.2"],
     "infeasible configuration: eq. (59) thrust bound"),
    (["check", "config/sitl.yaml", "--set", "bad"], "--set 'bad': expected key=value"),
])
def test_bad_input_is_one_line_and_exit_status_2(args, message, capsys, tmp_path):
    if args[0] == "sim":
        args = [*args, "--out", str(tmp_path / "run")]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_check_of_an_infeasible_config_fails(capsys):
    assert main(["check", "config/sitl.yaml", "--set", "vehicle.mass_kg=0.2"]) == 1
    assert "FAIL" in capsys.readouterr().out


def test_sim_refuses_a_non_empty_out_directory(tmp_path, capsys):
    (tmp_path / "x").write_text("keep me")
    assert main(["sim", "config/sitl.yaml", "--out", str(tmp_path)]) == 2
    assert (tmp_path / "x").read_text() == "keep me"
    assert "expected an empty or new directory" in capsys.readouterr().err


def test_a_refused_flight_is_one_line_and_exit_status_2(tmp_path, capsys):
    """A FlightError (a GcsError: the flight refused before anything was armed) is one line."""
    assert main(["fly", "config/sitl.yaml", "--out", str(tmp_path / "run"),
                 "--set", "trajectory.takeoff_s=0"]) == 2
    err = capsys.readouterr().err
    assert err == ("gcs-hybrid: trajectory.takeoff_s: expected a takeoff blend > 0 s for a "
                   "flight\n")


@pytest.mark.parametrize("error", [GcsError("x: expected y"), LinkError("link.url: cannot open"),
                                   CommandError("arm: MAV_RESULT_DENIED",
                                                mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
                                                mavlink.MAV_RESULT_DENIED)])
def test_every_project_error_is_one_line_and_its_exit_status(error, monkeypatch, capsys):
    def refuse(_cfg):
        raise error
    monkeypatch.setattr("gcs_hybrid.cli.check_feasibility", refuse)
    assert main(["check", "config/sitl.yaml"]) == error.exit_status == 2
    assert capsys.readouterr().err == f"gcs-hybrid: {error}\n"


@pytest.mark.parametrize("bug", [RuntimeError("the control kernel failed"), KeyError("p_x")])
@pytest.mark.parametrize(("target", "run"), [
    ("gcs_hybrid.cli.check_feasibility", lambda: main(["check", "config/sitl.yaml"])),
    ("gcs_hybrid.review.command.read_run", lambda: main(["review", "no/such/run"])),
    ("sitl_plant.__main__.check_sitl_config", lambda: plant_main(["--config",
                                                                  "config/sitl.yaml"])),
])
def test_a_bug_is_not_caught_and_shows_its_traceback(bug, target, run, monkeypatch):
    """Only GcsError is bad input: any other exception leaves the command line as it is."""
    def broken(*_args):
        raise bug
    monkeypatch.setattr(target, broken)
    with pytest.raises(type(bug)) as info:
        run()
    assert info.value is bug


def _console_script(name: str) -> str:
    """The console script ``name`` installed next to this interpreter (in its environment)."""
    script = shutil.which(name, path=str(Path(sys.executable).parent))
    assert script is not None, f"no {name} next to {sys.executable} (pip install -e .)"
    return script


def test_the_console_script_runs():
    done = subprocess.run([_console_script("gcs-hybrid"), "check", "config/sitl.yaml"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "eq. (59)" in done.stdout and done.stdout.splitlines()[-1] == "feasible"
    # The plant's script: its bad-input path, which opens no socket.
    done = subprocess.run([_console_script("sitl-plant"), "--set", "plant.model=torque"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.startswith("sitl-plant: plant.model: ") and done.stderr.count("\n") == 1
