"""The configs a lab starts from (``config/fly/``): each loads, is feasible as its hover and as
the paper's circle (the two flights its comments name), keeps both inside its geofence of a
4 x 4 x 3 m room, reads a mocap system through libmotioncapture in that system's own frame, and
does not need the simulator's sections to fly. Their dry run against the SITL vehicle:
tests/test_dry_run_sitl.py."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gcs_hybrid.config import load_config
from gcs_hybrid.preflight.flight_checks import reference_extent
from gcs_hybrid.reference.feasibility import check_feasibility

FLY = sorted(Path("config/fly").glob("*.yaml"))
#: The room the configs are written for [m] (x, y, height) and the least wall clearance.
ROOM_M = (4.0, 4.0, 3.0)
CLEARANCE_M = 0.2


def test_there_is_a_config_for_each_common_setup():
    assert [p.name for p in FLY] == ["mqx_vicon_px4.yaml", "optitrack_ardupilot.yaml"]


@pytest.mark.parametrize("path", FLY, ids=lambda p: p.stem)
@pytest.mark.parametrize("kind", ["hover", "circle"])
def test_each_flight_it_names_is_feasible_and_inside_its_room(path, kind):
    cfg = load_config(path, {"trajectory.kind": kind, "flight.duration_s": 60.0})
    assert check_feasibility(cfg).ok
    lo, hi = np.array(cfg.flight.geofence_min_m), np.array(cfg.flight.geofence_max_m)
    half = np.array(ROOM_M[:2]) / 2 - CLEARANCE_M
    assert np.all(-lo[:2] <= half) and np.all(hi[:2] <= half) and -lo[2] <= ROOM_M[2]
    low, high = reference_extent(cfg, np.array([0.0, 1.0, 0.0]))  # from the floor, 1 m off
    assert np.all(low >= lo) and np.all(high <= hi)


@pytest.mark.parametrize("path", FLY, ids=lambda p: p.stem)
def test_it_reads_the_mocap_system_in_its_own_frame_and_starts_conservative(path):
    cfg = load_config(path)
    mi = cfg.mocap_input
    assert (mi.source, mi.time_base) == ("motioncapture", "receive")
    assert (mi.backend, mi.frame) in (("vicon", "zup"), ("optitrack", "yup"))
    assert cfg.mocap.output_frame in ("ned", mi.frame)  # its SITL stand-in, where it has one
    assert cfg.trajectory.kind == "hover" and cfg.trajectory.altitude_m == 1.0
    assert cfg.flight.min_battery_v > 3.0 and not cfg.flight.compare_heading
