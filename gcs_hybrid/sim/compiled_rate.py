"""The rate plant's physics step compiled, for chunks of many steps and batches of many flights.

:func:`~gcs_hybrid.sim.rate_step.rate_step` (the lags' exact solution, eq. (4c) by two-term
Magnus, eq. (4b) by Simpson) is written once on components: the plant runs it on floats for a
one-step chunk, and here CasADi traces it on symbols, generates it as C with a batched entry
point stepping N flights through a chunk of m steps, and compiles it (cached:
:mod:`gcs_hybrid.control.kernel_cache`): one ctypes call a chunk, where NumPy took some 60 array
operations and a Python loop over the steps. The numbers equal the NumPy
chunk's to round-off (``tests/test_compiled_rate.py``). Where nothing can be compiled
:func:`load_rate_step` is None and the plant integrates its chunks on NumPy.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from functools import cache

import numpy as np

from gcs_hybrid.control.kernel_cache import compiled_library
from gcs_hybrid.sim.rate_step import StepFunctions, rate_step, step_coefficients

#: The state x of one flight: q (4, scalar first), w (3) [rad/s FRD], v (3) [m/s NED], p (3) [m],
#: thrust (1) [N].
NX = 14
X_Q, X_W, X_V, X_P, X_T = slice(0, 4), slice(4, 7), slice(7, 10), slice(10, 13), 13
#: The step's inputs g: the body-rate command (3) [rad/s FRD], the thrust command (1) [N], h [s],
#: the six step coefficients of :func:`rate_step`, thrust efficiency / mass [1/kg], g e3 + b (3)
#: [m/s^2 NED].
NG = 15
G_RATES, G_THRUST, G_H, G_ACCEL, G_GRAVITY = slice(0, 3), 3, 4, 11, slice(12, 15)

#: Per step of a chunk: h [s] and the six step coefficients.
NS = 7

#: A chunk in C: m steps of each of n flights, flight after flight (each flight's steps in a row
#: of the cache), on the generated step; written by hand as the batch wrapper of
#: :mod:`gcs_hybrid.control.kernel` is, since CasADi maps a function over a fixed count only.
_CHUNK = """
/* nodes (n, m + 1, NX): row 0 of each flight its start x (n, NX), row k + 1 after step k of
   h and coefficients s[i * ss + k * NS ...] (ss: 0 when the flights share them); g (n, NG)
   holds each flight's command, efficiency and gravity, its step slots are overwritten. */
int rate_step_chunk(int n, int m, const casadi_real* x, casadi_real* g, const casadi_real* s,
                    int ss, casadi_real* nodes) {
  const casadi_real* arg[2]; casadi_real* res[1];
  casadi_int iw[RATE_SZ_IW + 1]; casadi_real w[RATE_SZ_W + 1]; int i, k, j;
  for (i = 0; i < n; ++i) {
    casadi_real* node = nodes + (long)i * (m + 1) * RATE_NX;
    casadi_real* gi = g + (long)i * RATE_NG;
    for (j = 0; j < RATE_NX; ++j) node[j] = x[(long)i * RATE_NX + j];
    for (k = 0; k < m; ++k) {
      const casadi_real* sk = s + (long)i * ss + (long)k * RATE_NS;
      for (j = 0; j < RATE_NS; ++j) gi[RATE_G_STEP + j] = sk[j];
      arg[0] = node + (long)k * RATE_NX; arg[1] = gi; res[0] = node + (long)(k + 1) * RATE_NX;
      if (rate_step(arg, res, iw, w, 0)) return 1;
    }
  }
  return 0;
}
"""

#: chunk(x, g, s, nodes): see :func:`chunk_nodes`.
Chunk = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], None]


def build_step() -> object:
    """The CasADi function ``rate_step(x, g) -> x'`` of :func:`rate_step`."""
    import casadi as ca

    x, g = ca.SX.sym("x", NX), ca.SX.sym("g", NG)
    q, w, v, p = ([x[i] for i in range(a, b)] for a, b in ((0, 4), (4, 7), (7, 10), (10, 13)))
    q, w, v, p, thrust = rate_step(
        q, w, v, p, x[X_T], [g[i] for i in range(3)], g[G_THRUST], g[G_H],
        [g[i] for i in range(5, 11)], g[G_ACCEL], [g[i] for i in range(12, 15)],
        StepFunctions(ca.sqrt, ca.sin, ca.cos, ca.fmax))
    return ca.Function("rate_step", [x, g], [ca.vertcat(*q, *w, *v, *p, thrust)])


