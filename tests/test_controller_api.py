"""The public API of the controller, and how it refuses bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gcs_hybrid.config import load_config
from gcs_hybrid.control.controller import Command, HybridController
from gcs_hybrid.reference.trajectory import reference_from_config
from gcs_hybrid.rotations import rot_z


@pytest.fixture
def setup():
    cfg = load_config("config/sitl.yaml", overrides={"vehicle.mass_kg": 0.08})
    return cfg, reference_from_config(cfg)


@pytest.mark.parametrize("level", ["kinematic", "full"])
def test_update_returns_thrust_rates_and_torque_and_exposes_the_state(setup, level):
    cfg, ref = setup
    cfg = cfg.replace({"controller.level": level})
    ctrl = HybridController(cfg, h0=-1)
    r = ref(0.0)
    cmd = ctrl.update(0.0, r.p, r.v, np.eye(3), np.zeros(3), r)
    assert cmd.thrust == pytest.approx(cfg.vehicle.mass_kg * cfg.vehicle.gravity_m_s2, rel=0.05)
    assert cmd.body_rates.shape == (3,)
    assert (cmd.torque is None) == (level == "kinematic")
    st = ctrl.state
    # Zero attitude error with h0 = -1 is in the jump set (h eta1 = -1 <= -delta): h flips.
    assert st.h == 1 and st.jumps == 1 and st.eta1 == pytest.approx(1.0, abs=0.01)
    assert st.q_hat is not None and st.lyapunov is not None
    assert st.z.shape == st.b1.shape == st.b2.shape == (3,)


@pytest.mark.parametrize("level", ["kinematic", "full"])
@pytest.mark.parametrize("compiled", [True, False])
def test_a_command_kept_is_not_changed_by_the_next_updates(setup, level, compiled):
    """Callers keep commands (the command history, the plant's held command): each owns its
    arrays, whatever the controller's buffers do after it."""
    cfg, ref = setup
    ctrl = HybridController(cfg.replace({"controller.level": level}), compiled=compiled)
    r = ref(0.0)
    kept = ctrl.update(0.0, r.p + 0.3, r.v, rot_z(0.5), np.array([0.1, -0.2, 0.3]), r)
    values = dataclasses.astuple(kept)
    for t in (0.02, 0.04):
        other = ctrl.update(t, ref(t).p, ref(t).v, rot_z(-2.0), np.zeros(3), ref(t))
        assert not np.array_equal(other.body_rates, values[2])  # the buffers did change
    for was, now in zip(values, dataclasses.astuple(kept), strict=True):
        np.testing.assert_array_equal(now, was)
    assert not np.shares_memory(kept.body_rates, other.body_rates)


@pytest.mark.parametrize("compiled", [True, False])
def test_the_command_is_the_frozen_command_its_fields_give(setup, compiled):
    cfg, ref = setup
    cmd = HybridController(cfg, compiled=compiled).update(0.5, ref(0.5).p, ref(0.5).v,
                                                          rot_z(0.2), np.zeros(3), ref(0.5))
    assert type(cmd) is Command
    assert cmd == Command(cmd.t, cmd.thrust, cmd.body_rates, cmd.torque)
    assert [f.name for f in dataclasses.fields(cmd)] == list(vars(cmd))  # nothing else in it
    assert isinstance(cmd.thrust, float) and cmd.t == 0.5
    with pytest.raises(dataclasses.FrozenInstanceError):
        cmd.thrust = 1.0


def test_the_controller_integrates_its_states_between_calls(setup):
    cfg, ref = setup
    ctrl = HybridController(cfg)
    p = ref(0.0).p + np.array([0.5, 0.0, 0.0])
    ctrl.update(0.0, p, ref(0.0).v, np.eye(3), np.zeros(3), ref(0.0))
    z_dot = ctrl.last.z_dot
    ctrl.update(0.02, p, ref(0.02).v, np.eye(3), np.zeros(3), ref(0.02))
    np.testing.assert_allclose(ctrl.state.z, 0.02 * z_dot)


@pytest.mark.parametrize(("args", "message"), [
    ({"t": float("nan")}, "t: expected a finite time"),
    ({"p": [0.0, np.inf, 0.0]}, "p: expected 3 finite numbers"),
    ({"v": [0.0, 0.0]}, "v: expected 3 finite numbers"),
    ({"w": [np.nan, 0.0, 0.0]}, "w: expected 3 finite numbers"),
    ({"R": np.diag([1.0, 1.0, 1.1])}, "R: expected an orthonormal matrix"),
    ({"R": np.diag([1.0, 1.0, -1.0])}, "R: expected an orthonormal matrix with det \\+1"),
    ({"R": np.full((3, 3), np.nan)}, "R: expected finite entries"),
])
def test_bad_input_raises_a_clear_error_and_changes_nothing(setup, args, message):
    cfg, ref = setup
    ctrl = HybridController(cfg)
    r = ref(0.0)
    ctrl.update(0.0, r.p, r.v, rot_z(0.1), np.zeros(3), r)
    before = ctrl.state
    call = {"t": 0.02, "p": r.p, "v": r.v, "R": rot_z(0.1), "w": np.zeros(3), **args}
    with pytest.raises(ValueError, match=message):
        ctrl.update(call["t"], call["p"], call["v"], call["R"], call["w"], ref(0.02))
    assert ctrl.state is before


def test_time_must_increase(setup):
    cfg, ref = setup
    ctrl = HybridController(cfg)
    r = ref(0.0)
    ctrl.update(1.0, r.p, r.v, np.eye(3), np.zeros(3), r)
    for t in (1.0, 0.5):
        with pytest.raises(ValueError, match="t: expected a time after the previous update"):
            ctrl.update(t, r.p, r.v, np.eye(3), np.zeros(3), r)


def test_h0_must_be_plus_or_minus_one(setup):
    with pytest.raises(ValueError, match="h0: expected"):
        HybridController(setup[0], h0=0)
