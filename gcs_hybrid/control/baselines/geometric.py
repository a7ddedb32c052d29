"""Geometric tracking on SE(3) (Lee, Leok, McClamroch, CDC 2010) for the rate-input vehicle.

NED / FRD, thrust f along -R e3 (the paper's convention, and Lee's: m x'' = m g e3 - f R e3).
With e_x = p - p_d, e_v = v - v_d and per-unit-mass gains kx, kv:

    A = -kx e_x - kv e_v - g e3 + p_d'',   f = -m A . R e3,   b3c = -A / |A|,
    b2c = (b3c x b1d) / |b3c x b1d|,   b1c = b2c x b3c,   R_c = [b1c b2c b3c],

b1d = R_d e1 the desired heading. The attitude error e_R = 1/2 vee(R_c^T R - R^T R_c) and Lee's
rate error e_W = W - R^T R_c W_c give, for a vehicle that takes body rates, the rate command
w_cmd = R^T R_c W_c - kR e_R (e_W driven to 0 by the vehicle's own rate loop). W_c =
vee(R_c^T R_c') is exact: R_c' from A' = -kx e_v - kv (x'' - p_d'') + p_d''' with the model
acceleration x'' = g e3 - (f / m) R e3 and b1d' = R_d S(w_d) e1.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gcs_hybrid.config import Config
from gcs_hybrid.control.baselines.batch import BatchBaseline, unit, unit_rate
from gcs_hybrid.reference.trajectory import ReferenceSample
from gcs_hybrid.rotations import E3, vee

_E1 = np.array([1.0, 0.0, 0.0])


def error_eta(Rc: np.ndarray, R: np.ndarray) -> np.ndarray:
    """|eta| of the rotation R_c^T R (n,): cos of half the attitude error angle."""
    trace = np.einsum("nij,nij->n", Rc, R)
    return np.sqrt(np.clip(1.0 + trace, 0.0, None)) / 2.0


def commanded_attitude(A: np.ndarray, A_dot: np.ndarray,
                       ref: ReferenceSample) -> tuple[np.ndarray, np.ndarray]:
    """(R_c, R_c') (n, 3, 3): Lee's commanded attitude from the thrust vector per unit mass A
    (n, 3) [m/s^2 NED], its rate A' and the reference rows (heading b1d = R_d e1)."""
    u, nA = unit(A)
    b3c, b3c_dot = -u, -unit_rate(u, nA, A_dot)
    b1d = ref.R @ _E1
    b1d_dot = np.einsum("nij,nj->ni", ref.R, np.cross(ref.w, _E1))
    C = np.cross(b3c, b1d)
    b2c, nC = unit(C)
    b2c_dot = unit_rate(b2c, nC, np.cross(b3c_dot, b1d) + np.cross(b3c, b1d_dot))
    b1c = np.cross(b2c, b3c)
    b1c_dot = np.cross(b2c_dot, b3c) + np.cross(b2c, b3c_dot)
    return np.stack((b1c, b2c, b3c), axis=-1), np.stack((b1c_dot, b2c_dot, b3c_dot), axis=-1)


class BatchGeometricController(BatchBaseline):
    """Lee's geometric tracking for n flights (gains and vehicle per flight, no state)."""

    def __init__(self, cfgs: Sequence[Config]) -> None:
        super().__init__(len(cfgs))
        self._kx = np.array([c.geometric.kx for c in cfgs])[:, None]
        self._kv = np.array([c.geometric.kv for c in cfgs])[:, None]
        self._kR = np.array([c.geometric.kR for c in cfgs])[:, None]
        self._mass = np.array([c.vehicle.mass_kg for c in cfgs])
        self._grav = np.array([c.vehicle.gravity_m_s2 for c in cfgs])[:, None]

    def _law(self, idx: np.ndarray, dt: np.ndarray, p: np.ndarray, v: np.ndarray,
             R: np.ndarray, w: np.ndarray,
             ref: ReferenceSample) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        kx, kv, g = self._kx[idx], self._kv[idx], self._grav[idx]
        ex, ev = p - ref.p, v - ref.v
        A = -kx * ex - kv * ev - g * E3 + ref.a
        b3 = R[:, :, 2]
        f_m = -np.einsum("ij,ij->i", A, b3)  # f / m [m/s^2]
        accel = g * E3 - f_m[:, None] * b3
        Rc, Rc_dot = commanded_attitude(A, -kx * ev - kv * (accel - ref.a) + ref.j, ref)
        Rct = np.swapaxes(Rc, 1, 2)
        Wc = vee(Rct @ Rc_dot)
        RcT_R = Rct @ R
        eR = 0.5 * vee(RcT_R - np.swapaxes(RcT_R, 1, 2))
        rates = np.einsum("nji,nj->ni", RcT_R, Wc) - self._kR[idx] * eR
        return self._mass[idx] * f_m, rates, error_eta(Rc, R)
