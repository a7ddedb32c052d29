"""The compiled kernel is the law: it agrees with the independent interpreted implementation
(``gcs_hybrid.control.oracle``, forward-mode AD with ``Jet``) on random states, for both levels,
both saturations, both values of h, with and without lag compensation, on the default and on
random gains, hybrid and discontinuous (h = sign(eta1)), to 1e-9 relative."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_hybrid.config import JUMP_RULES, config_from_dict
from gcs_hybrid.control import oracle
from gcs_hybrid.control.controller import ControllerState, control_law
from gcs_hybrid.control.kernel import NG, NX, NY, X, Y, load_kernel
from gcs_hybrid.control.params import ControlParams, gain_vector
from gcs_hybrid.errors import GcsError, KernelBuildError
from gcs_hybrid.rotations import E3, quat_from_rotation, random_rotation, rotation_from_vector
from tests.randomstates import gain_overrides, random_reference, random_state

TOL = 1e-9
GRAVITY = 9.81  #: the default config's [m/s^2]
STEP = 1e-4  #: finite-difference step [s, or m/s along v0]


def _rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def _params(level: str, saturation: str, lag: bool, rule: str = "v2",
            gains: dict | None = None, kind: str = "hybrid") -> ControlParams:
    """The law's parameters: the default config's, or with ``gains`` (config overrides);
    ``kind`` hybrid or discontinuous (h = sign(eta1))."""
    return ControlParams.from_config(config_from_dict({}, {
        "controller.kind": kind, "controller.level": level, "gains.saturation": saturation,
        "controller.compensate_lag": lag, "gains.jump_rule": rule, "gains.jump_v2_bound": 12.0,
        **(gains or {})}))


def _controller_state(rng: np.random.Generator) -> ControllerState:
    z, b1, b2 = rng.normal(scale=0.5, size=(3, 3))
    q_hat = None if rng.uniform() < 0.3 else rng.normal(size=4)
    if q_hat is not None:
        q_hat /= np.linalg.norm(q_hat)
    return ControllerState(h=int(rng.choice([-1, 1])), z=z, b1=b1, b2=b2, q_hat=q_hat)


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), level=st.sampled_from(["kinematic", "full"]),
       saturation=st.sampled_from(["atan", "tanh"]), lag=st.booleans(),
       allow_jump=st.booleans(), rule=st.sampled_from(JUMP_RULES),
       gains=st.none() | gain_overrides(), kind=st.sampled_from(["hybrid", "discontinuous"]))
def test_the_kernel_evaluates_the_same_law_as_the_interpreted_oracle(seed, level, saturation, lag,
                                                                     allow_jump, rule, gains,
                                                                     kind):
    """On the default gains and on random ones (every gain and vehicle constant), for the hybrid
    law and the discontinuous baseline."""
    rng = np.random.default_rng(seed)
    P = _params(level, saturation, lag, rule, gains, kind)
    ref, s, cs = random_reference(rng), random_state(rng), _controller_state(rng)
    ours = control_law(P, 0.0, s["p"], s["v"], s["R"], s["w"], ref, cs, allow_jump)
    theirs = oracle.control_law(P, 0.0, s["p"], s["v"], s["R"], s["w"], ref, cs, allow_jump)
    assert ours.jumped == theirs.jumped
    assert ours.state.h == theirs.state.h and ours.state.jumps == theirs.state.jumps
    for name in ("q1", "q_hat", "eta1", "lyapunov"):
        assert _rel(getattr(ours.state, name), getattr(theirs.state, name)) < TOL, name
    for name in ("thrust", "body_rates"):
        assert _rel(getattr(ours.command, name), getattr(theirs.command, name)) < TOL, name
    if level == "full":
        assert _rel(ours.command.torque, theirs.command.torque) < TOL
    else:
        assert ours.command.torque is None and theirs.command.torque is None
    for name in ("z_dot", "b1_dot", "b2_dot", "mu", "R0", "w1"):
        assert _rel(getattr(ours, name), getattr(theirs, name)) < TOL, name


def test_jumps_near_180_degrees_agree_with_the_oracle():
    """Starts in and around the jump sets of both levels (each jump rule at the full level),
    where the two paths branch."""
    rng = np.random.default_rng(3)
    jumped = {("kinematic", "v2"): 0, **{("full", rule): 0 for rule in JUMP_RULES}}
    for level, rule in jumped:
        P = _params(level, "atan", True, rule)
        for _ in range(100):
            ref, s = random_reference(rng), random_state(rng)
            cs = ControllerState(h=int(rng.choice([-1, 1])), z=rng.normal(size=3) * 0.2)
            ours = control_law(P, 0.0, s["p"], s["v"], s["R"], s["w"], ref, cs)
            theirs = oracle.control_law(P, 0.0, s["p"], s["v"], s["R"], s["w"], ref, cs)
            assert ours.jumped == theirs.jumped
            assert _rel(ours.command.body_rates, theirs.command.body_rates) < TOL
            jumped[level, rule] += ours.jumped
    assert min(jumped.values()) >= 5, jumped


@pytest.mark.parametrize("level", ["kinematic", "full"])
def test_a_batch_call_equals_single_calls(level):
    """n evaluations in one call, with per-row gains, give the rows of n single calls."""
    kernel = load_kernel(level)
    rng = np.random.default_rng(4)
    x = rng.normal(size=(17, NX))
    for row in x:
        row[15:24] = random_rotation(rng).ravel()
        row[33:42] = random_rotation(rng).ravel()
        row[48:52] /= np.linalg.norm(row[48:52])
        row[52] = rng.choice([-1.0, 1.0])
    g = np.abs(rng.normal(size=(17, NG))) + 0.5
    batch = np.empty((17, NY))
    kernel.flow(x, g, batch)
    for i in range(17):
        one = np.empty(NY)
        kernel.flow(x[i], g[i], one)
        assert np.array_equal(one, batch[i])


def test_a_wrong_buffer_is_refused_with_a_clear_error():
    kernel = load_kernel("full")
    with pytest.raises(ValueError, match="kernel buffer x"):
        kernel.flow(np.zeros(NX, dtype=np.float32), np.zeros(NG), np.zeros(NY))
    with pytest.raises(ValueError, match="kernel buffers"):
        kernel.flow(np.zeros((3, NX)), np.zeros(NG), np.zeros((2, NY)))


class _KernelPoint:
    """The kernel's inputs at one random state, movable along the closed-loop flow: p0' = v0,
    v0' from the plant's eq. (4b) with the law's thrust T = m|mu| and b = b2 (eq. 42's flow),
    z' and b1' the law's own, R' = R S(w), and the reference's derivatives."""

    def __init__(self, level: str, rng: np.random.Generator) -> None:
        self.kernel = load_kernel(level)
        self.g = gain_vector(_params(level, "atan", False))
        ref, s = random_reference(rng), random_state(rng)
        self.x = np.zeros(NX)
        self.x[X["p0"]], self.x[X["v0"]] = s["p"] - ref.p, s["v"] - ref.v
        for name in ("z", "b1", "b2"):
            self.x[X[name]] = rng.normal(scale=0.5, size=3)
        self.x[X["R"]], self.x[X["w"]] = s["R"].ravel(), s["w"]
        for name, val in (("a_d", ref.a), ("j_d", ref.j), ("s_d", ref.s), ("w_d", ref.w),
                          ("wdot_d", ref.wdot)):
            self.x[X[name]] = val
        self.x[X["R_d"]] = ref.R.ravel()
        self.x[X["h"]] = rng.choice([-1.0, 1.0])
        self.q_ref = self.lifted(self.x)
        self.x[X["q1"]] = self.q_ref
        self.y = self.flow(self.x)

    def lifted(self, x: np.ndarray, q_ref: np.ndarray | None = None) -> np.ndarray:
        r1 = np.empty(9)
        self.kernel.attitude(x, self.g, r1)
        q = quat_from_rotation(r1.reshape(3, 3))
        return -q if q_ref is not None and q @ q_ref < 0 else q

    def flow(self, x: np.ndarray) -> np.ndarray:
        y = np.empty(NY)
        self.kernel.flow(x, self.g, y)
        return y

    def moved(self, h: float, v0_axis: int | None = None) -> np.ndarray:
        """The inputs h seconds along the flow (or h along a v0 axis, all else fixed), with q1
        re-lifted continuously from the starting one."""
        x, y = self.x.copy(), self.y
        if v0_axis is not None:
            x[X["v0"].start + v0_axis] += h
        else:
            R, Rd = x[X["R"]].reshape(3, 3), x[X["R_d"]].reshape(3, 3)
            mu_norm = np.linalg.norm(y[Y["mu"]])
            v0_dot = -R[:, 2] * mu_norm + GRAVITY * E3 - x[X["a_d"]] \
                + x[X["b2"]]  # eq. (4b) - p_d'', T = m|mu|, b = b2
            x[X["p0"]] += h * self.x[X["v0"]]
            x[X["v0"]] += h * v0_dot
            x[X["z"]] += h * y[Y["z_dot"]]
            x[X["b1"]] += h * y[Y["b1_dot"]]
            x[X["R"]] = (R @ rotation_from_vector(h * x[X["w"]])).ravel()  # R' = R S(w)
            x[X["R_d"]] = (Rd @ rotation_from_vector(h * x[X["w_d"]])).ravel()
            x[X["a_d"]] += h * self.x[X["j_d"]]
            x[X["j_d"]] += h * self.x[X["s_d"]]
            x[X["w_d"]] += h * self.x[X["wdot_d"]]
        x[X["q1"]] = self.lifted(x, self.q_ref)
        return x

    def w1_rate(self, step: float, v0_axis: int | None = None) -> np.ndarray:
        """d w1 / dh by central differences, Richardson-extrapolated twice (sixth order)."""
        def central(h: float) -> np.ndarray:
            plus = self.flow(self.moved(h, v0_axis))[Y["w1"]]
            minus = self.flow(self.moved(-h, v0_axis))[Y["w1"]]
            return (plus - minus) / (2.0 * h)

        c1, c2, c4 = central(step), central(step / 2), central(step / 4)
        return (16.0 * (4.0 * c4 - c2) / 3.0 - (4.0 * c2 - c1) / 3.0) / 15.0


