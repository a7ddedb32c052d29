"""The SITL flight in simulated time (gcs-hybrid sitl's default): the ground station inside the
vehicle's lockstep, over the same UDP MAVLink as a real flight.

- The same scenario and seed flown twice gives the same control.csv, events.jsonl and
  summary.json, value for value (``tests/test_idle_steps.py`` flies it, one of the two passing
  the vehicle's idle steps).
- It agrees with ``gcs-hybrid sim`` (the in-process lockstep, :func:`simulate`) flown on the same
  scenario, trajectory timing and rest before the takeoff: the vehicle's true position against
  the simulation's, noise-free (see :data:`AGREEMENT_RMS_M`); what remains differs for named
  reasons, each measured here.
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import gcs_hybrid.estimation.view
import gcs_hybrid.sim.lockstep
from gcs_hybrid.config import Config, VehicleConfig, load_config
from gcs_hybrid.flight.sitl import run_sitl
from gcs_hybrid.mavlink.setpoints import normalise_thrust, thrust_newtons
from gcs_hybrid.rotations import quat_from_rotation, quat_to_matrix
from gcs_hybrid.sim.dynamics import RateCommand
from gcs_hybrid.sim.lockstep import SimResult, simulate
from gcs_hybrid.sim.mocap import MocapEmulator, MocapFrame

#: Its module-scoped flight is flown once: the whole module on one worker.
pytestmark = pytest.mark.xdist_group("test_sitl_lockstep")

SCENARIO = "config/scenarios/sitl_paper.yaml"
SHORT = {"flight.duration_s": 6.0, "trajectory.landing_s": 2.5, "flight.status_hz": 0.5}
NOISE_FREE = {"mocap.position_noise_m": 0.0, "mocap.attitude_noise_deg": 0.0}
#: RMS of the true position's difference from the in-process simulation over the flight from
#: takeoff to the end of its landing, noise-free [m]: the issue's 0.1 mm. Measured 9.7e-5 mm
#: (max 2.4e-4 mm) with the flight's first step at its takeoff's start, the next ones on the
#: grid of control periods from it, and the simulation resting as the flight's vehicle did
#: before its takeoff, so that its first step is at its start too; before: 0.147 mm (max 0.65 mm,
#: in the takeoff, where the yaw rate saturates: a step later is 10 ms less yaw), the flight's
#: first step a mocap period into its takeoff and its second half a period after it, the
#: simulation's first step on its first frame, 20 ms in. The filter's history before the takeoff
#: counts for nothing (a still vehicle, noise-free: a rest of 20 ms or 4 s gives the same flight
#: to 1e-12 mm). The prediction's substep count took 3 substeps for 2 at some steps
#: (``ceil(horizon / max_step)`` of a 20 ms horizon, by the round-off of the flight's clock times
#: 4 s past the simulation's: 1.45e-4 mm, fixed, tests/test_prediction_steps.py); what remains,
#: each measured below, is the float32 fields of MAVLink (ATT_POS_MOCAP, SET_ATTITUDE_TARGET);
#: with them applied to the simulation too, what is left is state.csv's 9 significant digits.
AGREEMENT_RMS_M = 0.1e-3
#: The float32 fields' share: the simulation with its mocap frames and setpoints rounded as
#: MAVLink carries them, against the simulation [m, RMS]: a float32 position near 1 m is within
#: 6e-8 m. Measured 9.7e-5 mm; the flight against the simulation: 9.7e-5 mm.
FLOAT32_RMS_M = 2e-7
#: state.csv's %.9g of a coordinate under 10 m: within half its last digit, 5e-9 m a
#: coordinate, so a position's is within sqrt(3) of that [m]. Measured: 5.0e-9 m at most.
STATE_LOG_ROUNDING_M = np.sqrt(3.0) * 0.5e-8


def _fly(cfg: Config, run: Path) -> Path:
    run.mkdir()
    run_sitl(cfg, run, io.StringIO())
    return run


def _cfg() -> Config:
    return load_config(SCENARIO, {**SHORT, **NOISE_FREE})


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _fly(_cfg(), tmp_path_factory.mktemp("sitl") / "run")


@pytest.fixture(scope="module")
def simulated(flight: Path) -> SimResult:
    return _simulate_as_flown(_cfg(), flight)


def _times(run: Path) -> tuple[float, float]:
    """(takeoff, landing) run times [s] of a flight, from its phase events."""
    events = [json.loads(line) for line in (run / "events.jsonl").read_text().splitlines()]
    takeoff = next(e["t"] for e in events if e.get("phase") == "takeoff")
    land = next(e["t"] for e in events if e.get("phase") == "land")
    return takeoff, land


def _simulate_as_flown(cfg: Config, run: Path, rest_s: float | None = None) -> SimResult:
    """``gcs-hybrid sim`` of the flight of ``run``: the trajectory as the flight flies it (the
    circle after the takeoff blend) until its landing, after ``rest_s`` [s] at rest (None: the
    vehicle's rest before its takeoff, its first frame captured by sitl_plant one mocap period
    after its start)."""
    takeoff, land = _times(run)
    rest = takeoff - 1.0 / cfg.mocap.rate_hz if rest_s is None else rest_s
    return simulate(cfg.replace({"trajectory.start_s": cfg.trajectory.takeoff_s,
                                 "sim.duration_s": land - takeoff, "sim.rest_s": rest}))


def _position_difference(run: Path, sim: SimResult) -> np.ndarray:
    """|p_flown - p_simulated| [m] at the simulation's control steps."""
    takeoff, _ = _times(run)
    state = np.genfromtxt(run / "plant" / "state.csv", delimiter=",", names=True)
    t = sim.column("t")
    flown = np.stack([np.interp(t + takeoff, state["t_s"], state[f"{a}_m"]) for a in "xyz"], 1)
    return np.linalg.norm(flown - sim.quantity("p"), axis=1)


