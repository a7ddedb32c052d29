"""N flights' Kalman filters (:mod:`gcs_hybrid.estimation.kalman`) in one table, updated by one
compiled call for all the frames fused at once.

:func:`build_update` is :func:`~gcs_hybrid.estimation.kalman.kf_update` of one filter traced by
CasADi (the white-jerk transition over the time to the capture, then the fusion of the measured
position), generated as C with a small driver (:data:`_DRIVER`) that runs it on the rows of the
table named by an index array, in place; it loops and copies only. :class:`BatchFilters` keeps
the table (a filter a row: :data:`ROW`) with :class:`~gcs_hybrid.estimation.kalman.KalmanState`
views of it; where nothing compiles it updates with the NumPy :func:`kf_update`, which stays the
oracle the compiled one is tested against (``tests/test_compiled_kalman.py``).
"""

from __future__ import annotations

import ctypes
from functools import cache
from typing import Any

import numpy as np

from gcs_hybrid.control.kernel import field_slices
from gcs_hybrid.control.kernel_cache import c_entry, compiled_library
from gcs_hybrid.estimation.kalman import EstimatorArrays, KalmanState, kf_init, kf_update

#: A filter: its time [s], the state x (rows p, v, a by columns x, y, z; row-major) and the
#: covariance (row-major).
ROW = (("t", 1), ("x", 9), ("cov", 9))
#: A measurement: capture time [s], position [m, NED]; then the filter's jerk density
#: [(m/s^3)^2 / Hz] and position noise [m].
MEASUREMENT = (("t", 1), ("position", 3), ("jerk_psd", 1), ("position_noise_m", 1))
Z, M = field_slices(ROW), field_slices(MEASUREMENT)
NZ, NM = Z["cov"].stop, M["position_noise_m"].stop

#: The driver, after the generated ``kalman_update`` (its sizes in front, by :func:`_library`).
_DRIVER = """
/* kf_update of filters rows[i] (rows of filters (N, NZ)) with the frame meas (n, 4): capture
   time, position; par (N, 2): jerk density, position noise. 1 if a capture is before its
   filter's time (then nothing changed), 2 if a step fails. */
int kalman_update_rows(int n, const long long* rows, const casadi_real* meas,
                       const casadi_real* par, casadi_real* filters) {
  const casadi_real* arg[2]; casadi_real* res[1];
  casadi_int iw[KF_SZ_IW + 1]; casadi_real w[KF_SZ_W + 1];
  casadi_real m[KF_NM], out[KF_NZ];
  int i, j;
  arg[1] = m; res[0] = out;
  for (i = 0; i < n; ++i)
    if (meas[(long)i * 4] < filters[(long)rows[i] * KF_NZ]) return 1;
  for (i = 0; i < n; ++i) {
    casadi_real* z = filters + (long)rows[i] * KF_NZ;
    for (j = 0; j < 4; ++j) m[j] = meas[(long)i * 4 + j];
    m[4] = par[(long)rows[i] * 2]; m[5] = par[(long)rows[i] * 2 + 1];
    arg[0] = z;
    if (kalman_update(arg, res, iw, w, 0)) return 2;
    for (j = 0; j < KF_NZ; ++j) z[j] = out[j];
  }
  return 0;
}
"""


