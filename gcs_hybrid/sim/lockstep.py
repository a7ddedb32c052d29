"""Lockstep simulation: the controller against the simulated vehicle with emulated mocap.

Event-driven on simulated time (no clock): the plant (``sitl_plant``) is advanced to each mocap
capture and each control tick; frames reach the ground-station side ``latency_s`` after capture;
the controller runs at ``controller.rate_hz`` on the newest frame (Kalman-filtered position and
velocity, optionally predicted forward to the control time) and its command is held until the
next tick (zero-order hold). With ``sim.rest_s`` the vehicle first rests at its initial pose for
that long, as a flight's waits on the floor for its takeoff: its frames are captured and fused
from t = -rest_s, and the controller's first step is at t = 0 on the newest one received.

:func:`simulate` flies one scenario; :func:`simulate_batch` flies many as one batch, every step
above done on numpy arrays over the flights (:mod:`gcs_hybrid.sim.batch_dynamics`,
:class:`gcs_hybrid.sim.mocap.MocapBatch`, the batch forms of :mod:`.estimation` and
:mod:`.prediction`, :func:`.factory.make_batch_controller`: the hybrid law or a baseline),
each flight on its own schedule: flight i is ``simulate(cfgs[i])``, to round-off.
"""

from __future__ import annotations

import multiprocessing
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from gcs_hybrid.clock.wall import Stopwatch
from gcs_hybrid.config import Config
from gcs_hybrid.control.factory import make_batch_controller, make_controller
from gcs_hybrid.estimation.actuator_model import (
    ActuatorState,
    actuator_at,
    actuator_command,
    clip_to_limits,
    switch_command,
)
from gcs_hybrid.estimation.batch_prediction import BatchPredictor
from gcs_hybrid.estimation.compiled_kalman import BatchFilters
from gcs_hybrid.estimation.kalman import EstimatorArrays, KalmanState, kf_init, kf_update
from gcs_hybrid.estimation.prediction import BatchHistory
from gcs_hybrid.estimation.view import View, controller_view
from gcs_hybrid.reference.feasibility import require_feasible
from gcs_hybrid.reference.trajectory import Reference, ReferenceSample, reference_from_config
from gcs_hybrid.rotations import quat_to_matrix
from gcs_hybrid.runlog.schema import CONTROL, Schema
from gcs_hybrid.runlog.summary import converged_now, table_summary
from gcs_hybrid.sim.batch_dynamics import BatchPlantState, make_batch_plant
from gcs_hybrid.sim.dynamics import PlantState, RateCommand, TorqueCommand, make_plant
from gcs_hybrid.sim.mocap import MocapBatch, MocapEmulator, MocapFrame, capture_count
from gcs_hybrid.sim.rows import rows as row_index

_HISTORY = 16  #: commands kept for prediction (>= latency x control rate + 2)

#: What the configs of one :func:`simulate_batch` must share (dotted config keys).
BATCH_KEYS = ("controller.kind", "controller.level", "trajectory.kind", "plant.model",
              "plant.physics_rate_hz")

@dataclass
class SimResult:
    """One lockstep run: the control-step table (schema :data:`.CONTROL`), the events (phases,
    jumps of h) as for events.jsonl, the mocap counts, and the wall-clock time it took."""

    config: Config
    table: np.ndarray
    events: list[dict]
    jumps: int
    mocap_captured: int
    mocap_dropped: int
    wall_s: float

    def column(self, name: str) -> np.ndarray:
        return CONTROL.column(self.table, name)

    def quantity(self, name: str) -> np.ndarray:
        return CONTROL.quantity(self.table, name)


def _tick_times(rate_hz: float, duration: float) -> np.ndarray:
    return np.arange(int(np.floor(duration * rate_hz + 1e-9)) + 1) / rate_hz


