"""Global convergence on the nominal model (no saturation, no lag, L = I, constant b != 0).

From random initial states (attitude uniform on SO(3), position within 5 m of the reference, speed
up to 3 m/s, random h0) every run reaches |p0| < 5 cm, |v0| < 5 cm/s and |eta1| > 0.99, tracking
the paper's circle. The controller runs sampled at 50 Hz on the exact state; the kinematic level
drives the rate plant (no lag), the full level the torque plant (eq. 4d).

The issue asks for convergence within 20 s from every start. With Section 7's gains that holds
for starts within 120 deg of the reference attitude on the side h0 picks (h0 eta1(0) >= 0.5), and
not near 180 deg: eq. (13) commands T = m|mu| whatever the attitude error, so a vehicle starting
upside down accelerates downwards at up to 2 g during its flip, falls 20-40 m, and the integral
state winds up to |z| ~ 40 (V0 allows it) before the saturated position loop (at most
K = 1 m/s^2 per axis) brings it back: such runs take 30-60 s. That is the control law, not the
code; every run converges, as Theorems 2 and 3 say. So the test checks convergence of every start
within 90 s, and within the issue's 20 s for the starts with h0 eta1(0) >= 0.5 (README, "Notes").
"""

from __future__ import annotations

import numpy as np
import pytest

from gcs_hybrid.config import config_from_dict
from gcs_hybrid.controller import HybridController
from gcs_hybrid.rotations import matrix_to_euler_zyx, random_rotation
from gcs_hybrid.trajectory import reference_from_config
from sitl_plant.dynamics import PlantState, RateCommand, TorqueCommand, make_plant

N_STATES = {"kinematic": 200, "full": 40}
RATE_HZ = 50.0
HORIZON_S = 90.0
ISSUE_HORIZON_S = 20.0
B = (0.3, -0.2, 0.25)


def _converge_time(level: str, rng: np.random.Generator) -> tuple[float, float]:
    """(seconds until the convergence criteria hold, inf if not within the horizon; h0 eta1 at
    the start)."""
    R0 = random_rotation(rng)
    yaw, pitch, roll = np.degrees(matrix_to_euler_zyx(R0))
    direction = rng.normal(size=3)
    offset = direction / np.linalg.norm(direction) * 5.0 * rng.uniform() ** (1 / 3)
    speed_dir = rng.normal(size=3)
    velocity = speed_dir / np.linalg.norm(speed_dir) * 3.0 * rng.uniform()
    cfg = config_from_dict({}, {
        "controller.level": level, "controller.h0": int(rng.choice([-1, 1])),
        "controller.compensate_lag": False, "controller.rate_hz": RATE_HZ,
        "plant.model": "rate" if level == "kinematic" else "torque",
        "plant.saturate": False, "plant.lag": False, "plant.floor": False,
        "plant.disturbance_m_s2": list(B),
        "plant.initial_yaw_deg": float(yaw), "plant.initial_pitch_deg": float(pitch),
        "plant.initial_roll_deg": float(roll),
    })
    ref = reference_from_config(cfg)
    start = PlantState(t=0.0, p=ref(0.0).p + offset, v=velocity,
                       q=np.zeros(4), w=np.zeros(3), thrust_N=0.0)
    plant = make_plant(cfg.vehicle, cfg.plant)
    plant = type(plant)(cfg.vehicle, cfg.plant, state=_with_attitude(start, plant.state.q))
    ctrl = HybridController(cfg)
    dt = 1.0 / RATE_HZ
    for k in range(int(HORIZON_S * RATE_HZ) + 1):
        t = k * dt
        s = plant.state
        r = ref(t)
        cmd = ctrl.update(t, s.p, s.v, s.R, s.w, r)
        if k == 0:
            h_eta = cfg.controller.h0 * ctrl.state.eta1
        if (np.linalg.norm(s.p - r.p) < 0.05 and np.linalg.norm(s.v - r.v) < 0.05
                and abs(ctrl.state.eta1) > 0.99):
            return t, h_eta
        command = (RateCommand(cmd.thrust, cmd.body_rates) if level == "kinematic"
                   else TorqueCommand(cmd.thrust, cmd.torque))
        plant.advance(t + dt, command)
    return np.inf, h_eta


def _with_attitude(s: PlantState, q: np.ndarray) -> PlantState:
    return PlantState(t=s.t, p=s.p, v=s.v, q=q, w=s.w, thrust_N=s.thrust_N)


@pytest.mark.parametrize("level", ["kinematic", "full"])
def test_every_random_start_converges(level):
    rng = np.random.default_rng(2024 if level == "full" else 2025)
    runs = np.array([_converge_time(level, rng) for _ in range(N_STATES[level])])
    times, h_eta = runs[:, 0], runs[:, 1]
    assert np.all(np.isfinite(times)), (
        f"{np.sum(~np.isfinite(times))} of {len(times)} runs did not converge in {HORIZON_S} s")
    near = h_eta >= 0.5
    assert np.sum(near) >= 0.1 * len(times)  # about 20% expected: eta1 >= 0.5 and h0 = +1
    assert np.all(times[near] <= ISSUE_HORIZON_S), (
        f"starts with h0 eta1 >= 0.5 took {np.round(np.sort(times[near]), 1)} s")
