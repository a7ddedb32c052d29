"""The compiled latency compensation is the Python one, to round-off: a
:class:`CommandHistory` (its ring, its in-place commands, its compiled prediction) against
:func:`predict` on a deque of :func:`actuator_command` states, on random command sequences and
windows (before the oldest command, ending on a command, several steps an interval, the ring
wrapped); and the flight's control step, replayed on a lockstep flight, logs the rows the
Python pieces (prediction, actuator model, median of the step delays, schema) give."""

from __future__ import annotations

import math
import statistics
from collections import deque

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hst

from gcs_hybrid.config import Config, load_config
from gcs_hybrid.control.controller import HybridController
from gcs_hybrid.estimation.actuator_model import ActuatorState, actuator_at, actuator_command
from gcs_hybrid.estimation.command_history import CommandHistory
from gcs_hybrid.estimation.compiled_prediction import load_prediction
from gcs_hybrid.estimation.kalman import KalmanState, kf_init
from gcs_hybrid.estimation.prediction import predict
from gcs_hybrid.flight.control_step import ControlStep
from gcs_hybrid.mavlink.setpoints import rate_setpoint
from gcs_hybrid.mocap.pipeline import PoseFrame
from gcs_hybrid.reference.trajectory import reference_from_config
from gcs_hybrid.rotations import quat_from_rotation, quat_to_matrix, random_rotation
from gcs_hybrid.runlog.schema import CONTROL
from gcs_hybrid.sim.lockstep import simulate

CFG = load_config("config/sitl.yaml")
VEH = CFG.vehicle
#: The compiled and the Python prediction agree to this (relative to 1 and to the value): the
#: same operations in C and in NumPy / Python floats.
TOL = 1e-12


def test_the_prediction_is_compiled_here():
    """The properties below compare the compiled path, not the Python one with itself."""
    assert load_prediction() is not None
    assert CommandHistory(4, VEH)._compiled is not None


def _random_state(rng: np.random.Generator, t: float) -> ActuatorState:
    return ActuatorState(t, float(rng.uniform(0, 10)), rng.normal(size=3),
                         float(rng.uniform(0, 10)), rng.normal(size=3))


def _histories(rng: np.random.Generator, size: int, n: int, jumps: bool = False
               ) -> tuple[CommandHistory, deque[ActuatorState], float]:
    """The same ``n`` random commands after a random first state, as a ring of ``size`` and as
    a deque of :func:`actuator_command` states (with ``jumps``: random states appended as they
    are, the modelled response jumping at each); and the newest command's time [s]."""
    first = _random_state(rng, 0.0)
    ring, states = CommandHistory(size, VEH), deque([first], maxlen=size)
    ring.append(first)
    t = 0.0
    for _ in range(n):
        t += float(rng.uniform(1e-3, 0.03))
        if jumps:
            states.append(_random_state(rng, t))
            ring.append(states[-1])
            continue
        thrust, rates = float(rng.uniform(-2.0, 1.5 * VEH.max_thrust_N)), rng.normal(scale=6,
                                                                                     size=3)
        ring.command(t, thrust, rates)
        states.append(actuator_command(states[-1], t, VEH.lag_rad_s, VEH, thrust, rates))
    return ring, states, t


@settings(max_examples=300, deadline=None)
@given(seed=hst.integers(0, 2**32 - 1), size=hst.integers(1, 12), n=hst.integers(0, 30),
       start=hst.sampled_from(["before", "inside", "on", "after"]),
       horizon=hst.sampled_from([0.0, 0.004, 0.023, 0.1]), jumps=hst.booleans())
def test_the_compiled_prediction_is_the_python_one(seed, size, n, start, horizon, jumps):
    rng = np.random.default_rng(seed)
    ring, states, t_last = _histories(rng, size, n, jumps)
    times = [s.t for s in states]
    t_from = {"before": times[0] - 0.01, "inside": float(rng.uniform(times[0], t_last + 1e-3)),
              "on": times[int(rng.integers(len(times)))], "after": t_last + 0.005}[start]
    t_to = times[-1] if start == "inside" and horizon == 0.0 else t_from + horizon
    p, v, R = rng.normal(size=3), rng.normal(size=3), random_rotation(rng)
    assert [s.t for s in ring] == times  # the ring holds the deque's commands, oldest first
    want = predict(p, v, R, t_from, t_to, states, VEH.lag_rad_s, VEH.mass_kg, VEH.gravity_m_s2)
    got = ring.predict(p, v, R, t_from, t_to)
    for name in ("p", "v", "R", "w", "thrust"):
        np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=TOL, atol=TOL,
                                   err_msg=name)


@settings(max_examples=100, deadline=None)
@given(seed=hst.integers(0, 2**32 - 1), size=hst.integers(1, 8), n=hst.integers(0, 20))
def test_the_ring_reads_back_the_commands_as_actuator_command_made_them(seed, size, n):
    ring, states, _ = _histories(np.random.default_rng(seed), size, n)
    assert len(ring) == len(states) == min(size, n + 1)
    for got, want in zip(ring, states, strict=True):
        for name in ("t", "thrust", "rates", "thrust_cmd", "rates_cmd"):
            np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=TOL,
                                       atol=TOL, err_msg=name)
    assert ring.thrust_cmd == states[-1].thrust_cmd
    assert ring.thrust == pytest.approx(actuator_at(states[-1], states[-1].t,
                                                    VEH.lag_rad_s).thrust, rel=TOL, abs=TOL)
    assert ring[-1].t == ring[len(ring) - 1].t and ring[0].t == states[0].t
    with pytest.raises(IndexError):
        ring[len(ring)]


