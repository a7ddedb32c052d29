"""Specification of the simulated vehicle physics (gcs_hybrid.sim.dynamics)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gcs_hybrid.config import DisturbanceStep, PlantConfig, VehicleConfig
from gcs_hybrid.rotations import quat_conjugate, quat_multiply, quat_to_matrix
from gcs_hybrid.sim.dynamics import (
    PlantState,
    RateCommand,
    RatePlant,
    TorqueCommand,
    TorquePlant,
    make_plant,
)

VEHICLE = VehicleConfig()
HOVER_N = VEHICLE.mass_kg * VEHICLE.gravity_m_s2
ZERO = np.zeros(3)


def airborne(**kw: object) -> PlantConfig:
    """A plant 1 m up (NED z = -1), at rest, level."""
    return PlantConfig(**{"initial_position_m": (0.0, 0.0, -1.0), **kw})


def attitude_error_rad(q: np.ndarray, q_ref: np.ndarray) -> float:
    dq = quat_multiply(quat_conjugate(q_ref), q)
    return 2.0 * math.atan2(np.linalg.norm(dq[1:]), abs(dq[0]))


def fly(plant: RatePlant | TorquePlant, commands: list, chunk_s: float) -> PlantState:
    t = plant.state.t
    for cmd in commands:
        t += chunk_s
        state = plant.advance(t, cmd)
    return state


# --- equilibrium, lag, limits --------------------------------------------------------------


def test_hover_equilibrium_holds_for_five_seconds() -> None:
    plant = RatePlant(VEHICLE, airborne())
    start = plant.state
    assert start.thrust_N == pytest.approx(HOVER_N)
    state = fly(plant, [RateCommand(HOVER_N, ZERO)] * 500, 0.01)
    assert state.t == pytest.approx(5.0)
    np.testing.assert_allclose(state.p, start.p, atol=1e-9)
    np.testing.assert_allclose(state.v, ZERO, atol=1e-9)
    np.testing.assert_allclose(state.q, [1.0, 0.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(state.w, ZERO, atol=1e-9)


def test_rate_step_reaches_one_minus_inverse_e_at_one_over_lambda() -> None:
    lam = VEHICLE.lag_rad_s
    assert lam == pytest.approx(2.0 * math.pi * 1.5)
    plant = RatePlant(VEHICLE, airborne())
    step = np.array([1.0, -0.5, 2.0])
    state = plant.advance(1.0 / lam, RateCommand(HOVER_N, step))
    np.testing.assert_allclose(state.w, (1.0 - math.exp(-1.0)) * step, rtol=1e-12)


def test_thrust_step_follows_the_same_lag() -> None:
    plant = RatePlant(VEHICLE, airborne())
    state = plant.advance(1.0 / VEHICLE.lag_rad_s, RateCommand(HOVER_N + 0.2, ZERO))
    assert state.thrust_N == pytest.approx(HOVER_N + 0.2 * (1.0 - math.exp(-1.0)), rel=1e-12)


def test_without_lag_the_command_acts_at_once() -> None:
    plant = RatePlant(VEHICLE, airborne(lag=False))
    state = plant.advance(0.001, RateCommand(1.0, np.array([0.3, 0.0, 0.0])))
    assert state.thrust_N == 1.0
    np.testing.assert_array_equal(state.w, [0.3, 0.0, 0.0])


def test_thrust_and_rates_clip_at_the_mqx_limits_in_steady_state() -> None:
    plant = RatePlant(VEHICLE, PlantConfig(floor=False))
    state = plant.advance(10.0, RateCommand(2.0, np.array([10.0, -10.0, 10.0])))
    assert state.thrust_N == pytest.approx(1.37, abs=1e-9)
    np.testing.assert_allclose(np.degrees(state.w), [200.0, -200.0, 300.0], atol=1e-6)
    state = plant.advance(20.0, RateCommand(-1.0, ZERO))
    assert state.thrust_N == pytest.approx(0.0, abs=1e-9)


def test_without_saturation_the_command_is_not_clipped() -> None:
    plant = RatePlant(VEHICLE, PlantConfig(floor=False, saturate=False, lag=False))
    state = plant.advance(0.01, RateCommand(2.0, np.array([10.0, 0.0, 0.0])))
    assert state.thrust_N == 2.0
    assert state.w[0] == 10.0


# --- accuracy against a tight reference solution ---------------------------------------------


def _quat_rate(q: np.ndarray, w: np.ndarray) -> np.ndarray:
    return 0.5 * quat_multiply(q, np.concatenate(([0.0], w)))


def _rate_ode(lam: float, k_thrust: float, g: float, b: np.ndarray, cmd: RateCommand):
    def f(_t: float, x: np.ndarray) -> np.ndarray:
        v, q, w, thrust = x[3:6], x[6:10], x[10:13], x[13]
        a = -quat_to_matrix(q)[:, 2] * thrust * k_thrust + g * np.array([0, 0, 1.0]) + b
        return np.concatenate((v, a, _quat_rate(q, w), lam * (cmd.body_rates - w),
                               [lam * (cmd.thrust_N - thrust)]))
    return f


def _torque_ode(J: np.ndarray, k_thrust: float, g: float, b: np.ndarray, cmd: TorqueCommand):
    def f(_t: float, x: np.ndarray) -> np.ndarray:
        v, q, w = x[3:6], x[6:10], x[10:13]
        a = -quat_to_matrix(q)[:, 2] * cmd.thrust_N * k_thrust + g * np.array([0, 0, 1.0]) + b
        dw = (cmd.torque_Nm - np.cross(w, J * w)) / J
        return np.concatenate((v, a, _quat_rate(q, w), dw, [0.0]))
    return f


def _reference(make_ode, x0: np.ndarray, segments: list[tuple[float, float, object]],
               disturbance: PlantConfig) -> np.ndarray:
    """solve_ivp (rtol 1e-10) over command segments, split at disturbance steps."""
    breaks = [s.t_s for s in disturbance.disturbance_steps]
    x = x0
    for t_a, t_b, cmd in segments:
        cuts = [t_a] + [tb for tb in breaks if t_a < tb < t_b] + [t_b]
        for lo, hi in zip(cuts[:-1], cuts[1:], strict=True):
            b = np.array(disturbance.disturbance_m_s2)
            for step in disturbance.disturbance_steps:
                if lo >= step.t_s:
                    b = np.array(step.accel_m_s2)
            sol = solve_ivp(make_ode(b, cmd), (lo, hi), x, method="DOP853", rtol=1e-10,
                            atol=1e-12)
            x = sol.y[:, -1]
    return x


def _varying_segments(kind: str) -> list[tuple[float, float, object]]:
    """A 2 s command sequence, changing every 20 ms, some chunk ends off the 1 ms grid."""
    rng = np.random.default_rng(7)
    ends = np.concatenate((np.arange(0.02, 1.0, 0.02), [1.0125], np.arange(1.04, 2.001, 0.02)))
    segments, t = [], 0.0
    for t_b in ends:
        thrust = HOVER_N + rng.uniform(-0.2, 0.3)
        if kind == "rate":
            cmd = RateCommand(thrust, rng.uniform(-3.0, 3.0, 3))
        else:
            cmd = TorqueCommand(thrust, rng.uniform(-3e-5, 3e-5, 3))
        segments.append((t, float(t_b), cmd))
        t = float(t_b)
    return segments


ACCURACY_PLANT = PlantConfig(
    floor=False, saturate=False, thrust_efficiency=0.9, initial_position_m=(0.1, 0.2, -1.0),
    initial_velocity_m_s=(0.3, -0.2, 0.1), initial_yaw_deg=30.0, initial_pitch_deg=-10.0,
    initial_roll_deg=20.0, initial_rates_deg_s=(20.0, -30.0, 45.0),
    disturbance_m_s2=(0.2, -0.1, 0.05),
    disturbance_steps=(DisturbanceStep(t_s=0.7305, accel_m_s2=(-0.3, 0.4, 0.1)),))


@pytest.mark.parametrize("kind", ["rate", "torque"])
def test_integration_matches_a_tight_reference_solution(kind: str) -> None:
    plant = make_plant(VEHICLE, PlantConfig(**{**ACCURACY_PLANT.__dict__, "model": kind}))
    s0 = plant.state
    x0 = np.concatenate((s0.p, s0.v, s0.q, s0.w, [s0.thrust_N]))
    k_thrust = ACCURACY_PLANT.thrust_efficiency / VEHICLE.mass_kg
    g = VEHICLE.gravity_m_s2
    if kind == "rate":
        def make_ode(b, cmd):
            return _rate_ode(VEHICLE.lag_rad_s, k_thrust, g, b, cmd)
    else:
        J = np.array(VEHICLE.inertia_kg_m2)

        def make_ode(b, cmd):
            return _torque_ode(J, k_thrust, g, b, cmd)
    segments = _varying_segments(kind)
    for _t_a, t_b, cmd in segments:
        state = plant.advance(t_b, cmd)
    ref = _reference(make_ode, x0, segments, ACCURACY_PLANT)
    assert state.t == pytest.approx(2.0)
    assert np.linalg.norm(state.p - ref[:3]) < 1e-6
    assert np.linalg.norm(state.v - ref[3:6]) < 1e-6
    assert attitude_error_rad(state.q, ref[6:10] / np.linalg.norm(ref[6:10])) < 1e-6
    assert np.linalg.norm(state.w - ref[10:13]) < 1e-6
    assert abs(np.linalg.norm(state.q) - 1.0) < 1e-12
    assert np.linalg.norm(state.p - s0.p) > 0.1  # the flight went somewhere


def test_quaternion_stays_unit_over_a_long_spin() -> None:
    plant = RatePlant(VEHICLE, PlantConfig(floor=False))
    state = fly(plant, [RateCommand(HOVER_N, np.array([3.0, -2.0, 5.0]))] * 3000, 0.01)
    assert abs(np.linalg.norm(state.q) - 1.0) < 1e-12


def test_chunking_does_not_change_the_result_beyond_round_off() -> None:
    cmd = RateCommand(HOVER_N + 0.1, np.array([0.5, -1.0, 2.0]))
    one = RatePlant(VEHICLE, airborne()).advance(0.5, cmd)
    many = fly(RatePlant(VEHICLE, airborne()), [cmd] * 50, 0.01)
    np.testing.assert_allclose(many.p, one.p, atol=1e-12)
    np.testing.assert_allclose(many.q, one.q, atol=1e-12)


@pytest.mark.parametrize("start", ["airborne", "on the floor"])
def test_one_step_at_a_time_as_the_sitl_vehicle_steps_matches_the_chunked_result(
        start: str) -> None:
    """The SITL vehicle advances one 1 ms step at a time (a path of its own, on plain floats);
    over a varying command sequence, with a lift-off from the floor, it agrees with 20 ms
    chunks to round-off."""
    cfg = airborne() if start == "airborne" else PlantConfig(initial_position_m=(0.0, 1.0, 0.0))
    chunked, stepped = RatePlant(VEHICLE, cfg), RatePlant(VEHICLE, cfg)
    for _t_a, t_b, cmd in _varying_segments("rate"):
        a = chunked.advance(t_b, cmd)
        while stepped.state.t < t_b - 1e-12:
            b = stepped.advance(min(t_b, round(stepped.state.t * 1000.0 + 1.0) / 1000.0), cmd)
    assert a.p[2] < -0.05  # it flew
    for name in ("p", "v", "q", "w"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), atol=1e-9, err_msg=name)
    assert b.thrust_N == pytest.approx(a.thrust_N, abs=1e-12)


@pytest.mark.parametrize("model", ["rate", "torque"])
@pytest.mark.parametrize("start", ["airborne", "on the floor", "falling onto the floor"])
def test_a_path_holds_every_step_s_state_as_stepping_one_step_at_a_time_would(
        model: str, start: str) -> None:
    """``advance_path`` (the SITL vehicle's look-ahead) over 73 steps, across a disturbance
    step and with the floor, row by row against one 1 ms ``advance`` at a time; a plant set
    back to a row (a command changed there) goes on as the stepped one."""
    step = DisturbanceStep(t_s=0.0405, accel_m_s2=(0.3, 0.0, -0.2))
    at = {"airborne": (0.0, 0.0, -1.0), "on the floor": (0.0, 0.0, 0.0),
          "falling onto the floor": (0.0, 0.0, -0.01)}[start]
    cfg = PlantConfig(model=model, initial_position_m=at, initial_velocity_m_s=(0.3, 0.0, 1.0)
                      if start.startswith("falling") else (0.0, 0.0, 0.0),
                      disturbance_steps=(step,))
    cmd = (RateCommand(0.9 * HOVER_N, np.array([0.3, -0.2, 0.5])) if model == "rate"
           else TorqueCommand(0.9 * HOVER_N, np.array([1e-6, 0.0, -1e-6])))
    ahead, stepped = make_plant(VEHICLE, cfg), make_plant(VEHICLE, cfg)
    path = ahead.advance_path(0.073, cmd)
    assert len(path) == 73
    for k in range(1, 74):
        b, a = stepped.advance(k / 1000.0, cmd), path.state(k - 1, k / 1000.0)
        for name in ("p", "v", "q", "w"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0.0, atol=1e-12,
                                       err_msg=f"{name} at step {k}")
        assert a.thrust_N == pytest.approx(b.thrust_N, abs=1e-12)
    other = replace(cmd, thrust_N=1.2 * HOVER_N)
    restarted, reference = make_plant(VEHICLE, cfg), make_plant(VEHICLE, cfg)
    restarted.set_state(path.state(29, 0.03))
    for k in range(1, 51):
        expected = reference.advance(k / 1000.0, cmd if k <= 30 else other)
    np.testing.assert_allclose(restarted.advance(0.05, other).p, expected.p, atol=1e-12)


def test_a_path_must_go_forward() -> None:
    plant = RatePlant(VEHICLE, airborne())
    with pytest.raises(ValueError, match="not later"):
        plant.advance_path(0.0, RateCommand(HOVER_N, ZERO))


# --- disturbance ---------------------------------------------------------------------------


def test_disturbance_step_takes_effect_at_its_time() -> None:
    step = DisturbanceStep(t_s=1.0, accel_m_s2=(0.5, 0.0, 0.0))
    plant = RatePlant(VEHICLE, airborne(disturbance_steps=(step,)))
    hover = RateCommand(HOVER_N, ZERO)
    before = plant.advance(1.0, hover)
    np.testing.assert_allclose(before.v, ZERO, atol=1e-12)
    after = plant.advance(1.5, hover)
    np.testing.assert_allclose(after.v, [0.25, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(after.p - before.p, [0.5 * 0.5 * 0.25, 0.0, 0.0], atol=1e-12)


def test_constant_disturbance_accelerates_the_hovering_vehicle() -> None:
    plant = RatePlant(VEHICLE, airborne(disturbance_m_s2=(0.0, -0.2, 0.0)))
    state = plant.advance(2.0, RateCommand(HOVER_N, ZERO))
    np.testing.assert_allclose(state.v, [0.0, -0.4, 0.0], atol=1e-9)


# --- floor ---------------------------------------------------------------------------------


@pytest.mark.parametrize("model", ["rate", "torque"])
def test_disarmed_vehicle_on_the_floor_stays_there(model: str) -> None:
    plant = make_plant(VEHICLE, PlantConfig(model=model, initial_position_m=(1.0, 2.0, 0.0)))
    assert plant.state.thrust_N == 0.0
    cmd = RateCommand(0.0, ZERO) if model == "rate" else TorqueCommand(0.0, ZERO)
    state = fly(plant, [cmd] * 200, 0.01)
    np.testing.assert_array_equal(state.p, [1.0, 2.0, 0.0])
    np.testing.assert_array_equal(state.v, ZERO)


def test_dropped_vehicle_stops_at_the_floor() -> None:
    plant = RatePlant(VEHICLE, airborne(initial_velocity_m_s=(0.5, 0.0, 0.0)))
    falling = plant.advance(0.3, RateCommand(0.0, ZERO))
    assert falling.p[2] > -1.0 and falling.v[2] > 0.0
    state = fly(plant, [RateCommand(0.0, ZERO)] * 200, 0.01)
    assert state.p[2] == 0.0
    np.testing.assert_array_equal(state.v, ZERO)
    x_landed = state.p[0]
    state = fly(plant, [RateCommand(0.0, ZERO)] * 50, 0.01)
    assert state.p[0] == x_landed  # no sliding


def test_vehicle_on_the_floor_does_not_slide_under_tilted_thrust_below_weight() -> None:
    plant = RatePlant(VEHICLE, PlantConfig(initial_position_m=(0.0, 0.0, 0.0),
                                           initial_roll_deg=20.0))
    state = fly(plant, [RateCommand(0.5 * HOVER_N, ZERO)] * 100, 0.01)
    np.testing.assert_array_equal(state.p, ZERO)


def test_vehicle_lifts_off_when_thrust_exceeds_weight() -> None:
    plant = RatePlant(VEHICLE, PlantConfig(initial_position_m=(0.0, 0.0, 0.0)))
    grounded = fly(plant, [RateCommand(0.95 * HOVER_N, ZERO)] * 100, 0.01)
    assert grounded.p[2] == 0.0
    state = fly(plant, [RateCommand(1.2 * HOVER_N, ZERO)] * 100, 0.01)
    assert state.p[2] < -0.05 and state.v[2] < 0.0


def test_without_floor_the_vehicle_falls_through_z_zero() -> None:
    plant = RatePlant(VEHICLE, airborne(floor=False))
    state = plant.advance(1.0, RateCommand(0.0, ZERO))
    assert state.p[2] > 0.0


# --- torque plant --------------------------------------------------------------------------


def test_torque_free_spinning_body_conserves_angular_momentum_and_energy() -> None:
    plant = TorquePlant(VEHICLE, PlantConfig(floor=False, initial_rates_deg_s=(200.0, 50.0, 300.0)))
    J = np.array(VEHICLE.inertia_kg_m2)
    s0 = plant.state
    state = fly(plant, [TorqueCommand(0.0, ZERO)] * 200, 0.01)
    assert np.linalg.norm(J * state.w) == pytest.approx(np.linalg.norm(J * s0.w), rel=1e-9)
    assert state.w @ (J * state.w) == pytest.approx(s0.w @ (J * s0.w), rel=1e-9)
    # and the momentum is constant in the inertial frame
    np.testing.assert_allclose(state.R @ (J * state.w), s0.R @ (J * s0.w), rtol=0, atol=1e-12)


def test_torque_plant_thrust_acts_at_once_and_clips() -> None:
    plant = TorquePlant(VEHICLE, airborne())
    assert plant.advance(0.001, TorqueCommand(5.0, ZERO)).thrust_N == VEHICLE.max_thrust_N


# --- interface -----------------------------------------------------------------------------


def test_make_plant_chooses_by_model() -> None:
    assert isinstance(make_plant(VEHICLE, PlantConfig(model="rate")), RatePlant)
    assert isinstance(make_plant(VEHICLE, PlantConfig(model="torque")), TorquePlant)


def test_initial_state_comes_from_the_config_and_t0() -> None:
    cfg = PlantConfig(initial_position_m=(1.0, 2.0, -3.0), initial_velocity_m_s=(0.1, 0.2, 0.3),
                      initial_yaw_deg=90.0, initial_rates_deg_s=(0.0, 0.0, 180.0))
    state = RatePlant(VEHICLE, cfg, t0=4.0).state
    assert state.t == 4.0
    np.testing.assert_array_equal(state.p, [1.0, 2.0, -3.0])
    np.testing.assert_array_equal(state.v, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(state.R @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(state.w, [0.0, 0.0, math.pi])


def test_explicit_initial_state_is_used_and_state_is_a_copy() -> None:
    given = PlantState(t=1.0, p=np.array([0.0, 0.0, -2.0]), v=ZERO.copy(),
                       q=np.array([1.0, 0.0, 0.0, 0.0]), w=ZERO.copy(), thrust_N=HOVER_N)
    plant = RatePlant(VEHICLE, PlantConfig(), state=given)
    given.p[2] = 5.0
    copy = plant.state
    copy.p[0] = 9.0
    np.testing.assert_array_equal(plant.state.p, [0.0, 0.0, -2.0])
    assert plant.state.t == 1.0


def test_off_grid_end_times_take_a_partial_step() -> None:
    plant = RatePlant(VEHICLE, airborne())
    cmd = RateCommand(HOVER_N, np.array([0.0, 0.0, 1.0]))
    state = plant.advance(0.0105, cmd)
    assert state.t == 0.0105
    state = plant.advance(0.0200, cmd)
    ref = RatePlant(VEHICLE, airborne()).advance(0.02, cmd)
    np.testing.assert_allclose(state.q, ref.q, atol=1e-13)


def test_advance_to_the_current_time_changes_nothing() -> None:
    plant = RatePlant(VEHICLE, airborne())
    before = plant.state
    after = plant.advance(0.0, RateCommand(1.0, np.ones(3)))
    np.testing.assert_array_equal(after.p, before.p)
    np.testing.assert_array_equal(after.w, before.w)


def test_advance_rejects_going_back_in_time() -> None:
    plant = RatePlant(VEHICLE, airborne())
    plant.advance(1.0, RateCommand(HOVER_N, ZERO))
    with pytest.raises(ValueError, match="t_end"):
        plant.advance(0.5, RateCommand(HOVER_N, ZERO))
    with pytest.raises(ValueError, match="t_end"):
        plant.advance(math.nan, RateCommand(HOVER_N, ZERO))


@pytest.mark.parametrize(("command", "field"), [
    (RateCommand(math.nan, ZERO), "RateCommand.thrust_N"),
    (RateCommand(math.inf, ZERO), "RateCommand.thrust_N"),
    (RateCommand(HOVER_N, np.array([0.0, math.nan, 0.0])), "RateCommand.body_rates"),
    (RateCommand(HOVER_N, np.zeros(2)), "RateCommand.body_rates"),
    (TorqueCommand(HOVER_N, ZERO), "expected a RateCommand"),
])
def test_rate_plant_rejects_bad_commands_naming_the_field(command, field: str) -> None:
    plant = RatePlant(VEHICLE, airborne())
    with pytest.raises(ValueError, match=field):
        plant.advance(0.01, command)
    assert plant.state.t == 0.0


def test_torque_plant_rejects_non_finite_torque_naming_the_field() -> None:
    plant = TorquePlant(VEHICLE, airborne())
    with pytest.raises(ValueError, match="TorqueCommand.torque_Nm"):
        plant.advance(0.01, TorqueCommand(HOVER_N, np.array([math.inf, 0.0, 0.0])))
