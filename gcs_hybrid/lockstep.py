"""Lockstep simulation: the controller against the simulated vehicle with emulated mocap.

Event-driven on simulated time (no clock): the plant (``sitl_plant``) is advanced to each mocap
capture and each control tick; frames reach the ground-station side ``latency_s`` after capture;
the controller runs at ``controller.rate_hz`` on the newest frame (Kalman-filtered position and
velocity, optionally predicted forward to the control time) and its command is held until the
next tick (zero-order hold).
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from sitl_plant.dynamics import PlantState, RateCommand, TorqueCommand, make_plant
from sitl_plant.mocap import MocapEmulator, MocapFrame

from .actuator_model import ActuatorState, actuator_at, actuator_command
from .config import Config
from .controller import HybridController
from .estimation import KalmanState, kf_init, kf_update
from .feasibility import require_feasible
from .prediction import actuator_state_at, predict
from .trajectory import Reference, reference_from_config

#: control.csv columns: true state (p, v, q), reference, controller state, command, then the
#: controller's view (est_*), true body rate and thrust, and the estimates.
COLUMNS = (
    "t", "p_x", "p_y", "p_z", "v_x", "v_y", "v_z", "q_w", "q_x", "q_y", "q_z",
    "pd_x", "pd_y", "pd_z", "h", "eta1", "thrust_cmd_N", "w_cmd_x", "w_cmd_y", "w_cmd_z",
    "est_p_x", "est_p_y", "est_p_z", "est_v_x", "est_v_y", "est_v_z",
    "w_x", "w_y", "w_z", "thrust_N", "z_x", "z_y", "z_z", "b1_x", "b1_y", "b1_z",
    "b2_x", "b2_y", "b2_z", "lyapunov", "t_capture_s", "t_receive_s", "t_send_s",
)
_COL = {name: i for i, name in enumerate(COLUMNS)}
_HISTORY = 16  #: commands kept for prediction (>= latency x control rate + 2)


@dataclass
class SimResult:
    """One lockstep run: the control-step table (columns :data:`COLUMNS`), the events (phases,
    jumps of h) as for events.jsonl, the mocap counts, and the wall-clock time it took."""

    config: Config
    table: np.ndarray
    events: list[dict]
    jumps: int
    mocap_captured: int
    mocap_dropped: int
    wall_s: float

    def column(self, name: str) -> np.ndarray:
        return self.table[:, _COL[name]]


def _tick_times(rate_hz: float, duration: float) -> np.ndarray:
    return np.arange(int(np.floor(duration * rate_hz + 1e-9)) + 1) / rate_hz


def simulate(cfg: Config, ref: Reference | None = None) -> SimResult:
    """Run the configured scenario for ``sim.duration_s`` seconds of simulated time."""
    wall0 = time.perf_counter()
    plant = make_plant(cfg.vehicle, cfg.plant)
    x0 = plant.state
    ref = ref or reference_from_config(cfg, start_position=x0.p)
    require_feasible(cfg, ref)
    ctrl = HybridController(cfg)
    mocap = MocapEmulator(cfg.mocap)
    lam, mass = cfg.vehicle.lag_rad_s, cfg.vehicle.mass_kg
    grav = cfg.vehicle.gravity_m_s2
    truth = cfg.sim.state_source == "truth"
    torque_plant = cfg.plant.model == "torque"

    hold = ActuatorState(0.0, x0.thrust_N, x0.w.copy(), x0.thrust_N, x0.w.copy())
    history: deque[ActuatorState] = deque([hold], maxlen=_HISTORY)
    command: RateCommand | TorqueCommand = (
        TorqueCommand(x0.thrust_N, np.zeros(3)) if torque_plant
        else RateCommand(x0.thrust_N, x0.w.copy()))
    ticks = _tick_times(cfg.controller.rate_hz, cfg.sim.duration_s)
    captures = mocap.capture_times(0.0, cfg.sim.duration_s + 1e-9)
    schedule = sorted([(t, 0) for t in captures] + [(t, 1) for t in ticks])
    pending: deque[MocapFrame] = deque()
    events: list[dict] = [{"t": 0.0, "event": "phase", "phase": "flight"}]
    kf: KalmanState | None = None
    frame: MocapFrame | None = None
    table = np.full((len(ticks), len(COLUMNS)), np.nan)
    row = 0
    for t, kind in schedule:
        state = plant.advance(t, command) if t > plant.state.t else plant.state
        if kind == 0:
            f = mocap.capture(t, state.p, state.R)
            if f is not None:
                pending.append(f)
            continue
        while pending and pending[0].t_available <= t + 1e-12:
            frame = pending.popleft()
            kf = (kf_init(frame.t_capture, frame.position, cfg.estimator) if kf is None
                  else kf_update(kf, frame.t_capture, frame.position, cfg.estimator))
        view = _controller_view(cfg, state, frame, kf, history, t, truth, lam, mass, grav)
        if view is None:
            continue  # no measurement yet: the vehicle holds its initial command
        p, v, R, w = view
        cmd = ctrl.update(t, p, v, R, w, ref(t))
        history.append(actuator_command(history[-1], t, lam, cfg.vehicle, cmd.thrust,
                                        cmd.body_rates))
        command = (TorqueCommand(cmd.thrust, cmd.torque) if torque_plant
                   else RateCommand(cmd.thrust, cmd.body_rates))
        _log(table[row], t, state, ref(t).p, ctrl, cmd, p, v, frame, truth)
        if ctrl.last.jumped:
            events.append({"t": t, "event": "jump", "h": ctrl.state.h,
                           "eta1": ctrl.state.eta1})
        row += 1
    stats = mocap.stats
    events.append({"t": float(ticks[-1]), "event": "phase", "phase": "end"})
    return SimResult(cfg, table[:row], events, ctrl.state.jumps, stats.captured, stats.dropped,
                     time.perf_counter() - wall0)


def _controller_view(cfg: Config, state: PlantState, frame: MocapFrame | None,
                     kf: KalmanState | None, history: deque[ActuatorState], t: float,
                     truth: bool, lam: float, mass: float,
                     grav: float) -> tuple[np.ndarray, ...] | None:
    """(p, v, R, w) as the controller sees them at time t, or None before the first frame."""
    if truth:
        return state.p, state.v, state.R, state.w
    if frame is None or kf is None:
        return None
    if cfg.controller.rate_source == "telemetry":
        w_now = state.w
    else:
        w_now = actuator_at(history[-1], t, lam).rates
    if not cfg.controller.compensate_latency:
        return kf.position, kf.velocity, frame.rotation, w_now
    pred = predict(kf.position, kf.velocity, frame.rotation, frame.t_capture, t, history, lam,
                   mass, grav)
    if cfg.controller.rate_source == "telemetry":
        return pred.p, pred.v, pred.R, w_now
    return pred.p, pred.v, pred.R, actuator_state_at(history, t, lam).rates


def _log(out: np.ndarray, t: float, s: PlantState, pd: np.ndarray, ctrl: HybridController,
         cmd, p: np.ndarray, v: np.ndarray, frame: MocapFrame | None, truth: bool) -> None:
    st = ctrl.state
    out[0] = t
    out[1:4], out[4:7], out[7:11] = s.p, s.v, s.q
    out[11:14] = pd
    out[14], out[15] = st.h, st.eta1
    out[16], out[17:20] = cmd.thrust, cmd.body_rates
    out[20:23], out[23:26] = p, v
    out[26:29], out[29] = s.w, s.thrust_N
    out[30:33], out[33:36], out[36:39] = st.z, st.b1, st.b2
    out[39] = np.nan if st.lyapunov is None else st.lyapunov
    if frame is not None and not truth:
        out[40], out[41] = frame.t_capture, frame.t_available
    out[42] = t
