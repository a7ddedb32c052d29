"""The latency compensation (:func:`gcs_hybrid.estimation.prediction.predict`) as one compiled
call on a ring of commands.

The arithmetic of a step is one CasADi function, generated as C (:func:`build_step`): the
actuator propagated to the step's middle, then one midpoint step of eqs. (4a)-(4c). Around it a
small C driver (:data:`DRIVER`) does what :func:`~gcs_hybrid.estimation.prediction.predict`
does in Python, in the same order: the knots (the start, the end and the command times strictly
between, sorted, each once), ``ceil(length / max_step - STEP_COUNT_TOL)`` equal steps per
interval, the command in force at each step's middle (the newest one appended at or before it,
else the oldest one as it is) and the actuator at the end. It loops and compares only: no
arithmetic of the model.

The ring (:class:`~gcs_hybrid.estimation.command_history.CommandHistory`'s table) holds a
command a row: :data:`ENTRY`. Inputs ``x``: :data:`INPUTS`; gains ``g``: :data:`GAINS`; output:
:data:`OUTPUTS`. The Python :func:`~gcs_hybrid.estimation.prediction.predict` stays as the
reference it is tested against (``tests/test_compiled_prediction.py``) and as the path where
nothing compiles.
"""

from __future__ import annotations

import ctypes
from functools import cache
from typing import Any

import numpy as np

from gcs_hybrid.control.kernel import field_slices
from gcs_hybrid.control.kernel_cache import c_entry, compiled_library
from gcs_hybrid.estimation.prediction import STEP_COUNT_TOL

#: A command of the ring: its time [s], the modelled thrust [N] and body rate [rad/s FRD]
#: then, and the (clipped) command in force from then on (as
#: :class:`~gcs_hybrid.estimation.actuator_model.ActuatorState`).
ENTRY = (("t", 1), ("thrust", 1), ("rates", 3), ("thrust_cmd", 1), ("rates_cmd", 3))
#: One prediction: the state at ``t_from`` (p [m], v [m/s] NED, R row-major body -> NED), the
#: times [s], the longest step [s], and where the ring's commands are (the oldest's row, how many).
INPUTS = (("p", 3), ("v", 3), ("R", 9), ("t_from", 1), ("t_to", 1), ("max_step", 1),
          ("first", 1), ("count", 1))
GAINS = (("lam", 1), ("mass", 1), ("grav", 1))
#: The state at ``t_to`` and the actuator's body rate [rad/s FRD] and thrust [N] there.
OUTPUTS = (("p", 3), ("v", 3), ("R", 9), ("rates", 3), ("thrust", 1))
#: One step's inputs: the state, the step [s], the time from the command to the step's middle
#: [s], whether the command is taken as it is (1.0: the middle is before every command), the
#: command's fields after its time.
STEP_INPUTS = (("p", 3), ("v", 3), ("R", 9), ("dt", 1), ("tau", 1), ("early", 1),
               ("thrust", 1), ("rates", 3), ("thrust_cmd", 1), ("rates_cmd", 3))

E, X, G, Y, S = (field_slices(f) for f in (ENTRY, INPUTS, GAINS, OUTPUTS, STEP_INPUTS))
NE, NX, NG = E["rates_cmd"].stop, X["count"].stop, G["grav"].stop
NY, NS = Y["thrust"].stop, S["rates_cmd"].stop
_STATE = S["R"].stop  # p, v, R: the part of a step's input its output carries on
_T_FROM, _T_TO, _MAX_STEP, _FIRST, _COUNT = (X[n].start for n in ("t_from", "t_to", "max_step",
                                                                  "first", "count"))

