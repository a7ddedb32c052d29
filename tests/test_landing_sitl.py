"""The ground station's landing against the SITL vehicle where the mocap's point on the vehicle
(a rigid body's pivot) is above the floor: the landing ends at ``flight.floor_z_m`` and touches
down; with the floor z left wrong (and the GO / NO-GO overridden) the landing never nears its end
point and is handed to the vehicle's own LAND. Short hops: 9-17 s of wall time each."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

from gcs_hybrid.config import load_config
from gcs_hybrid.flight.sitl import run_sitl
from gcs_hybrid.flight.touchdown import LANDING_OVERTIME_S

SCENARIO = "config/scenarios/sitl_paper.yaml"
#: A hop: 1.2 s up to 0.5 m, 1 s of hover, 1.2 s down.
HOP = {"trajectory.kind": "hover", "trajectory.center_m": [0.0, 1.0],
       "trajectory.altitude_m": 0.5, "trajectory.takeoff_s": 1.2, "trajectory.landing_s": 1.2,
       "flight.duration_s": 1.0, "plant.initial_yaw_deg": 0.0, "flight.status_hz": 0.5}
#: The emulated rigid body's pivot above the vehicle's centre [m].
PIVOT_M = 0.08


def _fly(cfg, run: Path, force: bool = False) -> tuple[dict, str]:
    run.mkdir()
    out = io.StringIO()
    summary = run_sitl(cfg, run, out, force=force)
    return summary, out.getvalue()


def _events(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "events.jsonl").read_text().splitlines()]


def _phases(run: Path) -> list[str]:
    return [e["phase"] for e in _events(run) if e["event"] == "phase"]


def test_a_mocap_point_above_the_floor_lands_at_the_floor_z_and_touches_down(tmp_path):
    """The rigid body's pivot (the point the mocap reports) 8 cm above the vehicle's centre and
    flight.floor_z_m -0.08: the landing ends with the pivot there, the vehicle on the floor; the
    touchdown idles it, the vehicle says ON_GROUND and accepts the disarm."""
    cfg = load_config(SCENARIO, {**HOP, "mocap.pivot_height_m": PIVOT_M,
                                 "flight.floor_z_m": -PIVOT_M})
    run = tmp_path / "run"
    summary, out = _fly(cfg, run)
    assert _phases(run)[-3:] == ["land", "touchdown", "disarmed"], out
    texts = [e.get("text", "") for e in _events(run) if e["event"] in ("statustext", "warning")]
    assert "Disarmed by external command" in texts
    assert not any("not landed" in text for text in texts), texts
    touchdown = next(e["t"] for e in _events(run) if e.get("phase") == "touchdown")
    table = np.genfromtxt(run / "control.csv", delimiter=",", names=True)
    pivot_z = table["p_z"][table["t"] <= touchdown][-1]
    print(f"the pivot at the touchdown: z {100 * pivot_z:.1f} cm")
    assert pivot_z == pytest.approx(-PIVOT_M, abs=0.03)  # the vehicle on the floor, or 3 cm up
    state = np.genfromtxt(run / "plant" / "state.csv", delimiter=",", names=True)
    assert state["armed"][-1] == 0 and state["landed"][-1] == 1 and state["z_m"][-1] == 0.0


def test_a_landing_that_cannot_reach_its_floor_z_is_handed_to_the_vehicles_land(tmp_path):
    """The same pivot with flight.floor_z_m left at 0, flown with --force over its on_floor
    NO-GO: the landing presses the vehicle 8 cm into the floor and never nears its end point;
    LANDING_OVERTIME_S after the landing's end the vehicle's own LAND sets it down."""
    cfg = load_config(SCENARIO, {**HOP, "mocap.pivot_height_m": PIVOT_M})
    run = tmp_path / "run"
    summary, out = _fly(cfg, run, force=True)
    assert summary["overridden"] == ["on_floor"], out
    assert summary["failsafes"] == ["landing_unfinished"], out
    fs = [e for e in _events(run) if e["event"] == "failsafe"]
    assert [(e["kind"], e["action"]) for e in fs] == [("landing_unfinished", "vehicle LAND mode")]
    assert _phases(run)[-2:] == ["land", "vehicle-land"]  # the vehicle disarms itself
    # The reference's clock starts with the takeoff: its blend, the hover, the landing.
    land_end = next(e["t"] for e in _events(run) if e.get("phase") == "takeoff") + sum(
        HOP[k] for k in ("trajectory.takeoff_s", "flight.duration_s", "trajectory.landing_s"))
    fired = fs[0]["t"]
    assert LANDING_OVERTIME_S - 0.01 <= fired - land_end <= LANDING_OVERTIME_S + 0.5
    state = np.genfromtxt(run / "plant" / "state.csv", delimiter=",", names=True)
    assert state["armed"][-1] == 0 and state["landed"][-1] == 1 and state["z_m"][-1] == 0.0