def simulate(cfg: Config, ref: Reference | None = None) -> SimResult:
    """Run the configured scenario for ``sim.duration_s`` seconds of simulated time, after
    ``sim.rest_s`` at rest (its frames fused, no control step)."""
    watch = Stopwatch()
    plant = make_plant(cfg.vehicle, cfg.plant)
    x0 = plant.state
    ref = ref or reference_from_config(cfg, start_position=x0.p)
    require_feasible(cfg, ref)
    ctrl = make_controller(cfg)
    mocap = MocapEmulator(cfg.mocap)
    lam = cfg.vehicle.lag_rad_s
    truth = cfg.sim.state_source == "truth"
    torque_plant = cfg.plant.model == "torque"

    hold = ActuatorState(0.0, x0.thrust_N, x0.w.copy(), x0.thrust_N, x0.w.copy())
    history: deque[ActuatorState] = deque([hold], maxlen=_HISTORY)
    command: RateCommand | TorqueCommand = (
        TorqueCommand(x0.thrust_N, np.zeros(3)) if torque_plant
        else RateCommand(x0.thrust_N, x0.w.copy()))
    ticks = _tick_times(cfg.controller.rate_hz, cfg.sim.duration_s)
    captures = mocap.capture_times(-cfg.sim.rest_s, cfg.sim.duration_s + 1e-9)
    schedule = sorted([(t, 0) for t in captures] + [(t, 1) for t in ticks])
    pending: deque[MocapFrame] = deque()
    events: list[dict] = [{"t": 0.0, "event": "phase", "phase": "flight"}]
    kf: KalmanState | None = None
    frame: MocapFrame | None = None
    table = np.full((len(ticks), CONTROL.width), np.nan)
    row = 0
    for t, kind in schedule:  # before t = 0 (the rest) the plant stays in its initial state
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
        view = _controller_view(cfg, state, frame, kf, history, t, truth)
        if view is None:
            continue  # no measurement yet: the vehicle holds its initial command
        p, v, R, w = view
        cmd = ctrl.update(t, p, v, R, w, ref(t))
        history.append(actuator_command(history[-1], t, lam, cfg.vehicle, cmd.thrust,
                                        cmd.body_rates))
        command = (TorqueCommand(cmd.thrust, cmd.torque) if torque_plant
                   else RateCommand(cmd.thrust, cmd.body_rates))
        st = ctrl.state
        _log(table[row], t, (state.p, state.v, state.q, state.w, state.thrust_N), ref(t).p,
             (st.h, st.eta1, st.z, st.b1, st.b2, np.nan if st.lyapunov is None else st.lyapunov),
             (cmd.thrust, cmd.body_rates), (p, v),
             (frame.t_capture, frame.t_available) if frame is not None and not truth
             else (np.nan, np.nan))
        if ctrl.last.jumped:
            events.append({"t": t, "event": "jump", "h": ctrl.state.h,
                           "eta1": ctrl.state.eta1})
        row += 1
    stats = mocap.stats
    events.append({"t": float(ticks[-1]), "event": "phase", "phase": "end"})
    return SimResult(cfg, table[:row], events, ctrl.state.jumps, stats.captured, stats.dropped,
                     watch.elapsed())


def _controller_view(cfg: Config, state: PlantState, frame: MocapFrame | None,
                     kf: KalmanState | None, history: deque[ActuatorState], t: float,
                     truth: bool) -> View | None:
    """(p, v, R, w) as the controller sees them at time t (the true state, or
    :func:`controller_view` of the filter with the true rate as telemetry), or None before the
    first frame."""
    if truth:
        return View(state.p, state.v, state.R, state.w)
    if frame is None or kf is None:
        return None
    return controller_view(cfg, kf, frame.rotation, frame.t_capture, t, history, state.w)


def _log(out: np.ndarray, t: float | np.ndarray, truth: tuple, pd: np.ndarray, ctrl: tuple,
         cmd: tuple, view: tuple, times: tuple) -> None:
    """Write control-table rows (:data:`.CONTROL`): one (``out`` (width,)) or M at once (``out``
    (M, width), every value with a leading axis of M). ``truth`` = the true (p, v, q, w,
    thrust); ``ctrl`` = the controller's (h, eta1, z, b1, b2, lyapunov); ``cmd`` = (thrust,
    body rates); ``view`` = the controller's (p, v); ``times`` = (t_capture, t_receive) of the
    frame it used (NaN without one). The command is sent at once: ``t_send_s`` is ``t``."""
    p, v, q, w, thrust = truth
    h, eta1, z, b1, b2, lyapunov = ctrl
    CONTROL.fill(out, t=t, p=p, v=v, q=q, pd=pd, h=h, eta1=eta1, thrust_cmd_N=cmd[0],
                 w_cmd=cmd[1], est_p=view[0], est_v=view[1], w=w, thrust_N=thrust, z=z, b1=b1,
                 b2=b2, lyapunov=lyapunov, t_capture_s=times[0], t_receive_s=times[1],
                 t_send_s=t)


