"""The batched lockstep simulator (sim.lockstep.simulate_batch,
sim.batch_dynamics):
each flight of a batch is its own single-flight simulation."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_hybrid.config import Config, DisturbanceStep, PlantConfig, VehicleConfig, load_config
from gcs_hybrid.runlog.schema import CONTROL
from gcs_hybrid.sim import batch_dynamics, dynamics
from gcs_hybrid.sim.batch_dynamics import make_batch_plant
from gcs_hybrid.sim.dynamics import RateCommand, TorqueCommand, make_plant
from gcs_hybrid.sim.lockstep import sim_summary, simulate, simulate_batch

SCENARIO = "config/scenarios/paper_yaw175_hpos.yaml"
TOL = 1e-9
#: Flight variations: seeds, start states, gains, vehicle, mocap noise, latency and dropouts,
#: rates (off the 1 kHz physics grid too), durations, state source, latency compensation, rate
#: source, disturbance steps, h0, a start on the floor and one that jumps at once, a rest on the
#: floor before t = 0 (with a dropout and a freeze in it) and a rest shorter than the latency.
VARIANTS = (
    {},
    {"mocap.seed": 7, "plant.initial_yaw_deg": 30.0, "gains.kp": 2.5},
    {"mocap.seed": 3, "mocap.dropouts_s": [[0.3, 0.6]], "mocap.dropout_probability": 0.2},
    {"sim.state_source": "truth", "plant.initial_position_m": [0.2, 0.9, -1.1]},
    {"controller.rate_hz": 40.0, "mocap.rate_hz": 120.0, "mocap.latency_s": 0.033,
     "mocap.position_noise_m": 0.002, "sim.duration_s": 1.2},
    {"controller.compensate_latency": False, "vehicle.mass_kg": 0.085,
     "controller.rate_source": "telemetry"},
    {"plant.disturbance_steps": [{"t_s": 0.4005, "accel_m_s2": [0.3, -0.2, 0.1]}],
     "controller.h0": -1, "vehicle.lag_pole_hz": 1.8},
    {"plant.initial_yaw_deg": 20.0, "controller.h0": -1, "sim.state_source": "truth",
     "gains.kw": 30.0},
    {"plant.initial_position_m": [0.0, 1.0, 0.0], "plant.initial_yaw_deg": 0.0},
    {"plant.initial_position_m": [0.0, 1.0, 0.0], "sim.rest_s": 0.5, "mocap.seed": 5,
     "mocap.dropouts_s": [[-0.3, -0.2]], "mocap.freezes_s": [[-0.1, 0.05]]},
    {"sim.rest_s": 0.013, "mocap.rate_hz": 120.0},
)


def _configs(level: str, model: str, duration_s: float = 1.5) -> list[Config]:
    common = {"controller.level": level, "plant.model": model, "sim.duration_s": duration_s}
    return [load_config(SCENARIO, {**common, **v}) for v in VARIANTS]


def _max_difference(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| over the entries, NaN where both are NaN counting as equal."""
    assert a.shape == b.shape
    assert np.array_equal(np.isnan(a), np.isnan(b))
    return float(np.nanmax(np.abs(a - b), initial=0.0))


def _assert_same_summary(got: dict, expected: dict, tol: float) -> None:
    """Every key but the wall-clock ones: strings and counts equal, figures within ``tol``."""
    assert got.keys() == expected.keys()
    for key, value in expected.items():
        if key in ("wall_s", "realtime_factor"):
            continue
        if value is None or isinstance(value, (str, bool, int)):
            assert got[key] == value, key
        else:
            np.testing.assert_allclose(got[key], value, rtol=0, atol=tol, err_msg=key)


@pytest.mark.parametrize(("level", "model"), [("kinematic", "rate"), ("full", "rate"),
                                              ("full", "torque")])
def test_each_batched_flight_equals_its_single_flight(level: str, model: str) -> None:
    cfgs = _configs(level, model)
    batch = simulate_batch(cfgs, tables=True)
    worst = 0.0
    for cfg, flight in zip(cfgs, batch, strict=True):
        single = simulate(cfg)
        for name in CONTROL.columns:  # column by column, so a failure names it
            diff = _max_difference(CONTROL.column(flight.table, name), single.column(name))
            assert diff <= TOL, name
            worst = max(worst, diff)
        _assert_same_summary(flight.summary, sim_summary(
            cfg, CONTROL, single.table, single.jumps, single.mocap_captured,
            single.mocap_dropped, single.wall_s), TOL)
    jumps = [f.summary["jumps"] for f in batch]
    assert max(jumps) >= 1  # h0 = -1 near the reference jumps: the logic is exercised
    assert any(f.summary["mocap_dropped"] > 0 for f in batch)
    print(f"{level}/{model}: max |batch - single| = {worst:.3g}")


def test_without_tables_the_summaries_are_the_same() -> None:
    cfgs = _configs("kinematic", "rate", duration_s=0.6)[:3]
    with_tables = simulate_batch(cfgs, tables=True)
    without = simulate_batch(cfgs)
    for a, b in zip(with_tables, without, strict=True):
        assert b.table is None
        _assert_same_summary(b.summary, a.summary, 0.0)


