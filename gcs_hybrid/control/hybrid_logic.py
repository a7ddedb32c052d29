"""The logic variable h in {-1, +1} and its jump rules (eqs. 26, 28b, 44b).

Kinematic level: flow while h eta1 >= -delta, jump h <- -h when h eta1 <= -delta (eq. 26). Each
jump lowers V1 (eq. 31) by 4 k |h eta1| >= 4 k delta (eqs. 36-37).

Full level: the paper keeps the same rule (eq. 44b), but w~ = w - w1 changes with h (w1 depends on
h through -kq h eps1 and w1*, eqs. 29-30) while the physical w does not jump, so its claim (50)
does not follow. Across a flip, with dw1 = w1(-h) - w1(h) = 2 R0^T (w1* + kq h eps1) at fixed state,

    dV2 = V2(x, -h) - V2(x, h) = 4 k h eta1 - w~ . dw1 + 1/2 |dw1|^2.

We jump when dV2 <= -4 k delta: the synergistic-Lyapunov rule of Mayhew, Sanfelice, Teel (ACC
2011). Every jump then lowers V2 by at least 4 k delta, so the Lyapunov argument of Theorem 3
holds as written; the undesired equilibria q1 = [-h, 0] (where w~ = 0, w1* = 0 and eps1 = 0) have
dV2 = -4 k, so they are still in the jump set, which keeps attractivity global; and right after a
jump dV2 >= 4 k delta, so the rule has the same hysteresis as eq. (26). At the kinematic level
(no w~ in V1) the rule is exactly h eta1 <= -delta.

The discontinuous baseline (``controller.kind: discontinuous``) replaces both rules by
h = sign(eta1) (:func:`sign_jump`): no hysteresis, at either level. That is not the hybrid law
with delta = 0: at the full level the V2 rule with delta = 0 jumps on dV2 <= 0, not on the sign
of eta1.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def kinematic_jump(h: Any, eta1: Any, delta: Any) -> Any:
    """True in the jump set D1 = {h eta1 <= -delta} (eqs. 26, 28b); elementwise on arrays."""
    return h * eta1 <= -delta  # eq. (26)


def sign_jump(h: Any, eta1: Any) -> Any:
    """True when h eta1 < 0, so that h <- -h makes h = sign(eta1) (h kept at eta1 = 0, where the
    sign is undefined); elementwise on arrays."""
    return h * eta1 < 0


def _dot(a: np.ndarray, b: np.ndarray) -> Any:
    return a @ b if a.ndim == 1 else np.einsum("...i,...i->...", a, b)


def v2_jump_change(h: Any, eta1: Any, k: Any, w_tilde: np.ndarray, dw1: np.ndarray) -> Any:
    """V2(x, -h) - V2(x, h) = 4 k h eta1 - w~ . dw1 + 1/2 |dw1|^2 (eq. 46 at fixed state); on
    one state or on stacks (n,) / (n, 3)."""
    return 4.0 * k * h * eta1 - _dot(w_tilde, dw1) + 0.5 * _dot(dw1, dw1)


def full_level_jump(h: Any, eta1: Any, k: Any, delta: Any, w_tilde: np.ndarray,
                    dw1: np.ndarray) -> Any:
    """True when flipping h lowers V2 by at least 4 k delta (see the module docstring)."""
    return v2_jump_change(h, eta1, k, w_tilde, dw1) <= -4.0 * k * delta
