"""Global convergence on the nominal model (no saturation, no lag, L = I, constant b != 0).

From a thousand random initial states per level (attitude uniform on SO(3), position within
5 m of the reference, speed up to 3 m/s, h0 = +1 and -1 alike) every flight converges: its position
error falls below the paper's 10 cm with |eta1| > 0.99 and stays there
(``convergence_time_s``), tracking the paper's circle. The controller runs sampled at 50 Hz
on the exact state; the kinematic level drives the rate plant (no lag), the full level the
torque plant (eq. 4d). All the flights of a level are one batch of the batched simulator, each
ending once it has stayed converged for 5 s; the slowest are printed.

Convergence within 20 s from every start does not hold with Section 7's gains, and the theorems
do not promise a time: eq. (13) commands T = m|mu| whatever the attitude error, so a vehicle
starting upside down accelerates downwards at up to 2 g during its flip, falls 20-40 m, the
integral state winds up, and the saturated position loop (at most K = 1 m/s^2 per axis) takes
30-60 s to bring it back; strongly tilted starts can take a minute even at 115 deg of error on
the side h0 picks (h0 eta1(0) = 0.54: 65 s at the full level). So every start must converge
within 120 s, and the starts within about 90 deg of the commanded attitude on the side h0 picks
(h0 eta1(0) >= 0.7, eta1 of R R0^T at the first evaluation) within 20 s (README, "Notes").
The nominal model is integrated at 250 Hz (RK4 for the torque plant, the exact rotation of the
rate plant): ample for time constants of 1/kw = 25 ms and more.
"""

from __future__ import annotations

import numpy as np
import pytest

from gcs_hybrid.config import Config, config_from_dict
from gcs_hybrid.control.controller import ControllerState, control_law
from gcs_hybrid.control.params import ControlParams
from gcs_hybrid.reference.trajectory import reference_from_config
from gcs_hybrid.rotations import matrix_to_euler_zyx, random_rotation
from gcs_hybrid.sim.lockstep import simulate_batch

N_STARTS = 1000
HORIZON_S = 120.0
ISSUE_HORIZON_S = 20.0
NEAR_H_ETA1 = 0.7  #: h0 eta1(0) of the starts held to ISSUE_HORIZON_S
STAY_S = 5.0
B = (0.3, -0.2, 0.25)


def _starts(level: str, rng: np.random.Generator) -> tuple[list[Config], np.ndarray]:
    """The configs of N_STARTS random starts, and each start's h0 eta1(0)."""
    base = config_from_dict({}, {
        "controller.level": level, "controller.compensate_lag": False,
        "controller.compensate_latency": False, "sim.state_source": "truth",
        "sim.duration_s": HORIZON_S,
        "plant.model": "rate" if level == "kinematic" else "torque",
        "plant.saturate": False, "plant.lag": False, "plant.floor": False,
        "plant.disturbance_m_s2": list(B), "mocap.rate_hz": 1.0, "plant.physics_rate_hz": 250.0,
    })
    ref0 = reference_from_config(base)(0.0)
    P = ControlParams.from_config(base)
    cfgs, h_eta = [], []
    for _ in range(N_STARTS):
        R0 = random_rotation(rng)
        yaw, pitch, roll = np.degrees(matrix_to_euler_zyx(R0))
        direction = rng.normal(size=3)
        offset = direction / np.linalg.norm(direction) * 5.0 * rng.uniform() ** (1 / 3)
        speed_dir = rng.normal(size=3)
        velocity = speed_dir / np.linalg.norm(speed_dir) * 3.0 * rng.uniform()
        h0 = int(rng.choice([-1, 1]))
        cfgs.append(base.replace({
            "controller.h0": h0, "plant.initial_yaw_deg": float(yaw),
            "plant.initial_pitch_deg": float(pitch), "plant.initial_roll_deg": float(roll),
            "plant.initial_position_m": [float(x) for x in ref0.p + offset],
            "plant.initial_velocity_m_s": [float(x) for x in velocity]}))
        start = control_law(P, 0.0, ref0.p + offset, velocity, R0, np.zeros(3), ref0,
                            ControllerState(h=h0))
        h_eta.append(h0 * start.state.eta1)  # eta1 of R(0) R0(0)^T, lifted with eta1 >= 0
    return cfgs, np.array(h_eta)


@pytest.mark.parametrize("level", ["kinematic", "full"])
def test_every_random_start_converges(level):
    cfgs, h_eta = _starts(level, np.random.default_rng(2024 if level == "full" else 2025))
    flights = simulate_batch(cfgs, stop_converged_s=STAY_S)
    times = np.array([np.inf if f.summary["convergence_time_s"] is None
                      else f.summary["convergence_time_s"] for f in flights])
    slow = np.argsort(times)[-5:][::-1]
    print(f"\n{level}: {len(times)} starts, convergence time median {np.median(times):.1f} s, "
          f"p90 {np.percentile(times, 90):.1f} s; slowest: " + ", ".join(
              f"{times[i]:.1f} s (h0 eta1(0) = {h_eta[i]:+.2f})" for i in slow))
    assert np.all(np.isfinite(times)), (
        f"{np.sum(~np.isfinite(times))} of {len(times)} starts did not converge in {HORIZON_S} s")
    near = h_eta >= NEAR_H_ETA1
    assert np.sum(near) >= 0.05 * len(times)  # about 10% expected
    assert np.all(times[near] <= ISSUE_HORIZON_S), (
        f"starts with h0 eta1 >= {NEAR_H_ETA1} took up to {np.max(times[near]):.1f} s")
