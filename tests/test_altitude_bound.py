"""The altitude a tilted start at rest must lose (gcs_hybrid.study.altitude_bound): zero when
level, growing with the tilt, the lower bound below what an admissible flip loses, the single
thrust switch as good as any piecewise-constant thrust command (a linear program), and the flip's
figure what the simulator's rate plant loses when flown the same open-loop commands."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import linprog

from gcs_hybrid.config import config_from_dict
from gcs_hybrid.sim.dynamics import RateCommand, make_plant
from gcs_hybrid.study.altitude_bound import (
    Vehicle,
    altitude_loss_lower_bound,
    altitude_loss_single_axis_flip,
    depth,
    fastest_tilt,
    flip_switch_times,
)

MQX = Vehicle()
TILTS_DEG = [0.0, 20.0, 60.0, 90.0, 130.0, 150.0, 165.0, 180.0]


def test_a_level_start_at_rest_loses_nothing():
    assert altitude_loss_lower_bound(0.0).loss_m == 0.0
    assert altitude_loss_single_axis_flip(0.0).loss_m == 0.0


def test_the_losses_grow_with_the_tilt_and_the_bound_stays_below_the_flip():
    lower = [altitude_loss_lower_bound(math.radians(a)).loss_m for a in TILTS_DEG]
    flip = [altitude_loss_single_axis_flip(math.radians(a)).loss_m for a in TILTS_DEG]
    assert all(np.diff(lower) >= 0) and all(np.diff(flip) >= 0)
    assert all(lo <= up + 1e-9 for lo, up in zip(lower, flip, strict=True))
    assert lower[-1] > 1.0, "upside down at rest cannot recover within a metre"


def test_the_fastest_tilt_turns_at_the_combined_roll_and_pitch_limit():
    t = np.array([0.0, 2.0])
    theta = fastest_tilt(MQX, math.pi, t)
    assert theta[0] == math.pi and theta[1] == 0.0
    w = math.hypot(*MQX.max_rate_rad_s)
    late = fastest_tilt(MQX, 100.0, np.array([1.0, 1.1]))
    assert -np.diff(late)[0] == pytest.approx(w * 0.1, rel=1e-3)


@pytest.mark.parametrize("tilt_deg", [150.0, 180.0])
def test_no_piecewise_constant_thrust_command_beats_the_single_switch(tilt_deg):
    """The lower bound's tilt profile fixed, z(t) is affine in the thrust command: minimising
    max z over commands constant on 20 ms pieces is a linear program."""
    tilt = math.radians(tilt_deg)
    best = altitude_loss_lower_bound(tilt)
    dt, piece = 2e-3, 10
    t = np.arange(0.0, best.bottom_s + 1.5, dt)
    cos_tilt = np.cos(fastest_tilt(MQX, tilt, t))
    lam, edges = MQX.lag_rad_s, t[::piece]
    free = depth(MQX, t, cos_tilt, MQX.thrust0_N * np.exp(-lam * t))
    zero = depth(MQX, t, cos_tilt, np.zeros_like(t))
    columns = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        on = np.where(t < a, 0.0, -np.expm1(-lam * np.clip(t - a, 0.0, b - a)))
        unit = on * np.exp(-lam * np.maximum(t - b, 0.0))
        columns.append(depth(MQX, t, cos_tilt, unit) - zero)
    A = np.array(columns).T
    n = A.shape[1]
    res = linprog(np.r_[np.zeros(n), 1.0], A_ub=np.c_[A, -np.ones(len(t))], b_ub=-free,
                  bounds=[(0.0, MQX.max_thrust_N)] * n + [(None, None)], method="highs")
    assert res.status == 0
    assert res.fun >= best.loss_m - 0.02, (res.fun, best.loss_m)
    assert res.fun <= best.loss_m + 0.15, "the 20 ms pieces should come near the single switch"


@pytest.mark.parametrize("tilt_deg", [130.0, 180.0])
def test_the_flip_loses_in_the_simulator_what_the_module_computes(tilt_deg):
    """The rate plant (lags, limits) flown the flip's open-loop commands: roll rate -w_max, then
    +w_max until upright, then 0; thrust 0, then T_max from the switch time."""
    tilt = math.radians(tilt_deg)
    flip = altitude_loss_single_axis_flip(tilt)
    cfg = config_from_dict({}, {"plant.start_on_floor": False, "plant.floor": False,
                                "plant.initial_position_m": [0.0, 0.0, -100.0],
                                "plant.initial_roll_deg": tilt_deg})
    plant = make_plant(cfg.vehicle, cfg.plant)
    wm = MQX.max_rate_rad_s[0]
    tau, upright = flip_switch_times(MQX, tilt)
    assert upright == flip.upright_s
    z0, lowest, dt = plant.state.p[2], 0.0, 1e-3
    for t in np.arange(0.0, flip.bottom_s + 1.0, dt):
        rate = -wm if t < tau else wm if t < upright else 0.0
        thrust = 0.0 if t < flip.switch_s else MQX.max_thrust_N
        st = plant.advance(t + dt, RateCommand(thrust, np.array([rate, 0.0, 0.0])))
        lowest = max(lowest, st.p[2] - z0)
    assert abs(st.q[1]) < 0.01, "upright at the end"
    assert lowest == pytest.approx(flip.loss_m, abs=0.02)


def test_from_upside_down_the_bound_is_what_a_flip_about_the_body_diagonal_loses():
    """From roll = 180 deg a rotation about the body axis (1, 1, 0)/sqrt(2), both rates at
    200 deg/s, is admissible and turns the thrust axis up at the combined rate: the bound is tight
    there (the instant stop it allows costs nothing measurable)."""
    diagonal = Vehicle(max_rate_rad_s=(math.hypot(*MQX.max_rate_rad_s),) * 2)
    flip = altitude_loss_single_axis_flip(math.pi, diagonal)
    bound = altitude_loss_lower_bound(math.pi)
    assert bound.loss_m <= flip.loss_m <= bound.loss_m + 0.05