def build_update(ca: Any) -> Any:
    """``kalman_update(z, m) -> z'``: :func:`kf_update` of the filter ``z`` (:data:`ROW`) with
    the measurement ``m`` (:data:`MEASUREMENT`)."""
    z, m = ca.SX.sym("z", NZ), ca.SX.sym("m", NM)
    x, cov = ca.reshape(z[Z["x"]], 3, 3).T, ca.reshape(z[Z["cov"]], 3, 3).T
    t_c, position, q, r = m[0], m[M["position"]], m[M["jerk_psd"]], m[M["position_noise_m"]]
    dt = t_c - z[0]
    d2 = dt * dt
    d3, d4, d5 = d2 * dt, d2 * d2, d2 * d2 * dt
    F = ca.SX.eye(3)
    F[0, 1] = F[1, 2] = dt
    F[0, 2] = 0.5 * d2
    Q = q * ca.vertcat(ca.horzcat(d5 / 20, d4 / 8, d3 / 6), ca.horzcat(d4 / 8, d3 / 3, d2 / 2),
                       ca.horzcat(d3 / 6, d2 / 2, dt))
    x1, c1 = F @ x, F @ cov @ F.T + Q
    gain = c1[:, 0] / (c1[0, 0] + r * r)
    x2 = x1 + gain @ (position.T - x1[0, :])
    c2 = c1 - gain @ c1[0, :]
    c3 = 0.5 * (c2 + c2.T)
    out = ca.vertcat(t_c, ca.reshape(x2.T, 9, 1), ca.reshape(c3.T, 9, 1))
    return ca.Function("kalman_update", [z, m], [out])


@cache
def load_kalman_update() -> Any | None:
    """The compiled ``kalman_update_rows(n, rows, meas, par, filters)`` (a ctypes function), or
    None where nothing compiles (:func:`kf_update` then runs)."""
    import casadi as ca

    f = build_update(ca)
    sizes = (f"#define KF_SZ_IW {f.sz_iw()}\n#define KF_SZ_W {f.sz_w()}\n"
             f"#define KF_NZ {NZ}\n#define KF_NM {NM}\n")
    return c_entry(compiled_library("kalman", [f], sizes + _DRIVER), "kalman_update_rows",
                   ctypes.c_int, *[ctypes.c_void_p] * 4)


class BatchFilters:
    """The filters of N flights with parameters ``est``, rows of :attr:`table` (N, NZ);
    :attr:`state` is a :class:`KalmanState` of views of it (t (N,), x, cov (N, 3, 3)). Updates
    compiled (:func:`load_kalman_update`) where it can be and ``compiled`` is true."""

    def __init__(self, est: EstimatorArrays, compiled: bool = True) -> None:
        n = len(est.jerk_psd)
        self.est = est
        self.table = np.zeros((n, NZ))
        self.state = KalmanState(self.table[:, 0], self.table[:, Z["x"]].reshape(n, 3, 3),
                                 self.table[:, Z["cov"]].reshape(n, 3, 3))
        self._par = np.ascontiguousarray(np.column_stack((est.jerk_psd, est.position_noise_m)),
                                         dtype=float)
        self._fn: Any | None = load_kalman_update() if compiled else None

    @property
    def compiled(self) -> bool:
        return self._fn is not None

    def start(self, rows: np.ndarray, t: np.ndarray, position: np.ndarray) -> None:
        """:func:`kf_init` of filters ``rows`` at capture times ``t`` (M,) [s] on the measured
        ``position`` (M, 3) [m, NED]."""
        s = kf_init(t, position, self.est.take(rows))
        self.state.t[rows], self.state.x[rows], self.state.cov[rows] = s.t, s.x, s.cov

    def update(self, rows: np.ndarray, t: np.ndarray, position: np.ndarray) -> None:
        """:func:`kf_update` of filters ``rows`` (distinct) with the positions (M, 3) [m, NED]
        captured at ``t`` (M,) [s]; a ValueError names a capture before its filter's time."""
        if self._fn is None:
            st = self.state
            s = kf_update(KalmanState(st.t[rows], st.x[rows], st.cov[rows]), t, position,
                          self.est.take(rows))
            st.t[rows], st.x[rows], st.cov[rows] = s.t, s.x, s.cov
            return
        rows = np.ascontiguousarray(rows, dtype=np.int64)
        meas = np.empty((len(rows), 4))
        meas[:, 0], meas[:, 1:] = t, position
        code = self._fn(len(rows), rows.ctypes.data, meas.ctypes.data, self._par.ctypes.data,
                        self.table.ctypes.data)
        if code == 1:
            late = rows[t < self.state.t[rows]]
            raise ValueError(f"t: expected capture times >= the filters' times, got one "
                             f"before for flight(s) {late.tolist()}")
        if code:
            raise RuntimeError("the compiled Kalman update failed")
