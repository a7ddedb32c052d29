"""The geofence (``flight.geofence_min_m`` / ``geofence_max_m``, a closed NED box) judged to the
centimetre on each of its six faces, by everything that judges it: the failsafe in flight
(takeoff and track, on the measured and on the predicted position: a controlled landing; here
on random boxes, the configured one in tests/test_vehicle_watch.py), and
the GO / NO-GO rows ``vehicle_in_geofence`` (where the mocap sees the vehicle) and
``reference_in_geofence`` (the whole reference as flown from the takeoff point). A point 1 cm
inside a face is inside, 1 cm outside is out: a slack of 2 cm, or a face taken for another,
fails here."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hst

from gcs_hybrid.config import Config
from gcs_hybrid.flight.failsafes import Action, check
from gcs_hybrid.flight.mocap_health import MocapHealth
from gcs_hybrid.flight.phases import Phase
from gcs_hybrid.mocap.verdicts import Verdicts
from gcs_hybrid.preflight import flight_checks
from gcs_hybrid.preflight.verdict import Verdict
from tests.test_preflight import CFG, _frames, _obs

CM = 0.01  #: [m]
FACES = [(axis, side) for axis in range(3) for side in ("min", "max")]


def _box(cfg: Config, lo, hi) -> Config:
    return cfg.replace({"flight.geofence_min_m": list(lo), "flight.geofence_max_m": list(hi)})


def _points(lo: np.ndarray, hi: np.ndarray, axis: int, side: str,
            inner: np.ndarray) -> Iterator[tuple[np.ndarray, bool]]:
    """(point, inside) 1 cm inside, on, and 1 cm outside the face ``side`` of ``axis``, the other
    coordinates those of ``inner`` (a point inside the box)."""
    face, outward = (lo[axis], -1.0) if side == "min" else (hi[axis], 1.0)
    for offset, inside in ((-CM, True), (0.0, True), (CM, False)):
        p = inner.copy()
        p[axis] = face + outward * offset
        yield p, inside


_coord = hst.floats(-20.0, 20.0)
BOXES = hst.tuples(hst.tuples(_coord, _coord, _coord), hst.tuples(*[hst.floats(0.05, 10.0)] * 3),
                   hst.tuples(*[hst.floats(0.0, 1.0)] * 3))


def _fired(cfg: Config, phase: Phase, position: np.ndarray,
           predicted: np.ndarray | None = None) -> bool:
    """The failsafe check at a healthy moment (link, fresh mocap, battery fine) at ``position``,
    predicted to now at ``predicted``."""
    trigger = check(cfg, phase, 100.0, 0.0, MocapHealth(0.0, Verdicts(), 0.0), position, 4.0,
                    0.0, predicted=predicted)
    assert trigger is None or (trigger.kind == "geofence"
                               and trigger.action is Action.CONTROLLED_LANDING), trigger
    return trigger is not None


@settings(max_examples=30, deadline=None)
@given(box=BOXES, phase=hst.sampled_from([Phase.TAKEOFF, Phase.TRACK]))
def test_the_failsafe_fires_1_cm_outside_each_face_and_not_1_cm_inside(box, phase):
    corner, size, where = (np.array(x) for x in box)
    lo, hi = corner, corner + size
    cfg = _box(CFG, lo, hi)
    inner = lo + where * size
    for axis, side in FACES:
        for p, inside in _points(lo, hi, axis, side, inner):
            assert _fired(cfg, phase, p) is not inside, (axis, side, p, lo, hi)
            # The prediction to now is judged the same way, the last frame inside.
            assert _fired(cfg, phase, inner, predicted=p) is not inside, (axis, side, p, lo, hi)


@pytest.mark.parametrize(("axis", "side"), FACES)
def test_the_vehicle_must_be_inside_the_geofence_to_the_centimetre(axis, side):
    lo, hi = (np.array(CFG.flight.geofence_min_m), np.array(CFG.flight.geofence_max_m))
    for p, inside in _points(lo, hi, axis, side, np.array([0.0, 1.0, 0.0])):
        row = flight_checks.vehicle_check(_obs(_frames(10, position=tuple(p))), CFG)
        assert row.verdict is (Verdict.GO if inside else Verdict.NO_GO), (p, row)


#: The reference as flown from the takeoff point (0, 1, 0): the 5 s blend, the circle of eq. (57)
#: (a = 1 m at 1 m up, 60 s), the landing to the floor: it spans this box [m, NED].
EXTENT = (np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 0.0]))


@pytest.mark.parametrize(("axis", "side"), FACES)
def test_the_whole_reference_must_be_inside_the_geofence_to_the_centimetre(axis, side):
    """A geofence 1 cm around the reference's extent is GO; with one face moved 1 cm into it,
    NO-GO."""
    low, high = EXTENT
    around = (low - CM, high + CM)
    assert flight_checks.reference_check(_obs(_frames(10)), _box(CFG, *around)).go
    lo, hi = around[0].copy(), around[1].copy()
    if side == "min":
        lo[axis] += 2 * CM
    else:
        hi[axis] -= 2 * CM
    row = flight_checks.reference_check(_obs(_frames(10)), _box(CFG, lo, hi))
    assert row.verdict is Verdict.NO_GO, (axis, side, row)


@pytest.mark.parametrize(("axis", "side"), FACES)
def test_a_takeoff_point_1_cm_outside_a_face_is_no_go_and_1_cm_inside_go(axis, side):
    """The reference starts where the vehicle is: from a takeoff point 1 cm inside a face of
    the configured box the reference (blend, circle, landing) stays inside; 1 cm out it does not."""
    lo, hi = (np.array(CFG.flight.geofence_min_m), np.array(CFG.flight.geofence_max_m))
    for p, inside in _points(lo, hi, axis, side, np.array([0.0, 1.0, 0.0])):
        row = flight_checks.reference_check(_obs(_frames(10, position=tuple(p))), CFG)
        assert row.go is inside, (p, row)
