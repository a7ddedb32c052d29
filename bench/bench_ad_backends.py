"""CasADi or JAX for the law's AD and evaluation, measured on the real law.

Both backends build the same two functions (attitude, flow) from
:mod:`gcs_hybrid.control.flow_map`, on the same flat layouts: CasADi as the product's compiled
kernel (:mod:`gcs_hybrid.control.kernel`, generated C called through ctypes), JAX as
:mod:`bench.jax_law` (jitted, float64). The bench first checks that they agree on random inputs
(both levels, lag compensation off and on, single and batched calls), then measures:

- one evaluation of ``flow``, each call timed on its own (median, p99): CasADi on bound buffers
  (``bind_flow``, what :class:`~gcs_hybrid.control.controller.LawEvaluator` calls) and through the
  checked ``kernel.flow``; JAX's jitted function on one flat numpy array, its result as numpy,
  and, for scale, a jitted function that does next to nothing (JAX's dispatch floor);
- a batch of 1000 evaluations (CasADi's batch entry point, ``jax.vmap`` under ``jax.jit``);
- the time to the first evaluation in a fresh process: CasADi with its kernel cache warm and cold
  (``XDG_CACHE_HOME`` a new temporary directory: generate and compile the C), JAX including its
  trace and jit compile; and the import of each library alone;
- the installed size of each library;
- ``HybridController.update`` on the CasADi kernel (:mod:`bench.bench_controller`).

``python -m bench.bench_ad_backends``. Needs jax (``jax[cpu]``), which the project does not
depend on; hence not part of ``python -m bench``.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from bench import bench_controller
from bench.jax_law import JaxLaw, jax_law
from bench.table import Row, print_table
from gcs_hybrid.config import config_from_dict
from gcs_hybrid.control.kernel import LEVELS, NR1, NX, NY, Kernel, X, Y, load_kernel
from gcs_hybrid.control.params import ControlParams, gain_vector
from gcs_hybrid.rotations import euler_zyx_to_matrix, quat_from_rotation, random_rotation

ROOT = Path(__file__).resolve().parents[1]
TOL = 1e-9
N_CHECK = 100  #: random inputs per level and lag setting
N_CASADI, N_JAX, WARMUP = 20000, 5000, 200  #: single calls timed, after WARMUP untimed
N_BATCH, BATCH_REPEATS = 1000, 30
FRESH_RUNS = 3  #: fresh processes per cold-start figure (median)
LIBRARIES = {"CasADi": ("casadi",), "JAX": ("jax", "jaxlib", "ml_dtypes", "opt_einsum")}

_FIRST_CASADI = """
import time
t0 = time.perf_counter()
import numpy as np
from gcs_hybrid.control.kernel import NY, load_kernel
y = np.empty(NY)
load_kernel("full").flow(np.array({x}), np.array({g}), y)
print(time.perf_counter() - t0)
"""
_FIRST_JAX = """
import time
t0 = time.perf_counter()
import numpy as np
from bench.jax_law import jax_law
np.asarray(jax_law("full").flow(np.array({x}), np.array({g})))
print(time.perf_counter() - t0)
"""
_IMPORT = """
import time
import numpy
t0 = time.perf_counter()
import {module}
print(time.perf_counter() - t0)
"""


def _gains(level: str, lag: bool = True) -> np.ndarray:
    """The default configuration's gains (the kernel's GAINS layout)."""
    cfg = config_from_dict({}, {"controller.level": level, "controller.compensate_lag": lag})
    return gain_vector(ControlParams.from_config(cfg))


def _random_inputs(rng: np.random.Generator, n: int, kernel: Kernel,
                   g: np.ndarray) -> np.ndarray:
    """n inputs (INPUTS layout) as the controller forms them: errors of metres and m/s, z, b1, b2
    of 0.5, R uniform on SO(3), R_d tilted at most 0.5 rad, q1 a quaternion of R R0^T (either
    sign, as the lifting's memory may choose), h = +-1."""
    x = rng.normal(size=(n, NX))
    for name, scale in (("p0", 2.0), ("v0", 1.5), ("z", 0.5), ("b1", 0.5), ("b2", 0.5),
                        ("w", 2.0)):
        x[:, X[name]] *= scale
    for row in x:
        row[X["R"]] = random_rotation(rng).ravel()
        row[X["R_d"]] = euler_zyx_to_matrix(rng.uniform(-np.pi, np.pi),
                                            *rng.uniform(-0.5, 0.5, size=2)).ravel()
    r1 = np.empty((n, NR1))
    kernel.attitude(x, g, r1)
    sign = rng.choice([-1.0, 1.0], size=n)
    x[:, X["q1"]] = [s * quat_from_rotation(r.reshape(3, 3)) for s, r in zip(sign, r1, strict=True)]
    x[:, X["h"].start] = rng.choice([-1.0, 1.0], size=n)
    return x


def _relative_difference(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max(1, max |b|) over the output fields, the worst field."""
    return max(float(np.max(np.abs(a[sl] - b[sl])) / max(1.0, float(np.max(np.abs(b[sl])))))
               for sl in Y.values())


def _agreement(rng: np.random.Generator) -> tuple[float, int]:
    """(worst relative difference JAX vs CasADi, number of inputs) over both levels, lag
    compensation off and on, JAX's single and batched flow and its attitude."""
    worst, count = 0.0, 0
    for level in LEVELS:
        kernel, law = load_kernel(level), jax_law(level)
        for lag in (False, True):
            g = _gains(level, lag)
            x = _random_inputs(rng, N_CHECK, kernel, g)
            r1, y = np.empty((N_CHECK, NR1)), np.empty((N_CHECK, NY))
            kernel.attitude(x, g, r1)
            kernel.flow(x, g, y)
            y_batch = np.asarray(law.flow_batch(x, g))
            for i in range(N_CHECK):
                r1_jax = np.asarray(law.attitude(x[i], g))
                worst = max(worst, _relative_difference(np.asarray(law.flow(x[i], g)), y[i]),
                            _relative_difference(y_batch[i], y[i]),
                            float(np.max(np.abs(r1_jax - r1[i]))))
            count += N_CHECK
    return worst, count


def _call_times_us(call: Callable[[], object], n: int) -> np.ndarray:
    """Wall time of each of n calls [us], after WARMUP untimed ones."""
    for _ in range(WARMUP):
        call()
    out = np.empty(n)
    clock = time.perf_counter
    for i in range(n):
        start = clock()
        call()
        out[i] = clock() - start
    return out * 1e6


def _median_p99(name: str, dt: np.ndarray) -> list[Row]:
    return [(f"{name}: median", float(np.median(dt)), "us"),
            (f"{name}: p99", float(np.percentile(dt, 99)), "us")]


def _single(level: str, kernel: Kernel, law: JaxLaw, x: np.ndarray,
            g: np.ndarray) -> list[Row]:
    """One evaluation per call, CasADi (bound, checked) and JAX (numpy in and out)."""
    y = np.empty(NY)
    g_jax = jnp.asarray(g)  # the gains stay put, as in LawEvaluator's bound buffers
    return (_median_p99(f"one flow, {level}, CasADi bind_flow",
                        _call_times_us(kernel.bind_flow(x, g, y), N_CASADI))
            + _median_p99(f"one flow, {level}, CasADi kernel.flow",
                          _call_times_us(lambda: kernel.flow(x, g, y), N_CASADI))
            + _median_p99(f"one flow, {level}, JAX jit",
                          _call_times_us(lambda: np.asarray(law.flow(x, g_jax)), N_JAX)))


def _jax_dispatch_floor(g: np.ndarray) -> list[Row]:
    """A jitted function that only slices its input, called as the law is: JAX's per-call cost
    without the law."""
    slice_x = jax.jit(lambda x, g: x[:NY] * g[0])
    x, g_jax = np.zeros(NX), jnp.asarray(g)
    return _median_p99("one call, JAX jit of a trivial function (dispatch floor)",
                       _call_times_us(lambda: np.asarray(slice_x(x, g_jax)), N_JAX))


def _batch(level: str, kernel: Kernel, law: JaxLaw, x: np.ndarray, g: np.ndarray) -> list[Row]:
    """Evaluations per second in batches of N_BATCH (median batch time)."""
    y = np.empty((N_BATCH, NY))
    g_jax = jnp.asarray(g)
    rows = []
    for name, call in (("CasADi batch call", lambda: kernel.flow(x, g, y)),
                       ("JAX vmap + jit", lambda: np.asarray(law.flow_batch(x, g_jax)))):
        dt = np.median(_call_times_us(call, BATCH_REPEATS)) * 1e-6
        rows.append((f"batch of {N_BATCH}, {level}, {name}", N_BATCH / dt / 1e3,
                     "k evaluations/s"))
    return rows


def _fresh_seconds(script: str, cache_home: bool = False) -> float:
    """Median over FRESH_RUNS fresh interpreters of the seconds ``script`` prints; with
    ``cache_home`` each run gets an empty XDG_CACHE_HOME (no compiled kernel)."""
    out = []
    for _ in range(FRESH_RUNS):
        with tempfile.TemporaryDirectory() as tmp:
            env = dict(os.environ)
            if cache_home:
                env["XDG_CACHE_HOME"] = tmp
            proc = subprocess.run([sys.executable, "-c", script], cwd=ROOT, env=env,
                                  capture_output=True, text=True, check=True)
        out.append(float(proc.stdout.split()[-1]))
    return float(np.median(out))


def _cold_start(x: np.ndarray, g: np.ndarray) -> list[Row]:
    """Time to the first full-level evaluation in a fresh process, and each library's import."""
    fill = {"x": x.tolist(), "g": g.tolist()}
    return [
        ("first flow, fresh process, CasADi, kernel cache warm",
         1e3 * _fresh_seconds(_FIRST_CASADI.format(**fill)), "ms"),
        ("first flow, fresh process, CasADi, cache cold (C built)",
         1e3 * _fresh_seconds(_FIRST_CASADI.format(**fill), cache_home=True), "ms"),
        ("first flow, fresh process, JAX (import, trace, jit)",
         1e3 * _fresh_seconds(_FIRST_JAX.format(**fill)), "ms"),
        ("import casadi", 1e3 * _fresh_seconds(_IMPORT.format(module="casadi")), "ms"),
        ("import jax", 1e3 * _fresh_seconds(_IMPORT.format(module="jax")), "ms"),
    ]


def _installed_mb(packages: tuple[str, ...]) -> tuple[str, float]:
    """(the packages found, joined by +; their size on disk [MB], du -sk)."""
    found, kb = [], 0
    for name in packages:
        spec = importlib.util.find_spec(name)
        if spec is None or not spec.submodule_search_locations:
            continue
        found.append(name)
        for location in spec.submodule_search_locations:
            du = subprocess.run(["du", "-sk", location], capture_output=True, text=True,
                                check=True)
            kb += int(du.stdout.split()[0])
    return " + ".join(found), kb / 1024


def run() -> list[Row]:
    rng = np.random.default_rng(7)
    worst, count = _agreement(rng)
    if worst > TOL:
        raise AssertionError(f"JAX and CasADi differ by {worst:.2e} relative (bound {TOL:.0e})")
    rows: list[Row] = [(f"JAX vs CasADi, max relative difference ({count} inputs)",
                        worst / 1e-15, "x 1e-15 (bound 1e-9)")]
    for level in LEVELS:
        kernel, law, g = load_kernel(level), jax_law(level), _gains(level)
        x = _random_inputs(rng, N_BATCH, kernel, g)
        rows += _single(level, kernel, law, x[0].copy(), g)
        rows += _batch(level, kernel, law, x, g)
    rows += _jax_dispatch_floor(_gains("full"))
    full_x = _random_inputs(rng, 1, load_kernel("full"), _gains("full"))[0]
    rows += _cold_start(full_x, _gains("full"))
    for label, packages in LIBRARIES.items():
        found, mb = _installed_mb(packages)
        rows.append((f"installed size, {label}: {found}", mb, "MB"))
    rows += [(f"CasADi kernel, {name}", value, unit) for name, value, unit, *_
             in bench_controller.run() if name.endswith("median")]
    return rows


def title() -> str:
    """The table's title: the two libraries' versions."""
    return (f"AD backends on the law: CasADi {importlib.metadata.version('casadi')} (C, ctypes) "
            f"vs JAX {jax.__version__} (jit, float64)")


if __name__ == "__main__":
    print_table(run(), title())