def test_flights_on_one_schedule_each_get_their_own_table() -> None:
    """Every flight at every tick (the batch's tables taken without sorting): each one's table
    is its single flight's."""
    cfgs = [load_config(SCENARIO, {"mocap.seed": seed, "sim.duration_s": 0.5,
                                   "gains.kp": 3.0 + 0.1 * seed}) for seed in range(3)]
    for cfg, flight in zip(cfgs, simulate_batch(cfgs, tables=True), strict=True):
        assert _max_difference(flight.table, simulate(cfg).table) <= TOL


def test_a_batch_split_over_processes_gives_the_same_flights() -> None:
    cfgs = _configs("full", "rate", duration_s=0.6)[:5]
    one = simulate_batch(cfgs, tables=True)
    split = simulate_batch(cfgs, tables=True, workers=2)
    for a, b in zip(one, split, strict=True):
        assert _max_difference(a.table, b.table) <= TOL
        _assert_same_summary(b.summary, a.summary, TOL)
    with pytest.raises(ValueError, match="workers"):
        simulate_batch(cfgs, workers=0)


@pytest.mark.parametrize(("key", "value"), [("controller.level", "kinematic"),
                                            ("trajectory.kind", "figure8"),
                                            ("plant.physics_rate_hz", 500.0)])
def test_configs_that_cannot_share_a_batch_are_refused_naming_the_field(key: str,
                                                                        value: object) -> None:
    cfgs = [load_config(SCENARIO, {"sim.duration_s": 0.1}),
            load_config(SCENARIO, {"sim.duration_s": 0.1, key: value})]
    with pytest.raises(ValueError, match=key.replace(".", r"\.")) as info:
        simulate_batch(cfgs)
    assert "\n" not in str(info.value)


def test_the_plant_model_must_be_shared() -> None:
    cfgs = [load_config(SCENARIO, {"sim.duration_s": 0.1}),
            load_config(SCENARIO, {"sim.duration_s": 0.1, "plant.model": "torque"})]
    with pytest.raises(ValueError, match=r"plant\.model"):
        simulate_batch(cfgs)
    with pytest.raises(ValueError, match="cfgs"):
        simulate_batch([])


@pytest.mark.parametrize(("model", "compiled"), [("rate", True), ("rate", False),
                                                  ("torque", True), ("torque", False)])
def test_the_batched_plant_steps_each_flight_as_its_single_plant(
        model: str, compiled: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    """Random commands held between each flight's own events (rates 1000, 120, 30 and 700 Hz:
    one-step chunks and partial steps), with lag off, a start on the floor, disturbance steps.
    The plants step on their compiled step (the torque plant's RK4, the rate plant's exact lag
    step), or on NumPy without a compiler."""
    loaders = ([(batch_dynamics, "load_torque_step")] if model == "torque" else
               [(batch_dynamics, "load_rate_step"), (dynamics, "load_rate_step")])
    for module, name in loaders:
        assert (getattr(module, name)() is not None) or not compiled
        if not compiled:
            monkeypatch.setattr(module, name, lambda: None)
    vehicles = [VehicleConfig(), VehicleConfig(mass_kg=0.09, lag_pole_hz=2.0,
                                               inertia_kg_m2=(7e-5, 6e-5, 1e-4)),
                VehicleConfig(max_thrust_N=1.0), VehicleConfig()]
    plants = [PlantConfig(model=model, initial_position_m=(0.0, 0.0, -1.0)),
              PlantConfig(model=model, initial_yaw_deg=100.0, initial_rates_deg_s=(10, -20, 30),
                          lag=False, disturbance_m_s2=(0.1, 0.0, 0.0)),
              PlantConfig(model=model, initial_position_m=(0.0, 0.0, 0.0),
                          disturbance_steps=(DisturbanceStep(0.0555, (0.2, 0.1, -0.3)),
                                             DisturbanceStep(0.3, (0.0, 0.0, 0.0)))),
              PlantConfig(model=model, saturate=False, thrust_efficiency=0.9,
                          initial_position_m=(0.0, 0.0, -0.01))]
    rates_hz = np.array([1000.0, 120.0, 30.0, 700.0])
    singles = [make_plant(v, p) for v, p in zip(vehicles, plants, strict=True)]
    batch = make_batch_plant(vehicles, plants)
    rng = np.random.default_rng(0)
    thrust, vec = np.array([0.8, 0.6, 0.0, 0.9]), np.zeros((4, 3))
    kind = RateCommand if model == "rate" else TorqueCommand
    scale = 2.0 if model == "rate" else 2e-5
    events = sorted({k / r for r in rates_hz.tolist() for k in range(1, int(0.4 * r) + 1)})
    worst = 0.0
    for t in events:
        idx = np.flatnonzero(np.abs(t * rates_hz - np.round(t * rates_hz)) < 1e-9)
        batch.advance(idx, t, thrust[idx], vec[idx])
        for i in idx.tolist():
            s = singles[i].advance(t, kind(float(thrust[i]), vec[i].copy()))
            b = batch.state
            worst = max(worst, abs(s.t - b.t[i]), *(float(np.abs(x - y[i]).max()) for x, y in (
                (s.p, b.p), (s.v, b.v), (s.q, b.q), (s.w, b.w))), abs(s.thrust_N - b.thrust_N[i]))
        thrust[idx] = rng.uniform(0.3, 1.4, len(idx))
        vec[idx] = scale * rng.normal(size=(len(idx), 3))
    assert worst <= TOL
    assert batch.state.p[2, 2] < 0.0  # the flight on the floor lifted off