@pytest.mark.parametrize("seed", range(40))
def test_the_kernels_w1_derivatives_match_central_differences_along_the_flow(seed):
    """w1dot_{1,2} (eq. 42) and D_v0(w1) from the kernel's AD, recovered from its outputs
    (rate command = w + (w1dot + u)/lam, b2' = -kb2 D_v0(w1)^T w~), against Richardson-
    extrapolated central differences of its own w1 along the flow of the plant's equations."""
    pt = _KernelPoint("full", np.random.default_rng(seed))
    P, x, y = _params("full", "atan", False), pt.x, pt.y
    h = x[X["h"]][0]
    R0, eps1 = y[Y["R0"]].reshape(3, 3), x[X["q1"]][1:]
    u = -P.kw * y[Y["w_tilde"]] - P.k * h * R0.T @ eps1  # eq. (45a)
    w1_dot = P.lam * (y[Y["rates"]] - x[X["w"]]) - u
    assert _rel(w1_dot, pt.w1_rate(STEP)) < TOL
    # b2' = -kb2 D_v0(w1)^T w~ for every w~: probe D_v0(w1) through three choices of w.
    fd = np.column_stack([pt.w1_rate(STEP, j) for j in range(3)])
    w_tilde = y[Y["w_tilde"]]
    assert _rel(y[Y["b2_dot"]], -P.kb2 * fd.T @ w_tilde) < TOL


