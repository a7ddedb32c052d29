"""The flight's checks: Assumption 1 / eq. (59) (``gcs-hybrid check``), the whole reference from
the takeoff point inside the geofence, the vehicle inside it now, and on the floor where the
landing will end (pure)."""

from __future__ import annotations

import numpy as np

from gcs_hybrid.config import FLOOR_Z_MAX_M, Config
from gcs_hybrid.preflight.observations import Observations
from gcs_hybrid.preflight.verdict import CheckResult, judge
from gcs_hybrid.reference.feasibility import check_feasibility
from gcs_hybrid.reference.trajectory import reference_from_config

#: The reference is sampled this often to find its extent [s].
SAMPLE_S = 0.02
GEOFENCE_HINT = "flight.geofence_min_m / geofence_max_m against the trajectory's size and place"
#: How far [m] the vehicle at rest may be from ``flight.floor_z_m``, vertically: less than the
#: touchdown's 5 cm (``gcs_hybrid.flight.touchdown.LANDED_Z_M``), so that the landing that ends
#: at the floor z starts the touchdown.
FLOOR_TOLERANCE_M = 0.03


def _box(cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    return np.array(cfg.flight.geofence_min_m), np.array(cfg.flight.geofence_max_m)


def _vec(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:.2f}" for x in v) + "]"


def _box_text(cfg: Config) -> str:
    lo, hi = _box(cfg)
    return f"inside {_vec(lo)}..{_vec(hi)} m NED (flight.geofence_*)"


def feasibility_check(obs: Observations, cfg: Config) -> CheckResult:
    """Assumption 1 (eq. 7), Lemmas 1 and 5 and eq. (59): ``gcs-hybrid check``'s report."""
    report = check_feasibility(cfg)
    eq7, *_, eq59 = report.checks
    measured = (f"eq. (7) {eq7.value:.2f} {eq7.relation} {eq7.limit:.2f} m/s^2, "
                f"eq. (59) {eq59.value:.2f} {eq59.relation} {eq59.limit:.2f} N")
    return CheckResult("feasibility", judge(report.ok), measured,
                       "eqs. (7), (59), Lemmas 1 and 5 (gcs-hybrid check)",
                       "; ".join(c.text for c in report.failures))


def reference_extent(cfg: Config, start: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """The smallest box [m, NED] holding the reference as flown (``cfg`` as flown: takeoff blend
    from ``start``, trajectory, landing), sampled every SAMPLE_S."""
    ref = reference_from_config(cfg, start_position=start)
    tr = cfg.trajectory
    end = tr.land_at_s + tr.landing_s if tr.land_at_s is not None else cfg.sim.duration_s
    p = np.array([ref(t).p for t in np.arange(0.0, end + SAMPLE_S, SAMPLE_S)])
    return p.min(axis=0), p.max(axis=0)


def reference_check(obs: Observations, cfg: Config) -> CheckResult:
    """The whole reference, from the takeoff point (where the mocap sees the vehicle; the
    trajectory's own start without a frame), inside the geofence."""
    start = obs.mocap.frames[-1].position if obs.mocap.frames else None
    low, high = reference_extent(cfg, start)
    lo, hi = _box(cfg)
    inside = bool(np.all(low >= lo) and np.all(high <= hi))
    where = "" if start is not None else " (no takeoff point: no mocap)"
    return CheckResult("reference_in_geofence", judge(inside),
                       f"spans {_vec(low)}..{_vec(high)} m{where}", _box_text(cfg), GEOFENCE_HINT)


def vehicle_check(obs: Observations, cfg: Config) -> CheckResult:
    """Where the mocap sees the vehicle now, inside the geofence."""
    if not obs.mocap.frames:
        return CheckResult("vehicle_in_geofence", judge(False), "not seen", _box_text(cfg),
                           "no mocap frame: where the vehicle is is unknown")
    p = obs.mocap.frames[-1].position
    lo, hi = _box(cfg)
    return CheckResult("vehicle_in_geofence", judge(bool(np.all(p >= lo) and np.all(p <= hi))),
                       f"at {_vec(p)} m", _box_text(cfg),
                       "put the vehicle inside the geofence (or check mocap_input.frame)")


def floor_check(obs: Observations, cfg: Config) -> CheckResult:
    """The vehicle at rest where the landing will end: its height over the window (the median
    of the frames' NED z) within FLOOR_TOLERANCE_M of ``flight.floor_z_m``."""
    floor = cfg.flight.floor_z_m
    limit = f"flight.floor_z_m {floor:+.3f} m +- {FLOOR_TOLERANCE_M:.2f} m"
    if not obs.mocap.frames:
        return CheckResult("on_floor", judge(False), "not seen", limit,
                           "no mocap frame: the vehicle's height is unknown")
    z = float(np.median([f.position[2] for f in obs.mocap.frames]))
    hint = (f"if the vehicle is on the floor, set flight.floor_z_m: {z:.3f} (where the mocap "
            f"sees it at rest); if not, put it there" if abs(z) <= FLOOR_Z_MAX_M else
            "no floor is this far from the mocap's origin: put the vehicle on the floor, or "
            "check mocap_input.frame (an axis other than up read as up)")
    return CheckResult("on_floor", judge(abs(z - floor) <= FLOOR_TOLERANCE_M), f"z {z:+.3f} m",
                       limit, hint)


FLIGHT_CHECKS = (feasibility_check, reference_check, vehicle_check, floor_check)