def _rms(d: np.ndarray) -> float:
    return float(np.sqrt(np.mean(d ** 2)))


def test_the_simulated_flight_agrees_with_the_in_process_simulation(
        flight: Path, simulated: SimResult) -> None:
    sim = simulated
    takeoff, _ = _times(flight)
    # The flight's control steps are the simulation's: from the takeoff's start, a period apart.
    steps = np.genfromtxt(flight / "control.csv", delimiter=",", names=True)["t"] - takeoff
    t = sim.column("t")
    np.testing.assert_allclose(steps[:len(t)], t, rtol=0, atol=1e-9)
    d = _position_difference(flight, sim)
    print(f"SITL in simulated time vs gcs-hybrid sim: {1e3 * _rms(d):.2e} mm RMS, "
          f"{1e3 * d.max():.2e} mm at most over {t[-1]:.1f} s (takeoff at {takeoff:.3f} s)")
    assert _rms(d) <= AGREEMENT_RMS_M


def test_noise_free_the_filters_input_before_the_takeoff_counts_for_nothing(
        flight: Path, simulated: SimResult) -> None:
    # The flight's filter fused frames stamped by their arrival until TIMESYNC mapped the
    # vehicle's clock, then rejected two as capture_time_backwards; the simulation's, the grid's.
    # A still vehicle seen without noise: every innovation 0, the covariance converged on the
    # floor before the lift-off: a rest of one frame flies the same flight as the flight's rest.
    cfg = _cfg()
    one_frame = _simulate_as_flown(cfg, flight, rest_s=cfg.mocap.latency_s)
    d = np.linalg.norm(one_frame.quantity("p") - simulated.quantity("p"), axis=1)
    assert d.max() <= 1e-12


class _Float32Mocap(MocapEmulator):
    """The emulated mocap as the ground station reads it over MAVLink: ATT_POS_MOCAP's x, y, z
    and q (w, x, y, z) are float32 (frames NED, no conversion), q normalised by the pose gate."""

    def capture(self, t: float, p_true: np.ndarray, R_true: np.ndarray) -> MocapFrame | None:
        frame = super().capture(t, p_true, R_true)
        if frame is None:
            return None
        q = np.float32(quat_from_rotation(frame.rotation)).astype(float)
        return MocapFrame(frame.t_capture, frame.t_available,
                          np.float32(frame.position).astype(float),
                          quat_to_matrix(q / np.sqrt(q @ q)))


def _float32_setpoint(vehicle: VehicleConfig) -> Callable[[float, np.ndarray], RateCommand]:
    """RateCommand as the vehicle executes SET_ATTITUDE_TARGET: its float32 thrust (normalised)
    and body rates (clamped to the vehicle's limits before)."""
    limit = np.asarray(vehicle.max_rate_rad_s)

    def command(thrust_N: float, rates: np.ndarray) -> RateCommand:
        thrust = float(np.float32(normalise_thrust(vehicle, thrust_N)))
        return RateCommand(thrust_newtons(vehicle, thrust),
                           np.float32(np.clip(rates, -limit, limit)).astype(float))
    return command


def _float32_fields(monkeypatch: pytest.MonkeyPatch, cfg: Config) -> None:
    """The simulation's frames and setpoints rounded as MAVLink carries them."""
    monkeypatch.setattr(gcs_hybrid.sim.lockstep, "MocapEmulator", _Float32Mocap)
    monkeypatch.setattr(gcs_hybrid.sim.lockstep, "RateCommand", _float32_setpoint(cfg.vehicle))


def test_the_float32_fields_of_mavlink_move_the_simulation_by_under_2e_4_mm(
        flight: Path, simulated: SimResult, monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = _cfg()
    _float32_fields(monkeypatch, cfg)
    rounded = _simulate_as_flown(cfg, flight)
    d = np.linalg.norm(rounded.quantity("p") - simulated.quantity("p"), axis=1)
    print(f"float32 fields: {1e3 * _rms(d):.2e} mm RMS")
    assert 0.0 < _rms(d) <= FLOAT32_RMS_M


def test_what_remains_is_the_float32_fields_share(flight: Path, simulated: SimResult) -> None:
    d = _position_difference(flight, simulated)
    assert _rms(d) <= FLOAT32_RMS_M


def test_with_the_float32_fields_applied_to_the_simulation_only_the_log_digits_differ(
        flight: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = _cfg()
    _float32_fields(monkeypatch, cfg)
    d = _position_difference(flight, _simulate_as_flown(cfg, flight))
    print(f"float32 fields applied: {1e3 * _rms(d):.2e} mm RMS, {1e3 * d.max():.2e} mm at most")
    assert d.max() <= STATE_LOG_ROUNDING_M
