"""The latency compensation's substeps: an interval that is a whole number of steps of
``max_step`` but for the round-off of clock times takes that many steps, not one more, in the
Python prediction, its compiled twin and the batched one; so a prediction does not depend on how
far from zero the clock reads (4.04 - 4.02 is 0.020000000000000462 s, 0.04 - 0.02 is 0.02 s)."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_hybrid.config import load_config
from gcs_hybrid.estimation.actuator_model import ActuatorState, actuator_command
from gcs_hybrid.estimation.command_history import MAX_STEP_S, CommandHistory
from gcs_hybrid.estimation.prediction import BatchHistory, PredictedState, predict, predict_batch
from gcs_hybrid.rotations import random_rotation

VEH = load_config("config/sitl.yaml").vehicle
#: Commands at these times before the window (none inside it), then the window [s].
COMMANDS_S = (0.0, 0.013)
WINDOW_S = (0.02, 0.04)


def _commands(shift: float) -> list[tuple[float, float, np.ndarray]]:
    rng = np.random.default_rng(5)
    return [(t + shift, float(rng.uniform(0.3, 1.2)), rng.normal(scale=4.0, size=3))
            for t in COMMANDS_S]


def _python(shift: float, p, v, R) -> PredictedState:
    states = [ActuatorState(shift, 0.0, np.zeros(3), 0.0, np.zeros(3))]
    for t, thrust, rates in _commands(shift):
        states.append(actuator_command(states[-1], t, VEH.lag_rad_s, VEH, thrust, rates))
    return predict(p, v, R, WINDOW_S[0] + shift, WINDOW_S[1] + shift, states, VEH.lag_rad_s,
                   VEH.mass_kg, VEH.gravity_m_s2, MAX_STEP_S)


def _compiled(shift: float, p, v, R) -> PredictedState:
    ring = CommandHistory(8, VEH)
    assert ring._compiled is not None  # the compiled path, not the Python fallback
    ring.append(ActuatorState(shift, 0.0, np.zeros(3), 0.0, np.zeros(3)))
    for t, thrust, rates in _commands(shift):
        ring.command(t, thrust, rates)
    s = ring.predict(p, v, R, WINDOW_S[0] + shift, WINDOW_S[1] + shift)
    return PredictedState(s.t, s.p.copy(), s.v.copy(), s.R.copy(), s.w.copy(), s.thrust)


def _batch(shift: float, p, v, R) -> PredictedState:
    first = ActuatorState(np.array([shift]), np.zeros(1), np.zeros((1, 3)), np.zeros(1),
                          np.zeros((1, 3)))
    history = BatchHistory(first, 8)
    idx = np.array([0])
    newest = first
    for t, thrust, rates in _commands(shift):
        one = actuator_command(ActuatorState(float(newest.t[0]), float(newest.thrust[0]),
                                             newest.rates[0], float(newest.thrust_cmd[0]),
                                             newest.rates_cmd[0]),
                               t, VEH.lag_rad_s, VEH, thrust, rates)
        newest = ActuatorState(np.array([one.t]), np.array([one.thrust]), one.rates[None],
                               np.array([one.thrust_cmd]), one.rates_cmd[None])
        history.append(idx, newest)
    s = predict_batch(p[None], v[None], R[None], np.array([WINDOW_S[0] + shift]),
                      np.array([WINDOW_S[1] + shift]), history, idx, np.array([VEH.lag_rad_s]),
                      np.array([VEH.mass_kg]), np.array([VEH.gravity_m_s2]), MAX_STEP_S)
    return PredictedState(s.t, s.p[0], s.v[0], s.R[0], s.w[0], s.thrust)


@pytest.mark.parametrize("prediction", [_python, _compiled, _batch])
def test_a_window_of_whole_steps_but_for_round_off_is_predicted_as_at_the_clocks_zero(
        prediction) -> None:
    assert (WINDOW_S[1] + 4.0) - (WINDOW_S[0] + 4.0) > 2 * MAX_STEP_S  # round-off, as flown
    rng = np.random.default_rng(1)
    p, v, R = rng.normal(size=3), rng.normal(size=3), random_rotation(rng)
    near, far = prediction(0.0, p, v, R), prediction(4.0, p, v, R)
    for a, b in ((near.p, far.p), (near.v, far.v), (near.R, far.R)):
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12)