#: The driver, after the generated ``predict_step`` (its sizes filled in by :func:`_driver`).
DRIVER = """
#include <math.h>
#define NE %(NE)d
#define NS %(NS)d
#define STATE %(STATE)d
/* The command in force at time t: the newest one appended at or before t, else the oldest. */
static void command_at(const casadi_real* ring, int size, int first, int count, casadi_real t,
                       casadi_real* step) {
  const casadi_real* e = ring + (long)first * NE;
  int k;
  step[%(TAU)d] = 0.0; step[%(EARLY)d] = 1.0;
  for (k = count - 1; k >= 0; --k) {
    const casadi_real* c = ring + (long)((first + k) %% size) * NE;
    if (c[0] <= t) { e = c; step[%(TAU)d] = t - c[0]; step[%(EARLY)d] = 0.0; break; }
  }
  for (k = 1; k < NE; ++k) step[%(CMD)d + k - 1] = e[k];
}
/* predict(): x as INPUTS, out as OUTPUTS; 1 without commands. */
int predict_ring(const casadi_real* x, const casadi_real* g, const casadi_real* ring, int size,
                 casadi_real* out) {
  const casadi_real* arg[2]; casadi_real* res[1];
  casadi_int iw[%(SZ_IW)d + 1]; casadi_real w[%(SZ_W)d + 1];
  casadi_real step[NS], next[%(NY)d];
  int first = (int)x[%(FIRST)d], count = (int)x[%(COUNT)d], nk = 0, i, j, k;
  casadi_real t_from = x[%(T_FROM)d], t_to = x[%(T_TO)d], max_step = x[%(MAX_STEP)d];
  casadi_real knots[count + 2];
  if (count < 1) return 1;
  knots[nk++] = t_from;
  if (t_to != t_from) knots[nk++] = t_to;
  for (k = 0; k < count; ++k) {
    casadi_real t = ring[(long)((first + k) %% size) * NE];
    int seen = 0;
    if (!(t_from < t && t < t_to)) continue;
    for (j = 0; j < nk; ++j) seen |= knots[j] == t;
    if (!seen) knots[nk++] = t;
  }
  for (j = 1; j < nk; ++j) {  /* insertion sort: a handful of knots */
    casadi_real t = knots[j];
    for (i = j; i > 0 && knots[i - 1] > t; --i) knots[i] = knots[i - 1];
    knots[i] = t;
  }
  for (k = 0; k < STATE; ++k) step[k] = x[k];
  arg[0] = step; arg[1] = g; res[0] = next;
  for (j = 0; j + 1 < nk; ++j) {
    casadi_real t0 = knots[j], t1 = knots[j + 1], dt;
    casadi_real steps = ceil((t1 - t0) / max_step - %(STEP_TOL)r);
    long n = steps > 1.0 ? (long)steps : 1, s;
    dt = (t1 - t0) / n;
    for (s = 0; s < n; ++s) {
      casadi_real t = t0 + s * dt;
      command_at(ring, size, first, count, t + 0.5 * dt, step);
      step[%(DT)d] = dt;
      if (predict_step(arg, res, iw, w, 0)) return 2;
      for (k = 0; k < STATE; ++k) step[k] = next[k];
    }
  }
  command_at(ring, size, first, count, t_to, step);
  step[%(DT)d] = 0.0;
  if (predict_step(arg, res, iw, w, 0)) return 2;
  for (k = 0; k < STATE; ++k) out[k] = step[k];
  for (k = STATE; k < %(NY)d; ++k) out[k] = next[k];
  return 0;
}
/* predict_ring() of n flights: x (n, NX) and out (n, NY) a row each, flight i on the ring of
   size rows at rings + rows[i] * size * NE with the gains g + rows[i] * NG; the first failure's
   code, else 0. */
int predict_rings(int n, const casadi_real* x, const casadi_real* g, const casadi_real* rings,
                  int size, const long long* rows, casadi_real* out) {
  int i, code;
  for (i = 0; i < n; ++i) {
    code = predict_ring(x + (long)i * %(NX)d, g + (long)rows[i] * %(NG)d,
                        rings + (long)rows[i] * size * NE, size, out + (long)i * %(NY)d);
    if (code) return code;
  }
  return 0;
}
"""


def _driver(f: Any) -> str:
    return DRIVER % {
        "NE": NE, "NS": NS, "NY": NY, "NX": NX, "NG": NG, "STATE": _STATE, "SZ_IW": f.sz_iw(),
        "SZ_W": f.sz_w(),
        "TAU": S["tau"].start, "EARLY": S["early"].start, "CMD": S["thrust"].start,
        "DT": S["dt"].start, "FIRST": X["first"].start, "COUNT": X["count"].start,
        "T_FROM": X["t_from"].start, "T_TO": X["t_to"].start, "MAX_STEP": X["max_step"].start,
        "STEP_TOL": STEP_COUNT_TOL}


def exp_skew(ca: Any, u: Any) -> Any:
    """exp(S(u)) of a CasADi 3-vector ``u`` [rad]: Rodrigues' formula, its Taylor terms near 0
    (as :func:`gcs_hybrid.rotations.rotation_from_vector`)."""
    th2 = ca.dot(u, u)
    small = th2 < 1e-12
    safe = ca.if_else(small, 1.0, th2)
    th = ca.sqrt(safe)
    a = ca.if_else(small, 1.0 - th2 / 6.0, ca.sin(th) / th)
    b = ca.if_else(small, 0.5 - th2 / 24.0, (1.0 - ca.cos(th)) / safe)
    S_u = ca.skew(u)
    return ca.SX.eye(3) + a * S_u + b * (S_u @ S_u)