#: What :func:`table_summary` reads: the quantities :func:`simulate_batch` keeps without tables.
_SUMMARY = CONTROL.select("t", "p", "q", "pd", "eta1", "thrust_cmd_N")


def sim_summary(cfg: Config, schema: Schema, table: np.ndarray, jumps: int,
                mocap_captured: int, mocap_dropped: int, wall_s: float) -> dict[str, object]:
    """summary.json of a lockstep run: :func:`table_summary` of its control table (``schema``:
    :data:`.CONTROL`, or any part of it with the quantities of :data:`_SUMMARY`), the level and
    h0, the mocap counts, the wall-clock time [s] and the real-time factor."""
    summary = table_summary(schema, table, jumps)
    summary.update({
        "level": cfg.controller.level, "h0": cfg.controller.h0,
        "mocap_frames": int(mocap_captured), "mocap_dropped": int(mocap_dropped),
        "wall_s": wall_s, "realtime_factor": cfg.sim.duration_s / wall_s,
    })
    return summary


@dataclass
class BatchFlight:
    """One flight of :func:`simulate_batch`: its ``summary`` (the keys of ``gcs-hybrid sim``'s
    summary.json) and, when asked for, its control ``table`` (schema :data:`.CONTROL`)."""

    summary: dict[str, object]
    table: np.ndarray | None


def _common(cfgs: Sequence[Config], name: str) -> None:
    """Raise a one-line ValueError unless every config has the same value of ``name``."""
    section, key = name.split(".")
    values = {getattr(getattr(c, section), key) for c in cfgs}
    if len(values) != 1:
        raise ValueError(f"{name}: the flights of one batch need the same value, got "
                         f"{sorted(values, key=repr)}")


