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
jump dV2 >= 4 k delta, so the rule has a hysteresis, in dV2 rather than in eta1 as eq. (26)
has. At the kinematic level
(no w~ in V1) the rule is exactly h eta1 <= -delta.

``gains.jump_rule`` picks the full level's rule (:class:`JumpRule`), B is
``gains.jump_v2_bound``:

- ``v2`` (the default): the rule above. Theorem 3's proof holds as written. From rest at large
  tilts it turns the long way: w~ = -w1 there carries R0's own rotation (README, sweep d).
- ``paper``: h eta1 <= -delta, eq. (44b). A jump may raise V2, so claim (50) does not follow.
- ``bounded``: the V2 rule, or the paper's rule where the jump raises V2 by at most B.
- ``guarded``: the paper's rule where the jump raises V2 by at most B (B = inf: the paper's rule).
  Unlike ``v2`` and ``bounded`` it never jumps where h eta1 > -delta, so it keeps eq. (26)'s
  hysteresis in eta1; with B = 0 no jump raises V2.

With B = 0 V2 never rises at a jump of either bounded rule (nor along flows), so V2 stays a weak
Lyapunov function, but the strict drop of (50) is lost for the jumps with -4 k delta < dV2 <= 0.
With B > 0 V2 may rise by B at a jump: the argument closes only if the flow between two such jumps
lowers V2 by more than B (README, "Slow and inverted starts").

The kinematic level keeps eq. (26) whatever the rule.

The discontinuous baseline (``controller.kind: discontinuous``) replaces both rules by
h = sign(eta1) (:func:`sign_jump`): no hysteresis, at either level. That is not the hybrid law
with delta = 0: at the full level the V2 rule with delta = 0 jumps on dV2 <= 0, not on the sign
of eta1.
"""

from __future__ import annotations

from enum import Enum
from typing import Any

import numpy as np


class JumpRule(Enum):
    """The full level's jump rule (``gains.jump_rule``, see the module docstring)."""

    V2 = "v2"
    PAPER = "paper"
    BOUNDED = "bounded"
    GUARDED = "guarded"


def rule_arrays(rule: JumpRule, bound: float) -> tuple[bool, float]:
    """(use_v2, rise_bound) of :func:`full_level_jump` for ``rule`` with the bound B of the
    bounded rules: the V2 rule is itself plus the paper's jumps raising V2 by at most -inf (none),
    the paper's rule those raising it by at most +inf (all)."""
    return {JumpRule.V2: (True, -np.inf), JumpRule.PAPER: (False, np.inf),
            JumpRule.BOUNDED: (True, bound), JumpRule.GUARDED: (False, bound)}[rule]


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


def v2_rule_jump(k: Any, delta: Any, dv2: Any) -> Any:
    """True when flipping h lowers V2 by at least 4 k delta (the V2 rule); ``dv2`` from
    :func:`v2_jump_change`; elementwise on arrays."""
    return dv2 <= -4.0 * k * delta


def full_level_jump(h: Any, eta1: Any, k: Any, delta: Any, w_tilde: np.ndarray, dw1: np.ndarray,
                    use_v2: Any = True, rise_bound: Any = -np.inf) -> Any:
    """True in the full level's jump set; elementwise on one state or on stacks (n,) / (n, 3).

    The paper's rule h eta1 <= -delta (eq. 44b) where the jump raises V2 by at most
    ``rise_bound``, or (with ``use_v2``) the V2 rule. The defaults are the V2 rule;
    :func:`rule_arrays` maps a :class:`JumpRule` to the two."""
    paper = kinematic_jump(h, eta1, delta)  # eq. (44b)
    dv2 = v2_jump_change(h, eta1, k, w_tilde, dw1)
    return (use_v2 & v2_rule_jump(k, delta, dv2)) | (paper & (dv2 <= rise_bound))
