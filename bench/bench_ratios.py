"""Issue 20's figures side by side, measured in one run: ratios where the issue compares two costs
(machines differ by 4x and more; a ratio measured in one run does not), each beside the absolute
times it is made of.

Per level (kinematic, full), on the states of one lockstep flight of the paper's experiment
(paper_yaw175_hpos, 60 s, ``gcs-hybrid sim``; ``--quick`` flies the kinematic level's for
QUICK_KINEMATIC_S):

- one kernel call: the compiled law's attitude and flow functions
  (:func:`~gcs_hybrid.control.kernel.load_kernel`), called back to back on buffers bound once
  (``bind_attitude`` / ``bind_flow``), as one update needs them; the mean of KERNEL_CALLS calls at
  each of KERNEL_STATES states of the flight, the median over the states;
- the lockstep flight itself: x real time (target >= 100) and its wall time;
- ``HybridController.update`` replayed on the flight's states through a fresh controller, each
  call timed (median, p99), and its median / the kernel call's (target <= 3);
- the flight's control step (``ControlStep.step``: prediction to when the command acts, the
  update, the setpoint's conversion, the command history and the control.csv row; the setpoint
  is not encoded or sent) on the same states, each frame fresh, and its ratio likewise;
- the ground station's hot path stage by stage (:mod:`bench.bench_stages`: decode, filter,
  predict, row/log, encode, send), each median and its ratio to the kernel call, and what the
  path from a frame to its setpoint computes (the medians of decode, filter, the control step,
  encode and send, summed: the part of the latency that is computing).

Then the batch (``simulate_batch``, 1,000 flights of 60 s, full level) in flights a minute
(target >= 5,000 on a 2-worker Dask local cluster; ``--quick`` flies QUICK_FLIGHTS of
QUICK_BATCH_S in this process instead, as its row says), the SITL flight in simulated time
(sitl_paper, x real time, target >= 10; ``--quick`` flies a QUICK_CIRCLE_S circle), and the
ground station's latency in real-time SITL flights at 100 and 500 Hz mocap (p50 <= 0.5 ms,
p99 <= 1 ms) with its p50 / the update's median (the flights are
:mod:`bench.bench_ground_station`'s, shared with its section; skipped by ``--quick``).
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np

from bench import bench_ground_station, bench_sitl_simulated
from bench.bench_batch import configs
from bench.bench_controller import update_times
from bench.bench_stages import stage_times
from bench.context import Context
from bench.table import Row
from gcs_hybrid.config import Config, load_config
from gcs_hybrid.control.kernel import LEVELS, NR1, NX, NY, X, load_kernel
from gcs_hybrid.control.params import ControlParams, gain_vector
from gcs_hybrid.estimation.kalman import KalmanState, kf_init
from gcs_hybrid.flight.control_step import ControlStep
from gcs_hybrid.mavlink.setpoints import rate_setpoint
from gcs_hybrid.mocap.mavlink_source import PoseFrame
from gcs_hybrid.reference.trajectory import Reference, reference_from_config
from gcs_hybrid.rotations import quat_from_rotation, quat_to_matrix
from gcs_hybrid.sim.lockstep import SimResult, simulate, simulate_batch
from gcs_hybrid.study.execution import dask_execution

SCENARIO = "config/scenarios/paper_yaw175_hpos.yaml"
KERNEL_STATES, KERNEL_CALLS = 100, 50
#: The targets of issue 20: update / kernel call, x real time, flights a minute, latency [ms].
UPDATE_RATIO, LOCKSTEP_X, BATCH_PER_MIN, SITL_X = "<= 3", ">= 100", ">= 5000", ">= 10"
LATENCY_P50_MS, LATENCY_P99_MS = "<= 0.5", "<= 1"
FLIGHT_S = 60.0  #: the paper's flight [s]
FLIGHTS, WORKERS = 1000, 2  #: the batch of the full run, on a Dask local cluster
#: ``--quick``: the kinematic level's lockstep flight [s] (its states for the replays), the batch
#: in this process (flights, each of [s]), the SITL flight's circle [s].
QUICK_KINEMATIC_S, QUICK_FLIGHTS, QUICK_BATCH_S, QUICK_CIRCLE_S = 20.0, 50, 10.0, 20.0
STEP_DELAY_S = 1e-3  #: the replayed control step's setpoint leaves this long after its start


def _kernel_input(x: np.ndarray, ref: Reference, res: SimResult, i: int) -> None:
    """Fill ``x`` (the kernel's INPUTS) with the flight's state at row ``i`` and the reference
    ``ref`` then; q1 is left to the caller (it needs the attitude function's output)."""
    r = ref(float(res.column("t")[i]))
    q = res.quantity
    fields = {"p0": q("est_p")[i] - r.p, "v0": q("est_v")[i] - r.v, "z": q("z")[i],
              "b1": q("b1")[i], "b2": q("b2")[i], "R": quat_to_matrix(q("q")[i]).ravel(),
              "w": q("w")[i], "a_d": r.a, "j_d": r.j, "s_d": r.s, "R_d": r.R.ravel(),
              "w_d": r.w, "wdot_d": r.wdot, "h": res.column("h")[i]}
    for name, value in fields.items():
        x[X[name]] = value


def kernel_call_s(cfg: Config, res: SimResult) -> tuple[float, float]:
    """(attitude + flow, flow alone): wall time [s] of one call on bound buffers, the median
    over KERNEL_STATES states of the flight of the mean of KERNEL_CALLS calls."""
    kernel = load_kernel(cfg.controller.level, cfg.gains.saturation)
    x, g = np.zeros(NX), gain_vector(ControlParams.from_config(cfg))
    r1, y = np.zeros(NR1), np.zeros(NY)
    attitude, flow = kernel.bind_attitude(x, g, r1), kernel.bind_flow(x, g, y)
    ref = reference_from_config(cfg)
    clock = time.perf_counter
    pairs, flows = [], []
    for i in np.linspace(0, len(res.table) - 1, KERNEL_STATES).astype(int):
        _kernel_input(x, ref, res, int(i))
        attitude()
        x[X["q1"]] = quat_from_rotation(r1.reshape(3, 3))
        start = clock()
        for _ in range(KERNEL_CALLS):
            attitude()
            flow()
        middle = clock()
        for _ in range(KERNEL_CALLS):
            flow()
        pairs.append((middle - start) / KERNEL_CALLS)
        flows.append((clock() - middle) / KERNEL_CALLS)
    return float(np.median(pairs)), float(np.median(flows))


def control_step_times(cfg: Config, res: SimResult) -> np.ndarray:
    """Wall time [s] of each ``ControlStep.step`` of a fresh step of ``cfg`` replayed on the
    flight ``res``: each control row's true pose as the frame (its capture and arrival times
    as logged), fresh, the filter at it (true velocity, no acceleration)."""
    sent_at = [0.0]
    step = ControlStep(cfg, lambda thrust, rates: rate_setpoint(cfg.vehicle, thrust, rates),
                       lambda: sent_at[0])
    ref = reference_from_config(cfg)
    t, t_capture, t_receive = (res.column(c) for c in ("t", "t_capture_s", "t_receive_s"))
    p, v, q = res.quantity("p"), res.quantity("v"), res.quantity("q")
    cov = kf_init(0.0, np.zeros(3), cfg.estimator).cov
    step.hold(float(t[0]) - 1.0 / cfg.controller.rate_hz)
    out = np.empty(len(t))
    clock = time.perf_counter
    for i in range(len(t)):
        frame = PoseFrame(float(t_capture[i]), float(t_receive[i]), p[i], quat_to_matrix(q[i]),
                          q[i])
        kf = KalmanState(float(t_capture[i]), np.stack((p[i], v[i], np.zeros(3))), cov)
        sent_at[0] = float(t[i]) + STEP_DELAY_S
        start = clock()
        step.step(0.0, float(t[i]), frame, kf, frame, None, None, ref)
        out[i] = clock() - start
    return out


def _against_kernel(name: str, level: str, times_s: np.ndarray, kernel_s: float) -> list[Row]:
    median = float(np.median(times_s))
    return [(f"{name} ({level}): median", 1e6 * median, "us"),
            (f"{name} ({level}): p99", 1e6 * float(np.percentile(times_s, 99)), "us"),
            (f"{name} / kernel call ({level}), medians", median / kernel_s, "x", UPDATE_RATIO)]


def _levels(ctx: Context, update_s: dict[str, float]) -> Iterator[Row]:
    """The kernel, the lockstep flight, the update and the control step per level; the update's
    median [s] per level into ``update_s``."""
    for level in LEVELS:
        seconds = QUICK_KINEMATIC_S if ctx.quick and level == "kinematic" else FLIGHT_S
        cfg = load_config(SCENARIO, {"controller.level": level, "sim.duration_s": seconds})
        ctx.note(f"a {seconds:g} s lockstep flight ({level})")
        res = simulate(cfg)
        pair_s, flow_s = kernel_call_s(cfg, res)
        yield (f"kernel call: attitude + flow, bound buffers ({level})", 1e6 * pair_s, "us")
        yield (f"kernel: flow alone ({level})", 1e6 * flow_s, "us")
        yield (f"lockstep flight, {seconds:g} s ({level}): speed", seconds / res.wall_s,
               "x real time", LOCKSTEP_X)
        yield (f"lockstep flight, {seconds:g} s ({level}): wall time", res.wall_s, "s")
        ctx.note(f"updates and control steps replayed ({level})")
        updates = update_times(cfg, res)
        update_s[level] = float(np.median(updates))
        yield from _against_kernel("update, HybridController.update", level, updates, pair_s)
        steps = control_step_times(cfg, res)
        yield from _against_kernel("control step, ControlStep.step", level, steps, pair_s)
        yield from _stages(cfg, res, level, pair_s, float(np.median(steps)))


def _stages(cfg: Config, res: SimResult, level: str, kernel_s: float,
            step_s: float) -> Iterator[Row]:
    """Each stage of the ground station's hot path (:mod:`bench.bench_stages`): its median
    and its ratio to the kernel call; then what the path from a frame to its setpoint on the
    wire computes (decode, filter, the control step, encode, send: the medians summed; no
    target of its own: the latency rows, measured in flight, hold the 0.5 ms p50)."""
    medians = {name: float(np.median(times)) for name, times in stage_times(cfg, res).items()}
    for name, median in medians.items():
        yield (f"stage {name} ({level}): median", 1e6 * median, "us")
        yield (f"stage {name} / kernel call ({level}), medians", median / kernel_s, "x")
    path = step_s + sum(medians[name] for name in ("decode", "filter", "encode", "send"))
    yield (f"frame to wire, computed: decode + filter + step + encode + send ({level})",
           1e3 * path, "ms")


def _batch(ctx: Context) -> Iterator[Row]:
    """Flights of 60 s a minute of ``simulate_batch``: on a Dask local cluster of WORKERS (its
    start and a 0.1 s flight per worker before the clock starts); with --quick, QUICK_FLIGHTS
    of QUICK_BATCH_S in this process, counted as simulated time / 60 s (a batch's cost is
    mostly per step, whatever its size: a smaller batch of 60 s flights takes no less time)."""
    flights, seconds = (QUICK_FLIGHTS, QUICK_BATCH_S) if ctx.quick else (FLIGHTS, FLIGHT_S)
    cfgs = configs(flights, seconds, "full")
    batch = f"{flights} x {seconds:g} s flights"
    if ctx.quick:
        where = "1 process (--quick; the target is for 2 Dask workers)"
        ctx.note(f"a batch of {batch} in this process")
        start = time.perf_counter()
        simulate_batch(cfgs)
        wall = time.perf_counter() - start
    else:
        where = f"Dask local cluster, {WORKERS} workers"
        ctx.note(f"starting a Dask local cluster of {WORKERS} workers")
        start = time.perf_counter()
        with dask_execution(WORKERS) as execute:
            list(execute(simulate_batch, [configs(1, 0.1, "full")] * WORKERS))
            started = time.perf_counter() - start
            ctx.note(f"a batch of {batch} on {WORKERS} Dask workers")
            start = time.perf_counter()
            list(execute(simulate_batch, [[cfgs[i] for i in part]
                                          for part in np.array_split(np.arange(flights), WORKERS)]))
            wall = time.perf_counter() - start
        yield (f"batch: Dask cluster start and warm-up, {WORKERS} workers", started, "s")
    yield (f"batch: {batch}, {where}: flights of 60 s a minute", flights * seconds / wall,
           "1/min", BATCH_PER_MIN)
    yield (f"batch: {batch}, {where}: wall time", wall, "s")


def _sitl(ctx: Context) -> Iterator[Row]:
    cfg = load_config(bench_sitl_simulated.SCENARIO,
                      {"flight.duration_s": QUICK_CIRCLE_S} if ctx.quick else {})
    circle = f"{cfg.flight.duration_s:g} s circle"
    ctx.note(f"a SITL flight in simulated time ({circle})")
    wall, factor = bench_sitl_simulated.fly(cfg)
    yield (f"SITL flight in simulated time ({circle}): speed", factor, "x real time", SITL_X)
    yield (f"SITL flight in simulated time ({circle}): wall time", wall, "s")


def _latency(ctx: Context, update_s: dict[str, float]) -> Iterator[Row]:
    """Latency of the real-time SITL flights and its ratio to the update of their level."""
    if ctx.quick:
        ctx.skip("ground-station latency (real-time SITL flights)", "--quick")
        return
    level = load_config(bench_ground_station.SCENARIO).controller.level
    fly = ctx.once(bench_ground_station.fly)
    for rate in bench_ground_station.RATES_HZ:
        tag = bench_ground_station.flight_tag(rate, ctx.seconds)
        ctx.note(f"a real-time SITL flight ({tag})")
        s = fly(rate, ctx.seconds)
        p50 = s["latency_p50_ms"]
        yield (f"ground-station latency, {tag}: p50", p50, "ms", LATENCY_P50_MS)
        yield (f"ground-station latency, {tag}: p99", s["latency_p99_ms"], "ms", LATENCY_P99_MS)
        yield (f"ground-station latency p50 / update ({level}), {tag}", 1e-3 * p50
               / update_s[level], "x")


def run(ctx: Context) -> Iterator[Row]:
    update_s: dict[str, float] = {}
    yield from _levels(ctx, update_s)
    yield from _batch(ctx)
    yield from _sitl(ctx)
    yield from _latency(ctx, update_s)