class _Pending:
    """Each flight's frames captured and not yet received (a ring of ``size`` per flight, in
    capture order): capture and receive times [s], position [m, NED], rotation body -> NED."""

    def __init__(self, n: int, size: int) -> None:
        self.size = size
        self.t_capture = np.zeros((n, size))
        self.t_available = np.zeros((n, size))
        self.position = np.zeros((n, size, 3))
        self.rotation = np.zeros((n, size, 3, 3))
        self.head = np.zeros(n, dtype=np.int64)
        self.tail = np.zeros(n, dtype=np.int64)

    def push(self, idx: np.ndarray, t: float, t_available: np.ndarray, position: np.ndarray,
             rotation: np.ndarray) -> None:
        slot = self.tail[idx] % self.size
        where: tuple = (idx, slot)
        if len(idx) and isinstance(row_index(idx, len(self.tail)), slice) and bool(
                np.all(slot == slot[0])):  # every flight, one slot: a column of the rings
            where = (slice(None), int(slot[0]))
        self.t_capture[where], self.t_available[where] = t, t_available
        self.position[where], self.rotation[where] = position, rotation
        self.tail[idx] += 1
        if np.any(self.tail[idx] - self.head[idx] > self.size):
            raise RuntimeError("simulate_batch: more frames in flight than the ring holds")

    def due(self, idx: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(flights of ``idx`` whose oldest pending frame is received by ``t``, its flat slots:
        flight * size + slot, the rows of :meth:`take`)."""
        head = self.head[idx]
        waiting = head < self.tail[idx]
        if not waiting.all():
            idx, head = idx[waiting], head[waiting]
        flat = idx * self.size + head % self.size
        ready = self.t_available.take(flat) <= t + 1e-12
        return (idx, flat) if ready.all() else (idx[ready], flat[ready])

    def take(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The frames in the flat slots ``flat`` (of :meth:`due`): capture and receive times
        [s], positions [m, NED], rotations."""
        return (self.t_capture.take(flat), self.t_available.take(flat),
                self.position.reshape(-1, 3).take(flat, axis=0),
                self.rotation.reshape(-1, 3, 3).take(flat, axis=0))


def _reference_groups(cfgs: Sequence[Config],
                      x0: np.ndarray) -> tuple[list[Reference], np.ndarray]:
    """One reference per distinct trajectory (and start position, when a takeoff blend uses
    it), and each flight's index into them."""
    keys: dict[tuple, int] = {}
    refs: list[Reference] = []
    group = np.empty(len(cfgs), dtype=np.int64)
    for i, cfg in enumerate(cfgs):
        tc = cfg.trajectory
        key = (tc, tuple(x0[i].tolist()) if tc.takeoff_s > 0 else None)
        if key not in keys:
            keys[key] = len(refs)
            refs.append(reference_from_config(cfg, start_position=x0[i]))
        group[i] = keys[key]
    return refs, group


def simulate_batch(cfgs: Sequence[Config], *, tables: bool = False, workers: int = 1,
                   stop_converged_s: float | None = None) -> list[BatchFlight]:
    """Fly the configured scenarios as one batch: flight i is ``simulate(cfgs[i])``, to
    round-off (same schedule, plant, mocap noise, Kalman filter, prediction, controller and
    zero-order hold), the numpy work done on arrays over the flights.

    The configs share ``controller.kind``, ``controller.level``, ``trajectory.kind``,
    ``plant.model`` and ``plant.physics_rate_hz`` (a ValueError names the first that differs);
    every other value may differ, durations and rates included. Returns one
    :class:`BatchFlight` per config, in order: the summary (``wall_s`` is the batch's
    wall-clock time divided by the number of flights) and, with ``tables``, the control table.
    ``workers`` > 1 splits the batch into that many consecutive parts flown in as many forked
    processes (one per core), each a batch.
    ``stop_converged_s``: a flight ends once it has stayed within the convergence bounds
    (:func:`gcs_hybrid.runlog.summary.converged_now`, true state) for that long, for convergence
    studies (its summary then covers the flight until then).
    """
    watch = Stopwatch()
    if not cfgs:
        raise ValueError("cfgs: expected at least one config")
    for name in BATCH_KEYS:
        _common(cfgs, name)
    if workers < 1:
        raise ValueError(f"workers: expected a number of processes >= 1, got {workers!r}")
    parts = [p.tolist() for p in np.array_split(np.arange(len(cfgs)), min(workers, len(cfgs)))]
    if len(parts) == 1:
        flights = _fly_batch(list(cfgs), tables, stop_converged_s)
    else:
        with multiprocessing.get_context("fork").Pool(len(parts)) as pool:
            done = pool.starmap(_fly_batch, [([cfgs[i] for i in p], tables, stop_converged_s)
                                             for p in parts])
        flights = [f for part in done for f in part]
    wall = (watch.elapsed()) / len(cfgs)
    for cfg, flight in zip(cfgs, flights, strict=True):
        flight.summary.update({"wall_s": wall, "realtime_factor": cfg.sim.duration_s / wall})
    return flights


def _fly_batch(cfgs: list[Config], tables: bool,
               stop_converged_s: float | None) -> list[BatchFlight]:
    """:func:`simulate_batch` of one batch in this process (summaries without the wall time)."""
    n = len(cfgs)
    plant = make_batch_plant([c.vehicle for c in cfgs], [c.plant for c in cfgs])
    st = plant.state
    refs, group = _reference_groups(cfgs, st.p)
    feasible: set[tuple] = set()
    for i, cfg in enumerate(cfgs):  # once per reference and config (mocap, estimator aside)
        key = (int(group[i]), replace(cfg, mocap=cfgs[0].mocap, estimator=cfgs[0].estimator))
        if key not in feasible:
            require_feasible(cfg, refs[group[i]])
            feasible.add(key)
    ctrl = make_batch_controller(cfgs)
    mocap = MocapBatch([c.mocap for c in cfgs])
    filters = BatchFilters(EstimatorArrays.stack([c.estimator for c in cfgs]))
    lam = np.array([c.vehicle.lag_rad_s for c in cfgs])
    mass = np.array([c.vehicle.mass_kg for c in cfgs])
    grav = np.array([c.vehicle.gravity_m_s2 for c in cfgs])
    max_thrust = np.array([c.vehicle.max_thrust_N for c in cfgs])
    max_rate = np.array([c.vehicle.max_rate_rad_s for c in cfgs])
    latency = np.array([c.mocap.latency_s for c in cfgs])
    truth = np.array([c.sim.state_source == "truth" for c in cfgs])
    telemetry = np.array([c.controller.rate_source == "telemetry" for c in cfgs])
    compensate = np.array([c.controller.compensate_latency for c in cfgs])
    torque_plant = cfgs[0].plant.model == "torque"

    history = BatchHistory(ActuatorState(st.t.copy(), st.thrust_N.copy(), st.w.copy(),
                                         st.thrust_N.copy(), st.w.copy()), _HISTORY)
    predictor = BatchPredictor(history, lam, mass, grav)
    command_thrust = st.thrust_N.copy()
    command_vec = np.zeros((n, 3)) if torque_plant else st.w.copy()
    # Each flight's schedule: captures k / mocap.rate_hz, k from the first at or after
    # -sim.rest_s (k <= 0) to k < n_captures, and control ticks k / controller.rate_hz,
    # 0 <= k < n_ticks, as simulate computes them.
    mocap_rate = np.array([c.mocap.rate_hz for c in cfgs])
    tick_rate = np.array([c.controller.rate_hz for c in cfgs])
    grid = np.array([capture_count(c.mocap.rate_hz, -c.sim.rest_s, c.sim.duration_s + 1e-9)
                     for c in cfgs], dtype=np.int64)
    k_capture, n_captures = grid[:, 0].copy(), grid[:, 1]
    n_ticks = np.array([len(_tick_times(c.controller.rate_hz, c.sim.duration_s)) for c in cfgs])
    k_tick = np.zeros(n, dtype=np.int64)
    next_capture = np.where(k_capture < n_captures, k_capture / mocap_rate, np.inf)
    next_tick = np.zeros(n)
    ring = int(np.max(np.ceil((latency + 2.0 / tick_rate) * mocap_rate))) + 4
    pending = _Pending(n, ring)
    kf = filters.state
    kf_ready = np.zeros(n, dtype=bool)
    frame_rotation = np.zeros((n, 3, 3))
    frame_times = np.full((n, 2), np.nan)  # capture, receive
    # The controller's inputs (rows of the flights it updates) and the references.
    view_p, view_v, view_w = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
    view_R = np.tile(np.eye(3), (n, 1, 1))
    ref = ReferenceSample(np.zeros(n), *(np.zeros((n, 3)) for _ in range(5)),
                          np.tile(np.eye(3), (n, 1, 1)), np.zeros((n, 3)), np.zeros((n, 3)))
    kept = CONTROL if tables else _SUMMARY
    rows = np.zeros(n, dtype=np.int64)
    # Each tick's rows, with their flights: memory in proportion to the rows flown.
    logged: list[tuple[np.ndarray, np.ndarray]] = []
    converged_since = np.full(n, np.nan)

    while True:
        t = float(min(next_capture.min(), next_tick.min()))
        if t == np.inf:
            break
        capturing, ticking = next_capture == t, next_tick == t
        behind = np.flatnonzero((capturing | ticking) & (st.t < t))
        if len(behind):
            plant.advance(behind, t, command_thrust[behind], command_vec.take(behind, axis=0))
        idx = np.flatnonzero(capturing)
        if len(idx):
            delivered, position, rotation = mocap.capture_quaternion(
                idx, np.full(len(idx), t), st.p.take(idx, axis=0), st.q.take(idx, axis=0))
            keep_frame = delivered & ~truth[idx]
            got = idx
            if not keep_frame.all():
                got, position, rotation = idx[keep_frame], position[keep_frame], rotation[
                    keep_frame]
            pending.push(got, t, t + latency[got], position, rotation)
            if t < 0.0:  # at rest, no tick to take them: fused as they come, in the same order
                _receive(pending, got, t, filters, kf_ready, frame_rotation, frame_times)
            k_capture[idx] += 1
            next_capture[idx] = np.where(k_capture[idx] < n_captures[idx],
                                         k_capture[idx] / mocap_rate[idx], np.inf)
        idx = np.flatnonzero(ticking)
        if not len(idx):
            continue
        k_tick[idx] += 1
        next_tick[idx] = np.where(k_tick[idx] < n_ticks[idx], k_tick[idx] / tick_rate[idx],
                                  np.inf)
        _receive(pending, idx, t, filters, kf_ready, frame_rotation, frame_times)
        active = idx[truth[idx] | kf_ready[idx]]  # no measurement yet: hold the initial command
        if not len(active):
            continue
        _controller_views(active, t, st, kf, frame_rotation, frame_times, predictor, truth,
                          telemetry, compensate, lam, (view_p, view_v, view_R, view_w))
        _references(refs, group, active, t, ref)
        mask = np.zeros(n, dtype=bool)
        mask[active] = True
        cmd = ctrl.update(np.full(n, t), view_p, view_v, view_R, view_w, ref, mask)
        thrust, rates = cmd.thrust[active], cmd.body_rates.take(active, axis=0)
        history.append(active, switch_command(
            history.newest(active), t, lam[active],
            *clip_to_limits(thrust, rates, max_thrust[active],
                            max_rate.take(active, axis=0))))
        out = row_index(active, n)
        command_thrust[active] = thrust
        command_vec[out] = cmd.torque.take(active, axis=0) if torque_plant else rates
        logged.append((active, _block(kept, active, t, st, ref, ctrl, (thrust, rates),
                                      (view_p, view_v), frame_times, truth)))
        rows[active] += 1
        if stop_converged_s is not None:
            ok = converged_now(np.linalg.norm(st.p[active] - ref.p[active], axis=1),
                               ctrl.eta1[active])
            since = np.where(ok, np.fmin(converged_since[active], t), np.nan)
            converged_since[active] = since
            done = active[ok & (t - since >= stop_converged_s)]
            next_tick[done] = next_capture[done] = np.inf
    dropped = mocap.dropped_random + mocap.dropped_scheduled
    per_flight = _tables(logged, rows, kept.width)
    return [BatchFlight(sim_summary(cfgs[i], kept, per_flight[i], int(ctrl.jumps[i]),
                                    int(mocap.captured[i]), int(dropped[i]), np.nan),
                        per_flight[i] if tables else None) for i in range(n)]


def _block(kept: Schema, active: np.ndarray, t: float, st: BatchPlantState,
           ref: ReferenceSample, ctrl: Any, cmd: tuple[np.ndarray, np.ndarray],
           view: tuple[np.ndarray, np.ndarray], frame_times: np.ndarray,
           truth: np.ndarray) -> np.ndarray:
    """The rows (schema ``kept``: :data:`.CONTROL` or :data:`_SUMMARY`) of one tick of flights
    ``active``: their true states, references, controller states (``ctrl``: the batch
    controller), ``cmd`` (thrust, body rates of the flights) and ``view`` (the controller's p,
    v of all flights), as :func:`_log` writes them."""
    def take(a: np.ndarray) -> np.ndarray:
        return a.take(active, axis=0)

    if kept is _SUMMARY:  # its quantities only, as _log writes them
        block = np.empty((len(active), kept.width))
        kept.fill(block, t=t, p=take(st.p), q=take(st.q), pd=take(ref.p),
                  eta1=ctrl.eta1[active], thrust_cmd_N=cmd[0])
        return block
    block = np.empty((len(active), CONTROL.width))
    times = np.where(truth[active, None], np.nan, take(frame_times))
    _log(block, t, (take(st.p), take(st.v), take(st.q), take(st.w), st.thrust_N[active]),
         take(ref.p), (ctrl.h[active], ctrl.eta1[active], take(ctrl.z), take(ctrl.b1),
                       take(ctrl.b2), ctrl.lyapunov[active]), cmd,
         (take(view[0]), take(view[1])), (times[:, 0], times[:, 1]))
    return block


def _tables(logged: list[tuple[np.ndarray, np.ndarray]], rows: np.ndarray,
            width: int) -> list[np.ndarray]:
    """Each flight's table, in time order, from the ticks' ``(flights, rows)`` blocks (taken
    from ``logged``, which is left empty)."""
    if not logged:
        return [np.empty((0, width)) for _ in rows]
    if all(len(f) == len(rows) for f, _ in logged):  # every flight at every tick, in order
        data = np.stack([b for _, b in logged])
        logged.clear()
        return [data[:, i] for i in range(len(rows))]
    order = np.argsort(np.concatenate([f for f, _ in logged]), kind="stable")
    data = np.concatenate([b for _, b in logged])
    logged.clear()
    return np.split(data[order], np.cumsum(rows)[:-1])


def _receive(pending: _Pending, idx: np.ndarray, t: float, filters: BatchFilters,
             kf_ready: np.ndarray, frame_rotation: np.ndarray, frame_times: np.ndarray) -> None:
    """Fuse, in capture order, every pending frame of flights ``idx`` received by ``t`` [s]
    into ``filters`` (the first one of a flight starts its filter); the newest one's rotation
    and times become the flight's frame."""
    while True:
        due, flat = pending.due(idx, t)
        if not len(due):
            return
        t_c, t_available, position, rotation = pending.take(flat)
        fresh = ~kf_ready[due]
        if fresh.any():
            filters.start(due[fresh], t_c[fresh], position[fresh])
            seen = ~fresh
            filters.update(due[seen], t_c[seen], position[seen])
        else:
            filters.update(due, t_c, position)
        kf_ready[due] = True
        out = row_index(due, len(kf_ready))
        frame_rotation[out] = rotation
        frame_times[out, 0], frame_times[out, 1] = t_c, t_available
        pending.head[due] += 1


def _controller_views(idx: np.ndarray, t: float, st: BatchPlantState, kf: KalmanState,
                      frame_rotation: np.ndarray, frame_times: np.ndarray,
                      predictor: BatchPredictor, truth: np.ndarray, telemetry: np.ndarray,
                      compensate: np.ndarray, lam: np.ndarray,
                      out: tuple[np.ndarray, ...]) -> None:
    """:func:`_controller_view` of flights ``idx`` at time ``t`` [s], written into the rows of
    ``out`` = (p, v, R, w); the prediction by ``predictor`` on the flights' command history."""
    p, v, R, w = out
    exact = idx[truth[idx]]
    if len(exact):
        p[exact], v[exact], R[exact], w[exact] = (st.p[exact], st.v[exact],
                                                  quat_to_matrix(st.q[exact]), st.w[exact])
    seen = idx[~truth[idx]] if len(exact) else idx
    if not len(seen):
        return
    rates = actuator_at(predictor.history.newest(seen), t, lam[seen]).rates
    w[row_index(seen, len(w))] = np.where(telemetry[seen, None], st.w.take(seen, axis=0),
                                          rates)
    ahead = seen[compensate[seen]]
    held = seen[~compensate[seen]] if len(ahead) < len(seen) else seen[:0]
    if len(held):
        p[held], v[held], R[held] = kf.x[held, 0], kf.x[held, 1], frame_rotation[held]
    if len(ahead):
        x = kf.x.take(ahead, axis=0)
        pred = predictor.predict(ahead, x[:, 0], x[:, 1], frame_rotation.take(ahead, axis=0),
                                 frame_times[ahead, 0], t)
        out_rows = row_index(ahead, len(p))
        p[out_rows], v[out_rows], R[out_rows] = pred.p, pred.v, pred.R


def _references(refs: list[Reference], group: np.ndarray, idx: np.ndarray, t: float,
                out: ReferenceSample) -> None:
    """Write the reference at ``t`` [s] into the rows ``idx`` of ``out``, one evaluation per
    reference."""
    for g in (np.unique(group[idx]).tolist() if len(refs) > 1 else (0,)):
        rows = idx[group[idx] == g] if len(refs) > 1 else row_index(idx, len(group))
        r = refs[g](t)
        for name in ("p", "v", "a", "j", "s", "R", "w", "wdot"):
            getattr(out, name)[rows] = getattr(r, name)
