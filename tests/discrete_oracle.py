"""An oracle for the discrete parts of the hybrid law, written from the paper and NOTES.md: the
path lifting of the error quaternion with its memory (Section 6, eq. 55, in the Euclidean form
NOTES.md gives) and the jumps of the logic variable h (eqs. 26, 28b, 44b; the V2 rule of NOTES.md
"Jumps at the full level"; the bounded and guarded rules of ``gains.jump_rule``; h = sign(eta1)
of the discontinuous baseline, ``controller.kind: discontinuous``).

It imports nothing of the law (not ``hybrid_logic``, not ``path_lifting``, not the quaternion
extraction of ``gcs_hybrid.rotations``): the quaternion of a rotation comes from eq. (2) itself,
and V2's change across a flip from eq. (46) itself, given w1 at both values of h.

Quaternions are q = [eta, eps]; R(q) = I + 2 eta S(eps) + 2 S(eps)^2 (eq. 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs_hybrid.config import Config

_I3 = np.eye(3)


def _skew(a: np.ndarray) -> np.ndarray:
    """S(a), S(a) b = a x b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def rotation(q: np.ndarray) -> np.ndarray:
    """R(q) of a unit quaternion (eq. 2)."""
    s = _skew(q[1:])
    return _I3 + 2.0 * q[0] * s + 2.0 * s @ s  # eq. (2)


def _homogeneous(q: np.ndarray) -> np.ndarray:
    """Eq. (2) written homogeneous of degree 2 in q (the same matrix when |q| = 1, since
    S(eps)^2 = eps eps^T - |eps|^2 I): (eta^2 - |eps|^2) I + 2 eta S(eps) + 2 eps eps^T."""
    eta, eps = q[0], q[1:]
    return (eta * eta - eps @ eps) * _I3 + 2.0 * eta * _skew(eps) + 2.0 * np.outer(eps, eps)


def quaternion(R: np.ndarray) -> np.ndarray:
    """One of the two unit quaternions {q, -q} = Q(R) with R(q) = R (eq. 2).

    f(q) = trace(R^T R(q)) = 1 + 2 cos(angle from R(q) to R) is at most 3, and 3 exactly where
    R(q) = R. With eq. (2) in its homogeneous form f is a quadratic form q^T A q; A (found by
    polarization) has the largest eigenvalue 3 with the eigenvectors +-q, the others -1."""
    E = np.eye(4)

    def f(q: np.ndarray) -> float:
        return float(np.trace(R.T @ _homogeneous(q)))

    diag = [f(E[a]) for a in range(4)]
    A = np.diag(diag)
    for a in range(4):
        for b in range(a + 1, 4):
            A[a, b] = A[b, a] = 0.5 * (f(E[a] + E[b]) - diag[a] - diag[b])
    _, vectors = np.linalg.eigh(A)
    return vectors[:, -1]


def lift(memory: np.ndarray | None, R1: np.ndarray,
         alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """(q1, the memory after) for the rotation error R1 = R R0^T (eq. 21) and the memory q_hat.

    q1 = Phi(q_hat, R1) = argmax_{p in Q(R1)} q_hat^T p; the memory jumps to q1 when
    |q_hat - q1| >= alpha (the jump set D2 of eq. 55, Euclidean form). Without a memory (the first
    sample: the paper leaves q_hat(0) free) the project takes the quaternion with eta >= 0."""
    q = quaternion(R1)
    if memory is None:
        q1 = q if q[0] >= 0.0 else -q
        return q1, q1
    q1 = q if memory @ q >= memory @ -q else -q  # Phi (eq. 55)
    if math.dist(memory, q1) >= alpha:  # D2 of eq. (55)
        return q1, q1
    return q1, memory


@dataclass(frozen=True)
class JumpLogic:
    """What decides the jumps of h: the level, the full level's rule (``gains.jump_rule``) with
    its bound B (``gains.jump_v2_bound``), delta (eq. 26), k (eq. 31), and whether h is the sign
    of eta1 (``controller.kind: discontinuous``)."""

    level: str
    rule: str
    bound: float
    delta: float
    k: float
    sign_switch: bool

    @classmethod
    def from_config(cls: type[JumpLogic], cfg: Config) -> JumpLogic:
        g, c = cfg.gains, cfg.controller
        return cls(c.level, g.jump_rule, g.jump_v2_bound, g.delta, g.k,
                   c.kind == "discontinuous")

    def uses_w1(self) -> bool:
        """Whether the decision needs V2's change across a flip (so w1 at both h)."""
        return self.level == "full" and not self.sign_switch

    def jumps(self, h: int, eta1: float, dv2: float | None = None) -> bool:
        """Whether h <- -h at (h, eta1), with ``dv2`` = V2(x, -h) - V2(x, h) at the full level.

        - discontinuous: h becomes sign(eta1) (kept where eta1 = 0), at either level;
        - kinematic level: the jump set D1 = {h eta1 <= -delta} (eqs. 26, 28b);
        - full level: ``paper`` h eta1 <= -delta (eq. 44b); ``v2`` dV2 <= -4 k delta (NOTES.md);
          ``guarded`` the paper's jumps with dV2 <= B; ``bounded`` those or the V2 rule's."""
        if self.sign_switch:
            return eta1 != 0.0 and h != math.copysign(1.0, eta1)
        paper = h * eta1 <= -self.delta  # eqs. (26), (28b), (44b)
        if self.level == "kinematic":
            return paper
        if dv2 is None:
            raise ValueError("dv2: the full level's rules need V2's change across the flip")
        v2 = dv2 <= -4.0 * self.k * self.delta
        guarded = paper and dv2 <= self.bound
        return {"paper": paper, "v2": v2, "guarded": guarded, "bounded": v2 or guarded}[self.rule]


def v2_flip_change(k: float, h: int, eta1: float, w: np.ndarray, w1_h: np.ndarray,
                   w1_minus_h: np.ndarray) -> float:
    """V2(x, -h) - V2(x, h) of eq. (46) at a fixed state: of its terms only 2 k (1 - h eta1) and
    1/2 |w~|^2 = 1/2 |w - w1|^2 depend on h (w1 at h is ``w1_h``, at -h ``w1_minus_h``);
    kV0 V0 and the b~ terms do not."""
    def part(hh: int, w1: np.ndarray) -> float:
        wt = w - w1
        return 2.0 * k * (1.0 - hh * eta1) + 0.5 * float(wt @ wt)  # eq. (46), h-dependent terms

    return part(-h, w1_minus_h) - part(h, w1_h)