@cache
def load_rate_step() -> Chunk | None:
    """:func:`chunk_nodes`'s compiled chunk, or None where none can be compiled."""
    f = build_step()
    sizes = (f"#define RATE_SZ_IW {f.sz_iw()}\n#define RATE_SZ_W {f.sz_w()}\n"
             f"#define RATE_NX {NX}\n#define RATE_NG {NG}\n#define RATE_NS {NS}\n"
             f"#define RATE_G_STEP {G_H}\n")
    lib = compiled_library("rate_step", [f], sizes + _CHUNK)
    if lib is None:
        return None
    fn = lib.rate_step_chunk
    fn.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p,
                   ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p]
    fn.restype = ctypes.c_int

    def chunk(x: np.ndarray, g: np.ndarray, s: np.ndarray, nodes: np.ndarray) -> None:
        n, m = x.shape[0], nodes.shape[1] - 1
        for name, a, shape in (("x", x, (n, NX)), ("g", g, (n, NG)),
                               ("nodes", nodes, (n, m + 1, NX))):
            if a.dtype != np.float64 or not a.flags.c_contiguous or a.shape != shape:
                raise ValueError(f"rate chunk buffer {name}: expected C-contiguous float64 "
                                 f"{shape}, got {a.dtype} {a.shape}")
        shared = s.ndim == 2
        if s.dtype != np.float64 or not s.flags.c_contiguous or s.shape[-2:] != (m, NS) or (
                not shared and s.shape[0] != n):
            raise ValueError(f"rate chunk buffer s: expected C-contiguous float64 ({m}, {NS}) "
                             f"or ({n}, {m}, {NS}), got {s.dtype} {s.shape}")
        if fn(n, m, x.ctypes.data, g.ctypes.data, s.ctypes.data, 0 if shared else m * NS,
              nodes.ctypes.data):
            raise RuntimeError("the rate plant's compiled step failed")

    return chunk


def step_table(hs: np.ndarray, lam: float) -> np.ndarray:
    """A chunk's per-step inputs (len(hs), NS) for the lag ``lam`` [rad/s]: each step's h [s]
    and its :func:`step_coefficients`."""
    return np.array([(h, *step_coefficients(h, lam)) for h in hs.tolist()])


def flight_nodes(chunk: Chunk, state: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                             float], command: tuple[list[float], float],
                 accel_per_N: float, gravity: np.ndarray, table: np.ndarray) -> np.ndarray:
    """:func:`chunk_nodes` of one flight: from its ``state`` (q, w [rad/s], v [m/s], p [m],
    thrust [N]) under ``command`` (body rates [rad/s FRD], thrust [N]), with ``gravity`` g e3 +
    b [m/s^2 NED] and the steps ``table`` (m, NS); the nodes (m + 1, NX)."""
    q, w, v, p, thrust = state
    x = np.concatenate((q, w, v, p, (thrust,)))[None, :]
    g = np.empty((1, NG))
    g[0, G_RATES], g[0, G_THRUST] = command
    g[0, G_ACCEL], g[0, G_GRAVITY] = accel_per_N, gravity
    return chunk_nodes(chunk, x, g, table)[0]


def chunk_nodes(chunk: Chunk, x: np.ndarray, g: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The nodes (n, m + 1, NX) of the flights of ``x`` (n, NX) through the m steps of ``s``
    ((m, NS) shared, or (n, m, NS) per flight: :func:`step_table`) under the inputs ``g``
    (n, NG; the command, efficiency and gravity filled in): row 0 the start, row k + 1 the state
    after step k (free flight: no floor, no disturbance step)."""
    nodes = np.empty((len(x), s.shape[-2] + 1, NX))
    chunk(x, g, s, nodes)
    return nodes