def build_step(ca: Any) -> Any:
    """``predict_step(s, g) -> (p, v, R, rates, thrust)``: the actuator at the step's middle
    (the command's response x_cmd + (x - x_cmd) exp(-lam tau), or the command's fields as they
    are if ``early``), then one step of ``dt`` of eqs. (4a)-(4c): the rotation by the exact
    exponential of the middle rate, thrust along -R e3 at the middle attitude."""
    s_in, g = ca.SX.sym("s", NS), ca.SX.sym("g", NG)
    s = {name: s_in[sl] for name, sl in S.items()}
    lam, mass, grav = g[0], g[1], g[2]
    decay = ca.exp(-lam * s["tau"])
    early = s["early"]
    thrust = ca.if_else(early, s["thrust"], s["thrust_cmd"] + (s["thrust"] - s["thrust_cmd"])
                        * decay)
    rates = ca.if_else(early, s["rates"], s["rates_cmd"] + (s["rates"] - s["rates_cmd"]) * decay)
    dt = s["dt"]
    half = exp_skew(ca, 0.5 * dt * rates)
    R = ca.reshape(s["R"], 3, 3).T
    R_mid = R @ half
    acc = -R_mid[:, 2] * thrust / mass + grav * ca.DM([0.0, 0.0, 1.0])  # eq. (4b), no disturbance
    p = s["p"] + dt * s["v"] + 0.5 * dt * dt * acc  # eq. (4a)
    v = s["v"] + dt * acc
    R_end = R_mid @ half  # eq. (4c)
    out = ca.vertcat(p, v, ca.reshape(R_end.T, 9, 1), rates, thrust)
    return ca.Function("predict_step", [s_in, g], [out])


@cache
def _library() -> ctypes.CDLL | None:
    """The compiled step and its drivers, or None where nothing compiles."""
    import casadi as ca

    f = build_step(ca)
    return compiled_library("prediction", [f], _driver(f))


@cache
def load_prediction() -> Any | None:
    """The compiled ``predict_ring`` (a ctypes function), or None where nothing compiles (the
    Python :func:`~gcs_hybrid.estimation.prediction.predict` then runs)."""
    v = ctypes.c_void_p
    return c_entry(_library(), "predict_ring", v, v, v, ctypes.c_int, v)


@cache
def load_batch_prediction() -> Any | None:
    """The compiled ``predict_rings(n, x, g, rings, size, rows, out)`` (a ctypes function: x
    (n, NX), out (n, NY), g (N, NG), rings (N, size, NE), rows (n,) int64 into them), or None
    where nothing compiles (:func:`~gcs_hybrid.estimation.prediction.predict_batch` then runs)."""
    v = ctypes.c_void_p
    return c_entry(_library(), "predict_rings", ctypes.c_int, v, v, v, ctypes.c_int, v, v)


class CompiledPrediction:
    """One prediction's buffers, bound once to a ring of commands (``ring``, (size, NE)
    C-contiguous float64) and the vehicle's lam [rad/s], mass [kg], g [m/s^2]."""

    def __init__(self, fn: Any, ring: np.ndarray, lam: float, mass: float, grav: float) -> None:
        if ring.dtype != np.float64 or not ring.flags.c_contiguous or ring.shape[1:] != (NE,):
            raise ValueError(f"prediction ring: expected C-contiguous float64 rows of {NE}, got "
                             f"{ring.dtype} {ring.shape}")
        self.x, self.out = np.zeros(NX), np.zeros(NY)
        self._state = self.x[:X["R"].stop]
        self._g = np.array([lam, mass, grav], dtype=float)
        self._ring = ring  # kept alive with the pointer below
        args = (self.x.ctypes.data, self._g.ctypes.data, ring.ctypes.data, len(ring),
                self.out.ctypes.data)
        self._run = lambda: fn(*args)
        #: Views of :attr:`out`: the predicted p, v, R (3, 3), and the actuator's rates, thrust.
        self.p, self.v = self.out[Y["p"]], self.out[Y["v"]]
        self.R, self.rates = self.out[Y["R"]].reshape(3, 3), self.out[Y["rates"]]

    @property
    def thrust(self) -> float:
        return float(self.out[Y["thrust"].start])

    def run(self, p: np.ndarray, v: np.ndarray, R: np.ndarray, t_from: float, t_to: float,
            first: int, count: int, max_step: float) -> None:
        """Predict from (p, v, R) at ``t_from`` to ``t_to`` [s] under the ring's ``count``
        commands from row ``first`` (oldest first), into :attr:`out`."""
        x = self.x
        np.concatenate((p, v, R.ravel()), out=self._state)
        x[_T_FROM], x[_T_TO], x[_MAX_STEP], x[_FIRST], x[_COUNT] = (t_from, t_to, max_step, first,
                                                                    count)
        if self._run():
            raise RuntimeError("the compiled prediction failed")
