"""The rate plant's compiled physics step (gcs_hybrid.sim.compiled_rate): the compiled step is
the float step to round-off, and a plant stepping its chunks on it flies as the plant integrating
them on NumPy's chunk formulas (Simpson weights over the chunk, the quaternion chain), with the
floor, disturbance steps, saturation and the lag on or off."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_hybrid.config import DisturbanceStep, PlantConfig, VehicleConfig
from gcs_hybrid.sim import dynamics
from gcs_hybrid.sim.compiled_rate import NG, NX, chunk_nodes, load_rate_step
from gcs_hybrid.sim.dynamics import RateCommand, make_plant
from gcs_hybrid.sim.rate_step import rate_step, step_coefficients

COMPILED = load_rate_step()
needs_compiler = pytest.mark.skipif(COMPILED is None, reason="no C compiler here")

finite = st.floats(-3.0, 3.0, allow_nan=False)
vec3 = st.tuples(finite, finite, finite)


@needs_compiler
@settings(max_examples=200, deadline=None)
@given(axis=vec3, angle=st.floats(0.0, math.pi), w=vec3, v=vec3, p=vec3,
       thrust=st.floats(0.0, 1.4), rates=vec3, thrust_cmd=st.floats(0.0, 1.4),
       h=st.floats(1e-5, 0.02), lam=st.floats(0.5, 40.0), accel=st.floats(5.0, 20.0),
       g=vec3)
def test_the_compiled_step_is_the_float_step(axis, angle, w, v, p, thrust, rates, thrust_cmd,
                                             h, lam, accel, g) -> None:
    norm = math.sqrt(sum(a * a for a in axis)) or 1.0
    q = (math.cos(angle / 2), *(math.sin(angle / 2) * a / norm for a in axis))
    coef = step_coefficients(h, lam)
    q1, w1, v1, p1, t1 = rate_step(q, w, v, p, thrust, rates, thrust_cmd, h, coef, accel, g)
    x = np.array([[*q, *w, *v, *p, thrust]])
    gin = np.array([[*rates, thrust_cmd, 0.0, *[0.0] * 6, accel, *g]])
    assert x.shape == (1, NX) and gin.shape == (1, NG)
    nodes = chunk_nodes(COMPILED, x, gin, np.array([[h, *coef]]))
    np.testing.assert_array_equal(nodes[0, 0], x[0])
    expected = np.array([*q1, *w1, *v1, *p1, t1])
    np.testing.assert_allclose(nodes[0, 1], expected, rtol=1e-13, atol=1e-13)


def _fly(plant_cfg: PlantConfig, vehicle: VehicleConfig, seed: int) -> np.ndarray:
    """The states after each event of random commands held between events at 7, 30 and 120 Hz
    (chunks of up to 9 steps of the 1 kHz grid, partial ones at 120 Hz)."""
    plant = make_plant(vehicle, plant_cfg)
    rng = np.random.default_rng(seed)
    events = sorted({k / r for r in (7.0, 30.0, 120.0) for k in range(1, int(0.5 * r) + 1)})
    rows = []
    for t in events:
        s = plant.advance(t, RateCommand(float(rng.uniform(0.3, 1.4)), 2.0 * rng.normal(size=3)))
        rows.append(np.concatenate(((s.t,), s.p, s.v, s.q, s.w, (s.thrust_N,))))
    return np.array(rows)


@needs_compiler
@pytest.mark.parametrize(("vehicle", "plant_cfg"), [
    (VehicleConfig(), PlantConfig(initial_position_m=(0.0, 0.0, -1.0))),
    (VehicleConfig(mass_kg=0.09, lag_pole_hz=2.0),
     PlantConfig(initial_yaw_deg=100.0, initial_rates_deg_s=(10, -20, 30), lag=False,
                 disturbance_m_s2=(0.1, 0.0, 0.0))),
    (VehicleConfig(max_thrust_N=1.0),
     PlantConfig(initial_position_m=(0.0, 0.0, 0.0),
                 disturbance_steps=(DisturbanceStep(0.0555, (0.2, 0.1, -0.3)),
                                    DisturbanceStep(0.3, (0.0, 0.0, 0.0))))),
    (VehicleConfig(), PlantConfig(saturate=False, thrust_efficiency=0.9,
                                  initial_position_m=(0.0, 0.0, -0.01))),
])
def test_a_plant_on_the_compiled_step_flies_as_one_on_numpy_chunks(
        vehicle: VehicleConfig, plant_cfg: PlantConfig, monkeypatch: pytest.MonkeyPatch) -> None:
    chunks = []
    on_compiled = dynamics.RatePlant._compiled_nodes

    def counted(self, chunk, key, hs, thrust, rates):
        chunks.append(len(hs))
        return on_compiled(self, chunk, key, hs, thrust, rates)

    monkeypatch.setattr(dynamics.RatePlant, "_compiled_nodes", counted)
    compiled = _fly(plant_cfg, vehicle, seed=1)
    assert len(chunks) > 20 and max(chunks) >= 8  # the chunks of many steps ran compiled
    monkeypatch.setattr(dynamics, "load_rate_step", lambda: None)
    numpy_chunks = _fly(plant_cfg, vehicle, seed=1)
    assert np.max(np.abs(compiled - numpy_chunks)) <= 1e-9
    assert np.ptp(compiled[:, 7:11], axis=0).max() > 0.05  # it turned