def test_where_nothing_compiles_the_history_predicts_with_the_python_predict():
    """A history without its compiled prediction (no C compiler) reads itself to predict()."""
    rng = np.random.default_rng(3)
    ring, states, t_last = _histories(rng, 5, 9)
    ring._compiled = None
    p, v, R = rng.normal(size=3), rng.normal(size=3), random_rotation(rng)
    want = predict(p, v, R, t_last - 0.05, t_last + 0.01, states, VEH.lag_rad_s, VEH.mass_kg,
                   VEH.gravity_m_s2)
    got = ring.predict(p, v, R, t_last - 0.05, t_last + 0.01)
    for name in ("p", "v", "R", "w", "thrust"):
        np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=TOL, atol=TOL,
                                   err_msg=name)


def test_an_empty_history_predicts_nothing():
    with pytest.raises(ValueError, match="empty history"):
        CommandHistory(4, VEH).predict(np.zeros(3), np.zeros(3), np.eye(3), 0.0, 0.01)


class _PythonStep:
    """The control step written from the Python pieces, as the flight had it: a deque of
    :func:`actuator_command` states, :func:`predict`, the median of the recent step delays by
    :func:`statistics.median`, the row by :meth:`Schema.row` from the controller's state."""

    def __init__(self, cfg: Config, start: float) -> None:
        self.ctrl = HybridController(cfg)
        self.history = deque([ActuatorState(start, 0.0, np.zeros(3), 0.0, np.zeros(3))],
                             maxlen=64)
        self.delays: deque[float] = deque(maxlen=50)

    def step(self, now: float, sent: float, frame: PoseFrame, kf: KalmanState,
             ref) -> np.ndarray:
        lam = VEH.lag_rad_s
        cap = 0.4 / CFG.controller.rate_hz
        t_act = now + min(statistics.median(self.delays) if self.delays else 0.0, cap)
        pred = predict(kf.position, kf.velocity, frame.rotation, frame.t_capture, t_act,
                       self.history, lam, VEH.mass_kg, VEH.gravity_m_s2)
        cmd = self.ctrl.update(t_act, pred.p, pred.v, pred.R, pred.w, ref(t_act))
        sp = rate_setpoint(VEH, cmd.thrust, cmd.body_rates)
        self.delays.append(sent - now)
        self.history.append(actuator_command(self.history[-1], sent, lam, VEH, cmd.thrust,
                                             cmd.body_rates))
        st = self.ctrl.state
        return CONTROL.row(
            t=now, p=frame.position, v=kf.velocity, q=quat_from_rotation(frame.rotation),
            pd=ref(frame.t_capture).p, h=st.h, eta1=st.eta1, thrust_cmd_N=cmd.thrust,
            w_cmd=sp.body_rates, est_p=pred.p, est_v=pred.v, w=pred.w,
            thrust_N=actuator_at(self.history[-1], sent, lam).thrust, z=st.z, b1=st.b1,
            b2=st.b2, lyapunov=st.lyapunov, t_capture_s=frame.t_capture,
            t_receive_s=frame.t_receive, t_send_s=sent)


@pytest.mark.parametrize("level", ["kinematic", "full"])
def test_the_control_step_logs_the_rows_of_the_python_pieces(level):
    """A lockstep flight's poses replayed through the flight's step and the Python one, the
    setpoint leaving 0.4 to 1.4 ms after each step's start: the same rows, step for step."""
    cfg = CFG.replace({"controller.level": level, "sim.duration_s": 3.0,
                       "controller.compensate_latency": True})
    res = simulate(cfg)
    ref = reference_from_config(cfg)
    t, t_capture, t_receive = (res.column(c) for c in ("t", "t_capture_s", "t_receive_s"))
    p, v, q = res.quantity("p"), res.quantity("v"), res.quantity("q")
    cov = kf_init(0.0, np.zeros(3), cfg.estimator).cov
    rng = np.random.default_rng(7)
    sent = [0.0]
    step = ControlStep(cfg, lambda thrust, rates: rate_setpoint(VEH, thrust, rates),
                       lambda: sent[0])
    start = float(t[0]) - 1.0 / cfg.controller.rate_hz
    step.hold(start)
    python = _PythonStep(cfg, start)
    for i in range(len(t)):
        frame = PoseFrame(float(t_capture[i]), float(t_receive[i]), p[i], quat_to_matrix(q[i]),
                          q[i])
        kf = KalmanState(float(t_capture[i]), np.stack((p[i], v[i], np.zeros(3))), cov)
        sent[0] = float(t[i]) + float(rng.uniform(4e-4, 1.4e-3))
        got = step.step(0.0, float(t[i]), frame, kf, frame, None, None, ref).row
        want = python.step(float(t[i]), sent[0], frame, kf, ref)
        assert not math.isnan(got[CONTROL.index("eta1")])
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12, err_msg=f"step {i}")
    assert step.ctrl.state.jumps == python.ctrl.state.jumps