@pytest.mark.parametrize("level", ["kinematic", "full"])
def test_without_a_c_compiler_casadis_own_evaluation_gives_the_same_numbers(level, monkeypatch,
                                                                             tmp_path, capsys):
    """No $CC and no cc or gcc on the PATH: the virtual machine, after one warning line."""
    from gcs_hybrid.control import kernel as kmod

    compiled = load_kernel(level)
    capsys.readouterr()
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))
    vm = kmod.load_kernel.__wrapped__(level)
    assert compiled.compiled and not vm.compiled
    warning = capsys.readouterr().err.splitlines()
    assert len(warning) == 1 and "no C compiler" in warning[0], warning
    rng = np.random.default_rng(8)
    x = rng.normal(size=(5, NX))
    for row in x:
        row[X["R"]] = random_rotation(rng).ravel()
        row[X["R_d"]] = random_rotation(rng).ravel()
        row[X["q1"]] /= np.linalg.norm(row[X["q1"]])
    g = gain_vector(_params(level, "atan", True))
    ours, theirs = np.empty((5, NY)), np.empty((5, NY))
    vm.flow(x, g, ours)
    compiled.flow(x, g, theirs)
    assert _rel(ours, theirs) < 1e-12
    one = np.empty(NY)
    vm.flow(x[0], g, one)
    assert _rel(one, theirs[0]) < 1e-12


def test_a_c_compiler_that_fails_gives_one_line_naming_it(tmp_path, monkeypatch):
    from gcs_hybrid.control import kernel as kmod

    broken = tmp_path / "broken-cc"
    broken.write_text("#!/bin/sh\necho 'cc: fatal error: no input files' >&2\n"
                      "echo 'compilation terminated.' >&2\nexit 4\n")
    broken.chmod(0o755)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", str(broken))
    with pytest.raises(KernelBuildError, match=r"broken-cc failed \(status 4\): cc: fatal error"
                                               r": no input files; set CC") as err:
        kmod.load_kernel.__wrapped__("kinematic")
    assert isinstance(err.value, GcsError) and "\n" not in str(err.value)
