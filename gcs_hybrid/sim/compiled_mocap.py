"""The emulated mocap's measurement (:func:`gcs_hybrid.sim.mocap.measure` of the pivot) compiled,
for the batched simulator: one C call measures every flight captured at once from its true
quaternion.

:func:`build_measure` traces, by CasADi, what :class:`~gcs_hybrid.sim.mocap.MocapBatch` computes
per frame in NumPy: R(q) (eq. 2), the pivot ``pivot_height_m`` above the centre along the body's
up axis, the position noise sigma_p n[:3] per NED axis and the attitude noise R exp(S(sigma_a
n[3:])) (Rodrigues, exact near 0). A small driver (:data:`_DRIVER`) runs it on the captured rows,
reading each one's six normals from the batch's block of draws; it loops and copies only. The
NumPy path stays the oracle (``tests/test_compiled_mocap.py``) and the fallback where nothing
compiles (:func:`load_measure` is None).
"""

from __future__ import annotations

import ctypes
from functools import cache
from typing import Any

from gcs_hybrid.control.kernel_cache import c_entry, compiled_library
from gcs_hybrid.estimation.compiled_prediction import exp_skew

#: A frame's inputs: the true attitude q (4, scalar first, body FRD -> NED), position [m, NED],
#: the six normals, then the flight's pivot height [m], position sigma [m], attitude sigma [rad].
NIN, NPAR = 4 + 3 + 6, 3
#: A frame's output: the measured position [m, NED] and rotation (row-major, body -> NED).
NOUT = 12

_DRIVER = """
/* measure_frame of n frames: q (n, 4), p (n, 3) the true poses; frame i's normals at
   normal + (rows[i] * block + slots[i]) * 6, its flight's pivot, sigmas at par + rows[i] * 3;
   out (n, 12). 1 if a step fails. */
int measure_rows(int n, const long long* rows, const long long* slots, const casadi_real* q,
                 const casadi_real* p, const casadi_real* normal, int block,
                 const casadi_real* par, casadi_real* out) {
  const casadi_real* arg[2]; casadi_real* res[1];
  casadi_int iw[MOCAP_SZ_IW + 1]; casadi_real w[MOCAP_SZ_W + 1];
  casadi_real in[MOCAP_NIN];
  int i, j;
  for (i = 0; i < n; ++i) {
    const casadi_real* nz = normal + ((long)rows[i] * block + slots[i]) * 6;
    for (j = 0; j < 4; ++j) in[j] = q[(long)i * 4 + j];
    for (j = 0; j < 3; ++j) in[4 + j] = p[(long)i * 3 + j];
    for (j = 0; j < 6; ++j) in[7 + j] = nz[j];
    arg[0] = in; arg[1] = par + (long)rows[i] * 3; res[0] = out + (long)i * 12;
    if (measure_frame(arg, res, iw, w, 0)) return 1;
  }
  return 0;
}
"""


def build_measure(ca: Any) -> Any:
    """``measure_frame(x, par) -> (position, rotation)``: the frame of the true pose ``x``
    (q, p, normals) with the flight's ``par`` (pivot height, sigma_p, sigma_a)."""
    x, par = ca.SX.sym("x", NIN), ca.SX.sym("par", NPAR)
    q, p, noise = x[0:4], x[4:7], x[7:13]
    pivot_m, pos_sigma, att_sigma = par[0], par[1], par[2]
    s = ca.skew(q[1:4])
    R = ca.SX.eye(3) + 2.0 * q[0] * s + 2.0 * (s @ s)  # eq. (2)
    position = p - pivot_m * R[:, 2] + pos_sigma * noise[0:3]
    rotation = R @ exp_skew(ca, att_sigma * noise[3:6])  # R exp(S(dtheta))
    return ca.Function("measure_frame", [x, par],
                       [ca.vertcat(position, ca.reshape(rotation.T, 9, 1))])


@cache
def load_measure() -> Any | None:
    """The compiled ``measure_rows(n, rows, slots, q, p, normal, block, par, out)`` (a ctypes
    function), or None where nothing compiles."""
    import casadi as ca

    f = build_measure(ca)
    sizes = (f"#define MOCAP_SZ_IW {f.sz_iw()}\n#define MOCAP_SZ_W {f.sz_w()}\n"
             f"#define MOCAP_NIN {NIN}\n")
    v = ctypes.c_void_p
    return c_entry(compiled_library("mocap", [f], sizes + _DRIVER), "measure_rows", ctypes.c_int,
                   v, v, v, v, v, ctypes.c_int, v, v)
