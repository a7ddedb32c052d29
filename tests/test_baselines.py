"""The baseline controllers (controller.kind: geometric, cascade, discontinuous): each tracks the
paper's circle, each is batched like the hybrid law, the discontinuous one switches h exactly at
the sign of eta1, and the config names them."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_hybrid.config import load_config
from gcs_hybrid.control.baselines.geometric import commanded_attitude
from gcs_hybrid.control.baselines.single import BaselineController
from gcs_hybrid.control.controller import HybridController
from gcs_hybrid.control.factory import make_batch_controller, make_controller
from gcs_hybrid.errors import ConfigError
from gcs_hybrid.flight.control_step import ControlStep
from gcs_hybrid.reference.trajectory import ReferenceSample
from gcs_hybrid.rotations import E3, quat_to_matrix
from gcs_hybrid.runlog.schema import CONTROL
from gcs_hybrid.sim.lockstep import sim_summary, simulate, simulate_batch
from tests.randomstates import random_reference, reference_through
from tests.test_batch_sim import TOL, _assert_same_summary, _max_difference

BASELINES = ("geometric", "cascade", "discontinuous")

#: RMS position error [m] bounds on the circle from 12 cm and 10 deg off, over t in [6, 10] s
#: with the paper's mocap (0.5 mm, 0.2 deg, 20 ms). Measured over mocap seeds 0-2: geometric
#: 5.8-6.6 mm (the 1.5 Hz rate lag, which Lee's law does not model), cascade 24.9-25.7 mm (no
#: feedforward of the tilt rate: the attitude loop lags the circle's turning thrust vector),
#: discontinuous 8.1-9.4 mm (the hybrid law itself: no jump so near the reference). The
#: bounds leave 1.4-1.5 times the worst seed, all under the paper's 10 cm.
CIRCLE_RMS_BOUND_M = {"geometric": 0.010, "cascade": 0.036, "discontinuous": 0.014}


@pytest.mark.parametrize("kind", BASELINES)
def test_each_baseline_tracks_the_circle_from_a_small_error(kind: str) -> None:
    """10 s of the circle, about 0.3 s of wall time each."""
    cfg = load_config("config/sitl.yaml", {
        "controller.kind": kind, "sim.duration_s": 10.0, "mocap.seed": 1,
        "plant.initial_position_m": [0.1, 1.05, -0.95], "plant.initial_yaw_deg": 10.0})
    run = simulate(cfg)
    t = run.column("t")
    err = np.linalg.norm(run.quantity("p") - run.quantity("pd"), axis=1)[t >= 6.0]
    rms = float(np.sqrt(np.mean(err**2)))
    print(f"{kind}: RMS {1000 * rms:.1f} mm, max {1000 * err.max():.1f} mm after 6 s")
    assert rms < CIRCLE_RMS_BOUND_M[kind]
    assert np.all(run.column("eta1")[t >= 6.0] > 0.99)  # attitude error under 16 deg
    if kind != "discontinuous":
        assert np.all(np.isnan(run.column("h"))) and np.all(np.isnan(run.quantity("z")))


def test_the_geometric_laws_commanded_attitude_rate_is_its_derivative() -> None:
    """R_c' (from A' and R_d' = R_d S(w_d)) against a central difference of R_c along
    A(t) = A + A' t and a moving reference; R_c is a rotation with R_c e3 = -A / |A|."""
    rng = np.random.default_rng(11)
    for _ in range(20):
        ref = reference_through(random_reference(rng))
        A, A_dot = rng.normal(size=3) - 9.81 * E3, rng.normal(scale=3.0, size=3)

        def attitude(t: float, ref=ref, A=A, A_dot=A_dot) -> tuple[np.ndarray, np.ndarray]:
            r = ref(t)
            Rc, Rc_dot = commanded_attitude((A + t * A_dot)[None], A_dot[None],
                                            SimpleNamespace(R=r.R[None], w=r.w[None]))
            return Rc[0], Rc_dot[0]

        step = 1e-6
        Rc, Rc_dot = attitude(0.0)
        np.testing.assert_allclose(Rc.T @ Rc, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(Rc[:, 2], -A / np.linalg.norm(A), atol=1e-12)
        difference = (attitude(step)[0] - attitude(-step)[0]) / (2 * step)
        np.testing.assert_allclose(Rc_dot, difference, atol=1e-6)


#: Flight variations for batch == single: seeds, start states, gains, mocap dropouts, the true
#: state, rates off the mocap grid, vehicle mass, h0 = -1 (the discontinuous law jumps at once),
#: a start 175 deg off in yaw with h0 = -1 (h eta1 = -0.04: only the discontinuous rule jumps).
VARIANTS = (
    {},
    {"mocap.seed": 7, "plant.initial_yaw_deg": 30.0, "geometric.kx": 3.0, "cascade.xy.p": 1.5},
    {"mocap.seed": 3, "mocap.dropouts_s": [[0.3, 0.6]], "mocap.dropout_probability": 0.2},
    {"sim.state_source": "truth", "plant.initial_position_m": [0.2, 0.9, -1.1]},
    {"controller.rate_hz": 40.0, "mocap.rate_hz": 120.0, "mocap.latency_s": 0.033,
     "sim.duration_s": 1.2, "cascade.xy.vel_d": 0.0},
    {"controller.h0": -1, "vehicle.mass_kg": 0.085, "plant.initial_yaw_deg": 20.0},
    {"plant.initial_yaw_deg": 175.0, "controller.h0": -1, "mocap.seed": 5},
)


@pytest.mark.parametrize("kind", BASELINES)
def test_each_batched_baseline_flight_equals_its_single_flight(kind: str) -> None:
    cfgs = [load_config("config/sitl.yaml", {"controller.kind": kind, "sim.duration_s": 1.5, **v})
            for v in VARIANTS]
    batch = simulate_batch(cfgs, tables=True)
    for cfg, flight in zip(cfgs, batch, strict=True):
        single = simulate(cfg)
        for name in CONTROL.columns:
            assert _max_difference(CONTROL.column(flight.table, name),
                                   single.column(name)) <= TOL, name
        _assert_same_summary(flight.summary, sim_summary(
            cfg, CONTROL, single.table, single.jumps, single.mocap_captured,
            single.mocap_dropped, single.wall_s), TOL)
    assert any(f.summary["mocap_dropped"] > 0 for f in batch)
    if kind == "discontinuous":
        assert batch[-2].summary["jumps"] >= 1 and batch[-1].summary["jumps"] >= 1


def _hover() -> ReferenceSample:
    zero = np.zeros(3)
    return ReferenceSample(0.0, np.array([0.0, 0.0, -1.0]), zero, zero, zero, zero, np.eye(3),
                           zero, zero)


@settings(max_examples=60, deadline=None)
@given(angle=st.floats(0.0, 2.0 * math.pi), axis=st.tuples(*[st.floats(-1, 1)] * 3),
       h=st.sampled_from([-1, 1]), level=st.sampled_from(["kinematic", "full"]))
def test_the_discontinuous_law_takes_h_to_the_sign_of_eta1_at_every_step(
        angle: float, axis: tuple[float, float, float], h: int, level: str) -> None:
    """On the reference (so R0 = R_d = I and q1 is the attitude), with the lifting memory at q
    so that eta1 = cos(angle / 2) over all of [-1, 1]: h jumps exactly when h eta1 < 0."""
    a = np.asarray(axis)
    if np.linalg.norm(a) < 1e-3:
        a = np.array([0.0, 0.0, 1.0])
    q = np.concatenate(([math.cos(angle / 2)], math.sin(angle / 2) * a / np.linalg.norm(a)))
    cfg = load_config("config/sitl.yaml", {"controller.kind": "discontinuous",
                                           "controller.level": level})
    ctrl = HybridController(cfg)
    ref = _hover()
    ev = ctrl._law.evaluate_states(0.0, ref.p, ref.v, quat_to_matrix(q), np.zeros(3), ref, h,
                                   np.zeros(9), q, 0)
    eta1 = ev.state.eta1
    assert eta1 == pytest.approx(q[0], abs=1e-9)
    assert ev.jumped == (h * eta1 < 0)
    assert ev.state.h == (h if eta1 == 0 else np.sign(eta1))


def test_the_hybrid_law_keeps_h_inside_its_hysteresis_where_the_discontinuous_one_flips() -> None:
    """eta1 = -0.1 with h = 1: inside the hybrid law's delta = 0.3, outside no hysteresis."""
    q = np.array([-0.1, 0.0, 0.0, math.sqrt(1 - 0.01)])
    ref = _hover()
    flips = {}
    for kind in ("hybrid", "discontinuous"):
        ctrl = HybridController(load_config("config/sitl.yaml", {"controller.kind": kind}))
        ev = ctrl._law.evaluate_states(0.0, ref.p, ref.v, quat_to_matrix(q), np.zeros(3), ref,
                                       1, np.zeros(9), q, 0)
        flips[kind] = (ev.jumped, ev.state.h)
    assert flips == {"hybrid": (False, 1), "discontinuous": (True, -1)}


def test_the_config_refuses_an_unknown_kind_in_one_line() -> None:
    with pytest.raises(ConfigError, match=r"controller\.kind: expected 'hybrid', 'geometric', "
                                          r"'cascade' or 'discontinuous', got 'pid'") as info:
        load_config("config/sitl.yaml", {"controller.kind": "pid"})
    assert "\n" not in str(info.value)
    with pytest.raises(ConfigError, match=r"plant\.model: expected 'rate' for controller\.kind "
                                          r"'geometric'"):
        load_config("config/sitl.yaml", {"controller.kind": "geometric", "plant.model": "torque"})
    with pytest.raises(ConfigError, match=r"cascade\.tilt_max_deg"):
        load_config("config/sitl.yaml", {"cascade.tilt_max_deg": 90.0})


def test_the_factory_builds_the_kind_for_the_lockstep_and_the_flight() -> None:
    cfgs = {k: load_config("config/sitl.yaml", {"controller.kind": k})
            for k in ("hybrid", *BASELINES)}
    assert type(make_controller(cfgs["hybrid"])) is HybridController
    assert type(make_controller(cfgs["discontinuous"])) is HybridController
    assert type(make_controller(cfgs["geometric"])) is BaselineController
    step = ControlStep(cfgs["cascade"], lambda thrust, rates: None, lambda: 0.0)
    assert type(step.ctrl) is BaselineController
    with pytest.raises(ValueError, match=r"controller\.kind: the flights of one batch") as info:
        make_batch_controller([cfgs["geometric"], cfgs["cascade"]])
    assert "\n" not in str(info.value)
