"""``sim.rest_s``: the lockstep simulation's vehicle at rest before t = 0, as a flight's waits on
the floor for its takeoff (its frames fused by the filter, no control step), so that its first
step is at t = 0, as the flight's is at its takeoff (tests/test_sitl_lockstep.py compares the
two)."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_hybrid.config import Config, ConfigError, load_config
from gcs_hybrid.sim.lockstep import simulate

SCENARIO = "config/scenarios/sitl_paper.yaml"
ON_THE_FLOOR = {"trajectory.start_s": 5.0, "sim.duration_s": 0.2,
                "mocap.position_noise_m": 0.0, "mocap.attitude_noise_deg": 0.0}


def _cfg(**overrides: object) -> Config:
    return load_config(SCENARIO, {**ON_THE_FLOOR, **overrides})


def test_after_a_rest_the_first_step_is_at_0_on_the_frame_captured_a_latency_before() -> None:
    cfg = _cfg(**{"sim.rest_s": 1.0})
    res = simulate(cfg)
    latency, rate = cfg.mocap.latency_s, cfg.mocap.rate_hz
    assert res.column("t")[0] == 0.0
    assert res.column("t_capture_s")[0] == pytest.approx(-latency, abs=1e-12)
    # Every frame of the rest and of the flight captured: k / rate for -1 s <= t <= 0.2 s.
    assert res.mocap_captured == round((1.0 + 0.2) * rate) + 1
    # The filter has the still vehicle where it rests (noise-free): the first step's view is its
    # frame predicted over the latency, idle on the floor: falling at g, as the flight's is.
    g = cfg.vehicle.gravity_m_s2
    np.testing.assert_allclose(res.quantity("est_v")[0], [0.0, 0.0, g * latency], atol=1e-12)
    np.testing.assert_allclose(res.quantity("est_p")[0], np.add(
        cfg.plant.initial_position_m, [0.0, 0.0, 0.5 * g * latency ** 2]), atol=1e-12)


def test_without_a_rest_the_first_step_waits_for_the_first_frame() -> None:
    cfg = _cfg()
    res = simulate(cfg)
    assert res.column("t")[0] == pytest.approx(cfg.mocap.latency_s, abs=1e-12)
    assert res.column("t_capture_s")[0] == 0.0


def test_a_rest_shorter_than_the_latency_gives_no_step_before_its_first_frame_arrives() -> None:
    cfg = _cfg(**{"sim.rest_s": 0.005})  # frames from t = 0 (the grid k / 100 Hz from -5 ms)
    res = simulate(cfg)
    assert res.column("t")[0] == pytest.approx(cfg.mocap.latency_s, abs=1e-12)


def test_the_rest_does_not_move_the_plant_it_starts_at_0_in_its_initial_state() -> None:
    cfg = _cfg(**{"sim.rest_s": 1.0})
    res = simulate(cfg)
    np.testing.assert_array_equal(res.quantity("p")[0], cfg.plant.initial_position_m)
    np.testing.assert_array_equal(res.quantity("v")[0], np.zeros(3))
    np.testing.assert_array_equal(res.quantity("w")[0], np.zeros(3))
    assert res.column("thrust_N")[0] == 0.0  # idle on the floor, as the flight's at its takeoff


def test_a_rest_is_a_time_of_0_s_or_more() -> None:
    with pytest.raises(ConfigError, match=r"sim\.rest_s: expected a time >= 0 s"):
        _cfg(**{"sim.rest_s": -0.1})


@pytest.mark.parametrize("moving", [{"plant.initial_velocity_m_s": [0.0, 0.1, 0.0]},
                                    {"plant.initial_rates_deg_s": [0.0, 0.0, 5.0]}])
def test_a_rest_is_refused_for_a_vehicle_that_starts_moving(moving: dict) -> None:
    with pytest.raises(ConfigError, match=r"sim\.rest_s: expected 0 for a vehicle that starts"):
        _cfg(**{"sim.rest_s": 1.0, **moving})
