"""The numbers the control law needs, gathered from the config into one immutable object."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs_hybrid.config import Config
from gcs_hybrid.control.hybrid_logic import JumpRule, rule_arrays
from gcs_hybrid.control.kernel import NG, G
from gcs_hybrid.control.position_loop import PositionGains
from gcs_hybrid.control.saturation import make_saturation


@dataclass(frozen=True)
class ControlParams:
    """Gains (Section 7 names), vehicle constants and the level, SI units."""

    pos: PositionGains
    kV0: float
    k: float
    kq: float
    kb1: float
    kb2: float
    kw: float
    delta: float
    alpha: float
    mass: float
    grav: float
    lam: float  #: pole of the identified first-order rate and thrust response [rad/s]
    inertia: np.ndarray  #: J, 3x3 [kg m^2]
    level: str
    compensate_lag: bool
    #: h = sign(eta1) without hysteresis (the discontinuous baseline) in place of the jump rules.
    sign_switch: bool = False
    #: The full level's jump rule (:func:`gcs_hybrid.control.hybrid_logic.full_level_jump`):
    #: the paper's jumps (eq. 44b) that raise V2 by at most ``rise_bound``, and with ``use_v2``
    #: the V2 rule's. The defaults are the V2 rule.
    use_v2: bool = True
    rise_bound: float = -np.inf

    @classmethod
    def from_config(cls: type[ControlParams], config: Config) -> ControlParams:
        g, v, c = config.gains, config.vehicle, config.controller
        use_v2, rise_bound = rule_arrays(JumpRule(g.jump_rule), g.jump_v2_bound)
        pos = PositionGains(kp=g.kp, kv=g.kv, kz=g.kz, beta=g.beta,
                            sat=make_saturation(g.saturation, g.K))
        return cls(pos=pos, kV0=g.kV0, k=g.k, kq=g.kq, kb1=g.kb1, kb2=g.kb2, kw=g.kw,
                   delta=g.delta, alpha=g.alpha, mass=v.mass_kg, grav=v.gravity_m_s2,
                   lam=v.lag_rad_s, inertia=np.diag(v.inertia_kg_m2), level=c.level,
                   compensate_lag=c.compensate_lag, sign_switch=c.kind == "discontinuous",
                   use_v2=use_v2, rise_bound=rise_bound)


def gain_vector(P: ControlParams) -> np.ndarray:
    """The gains in the compiled kernel's layout (:data:`gcs_hybrid.control.kernel.GAINS`)."""
    g, pos = np.zeros(NG), P.pos
    values = {"kp": pos.kp, "kv": pos.kv, "kz": pos.kz, "beta": pos.beta, "K": pos.sat.K,
              "kV0": P.kV0, "k": P.k, "kq": P.kq, "kb1": P.kb1, "kb2": P.kb2, "kw": P.kw,
              "mass": P.mass, "grav": P.grav, "lam": P.lam, "J": np.diag(P.inertia),
              "lag": float(P.compensate_lag)}
    for name, sl in G.items():
        g[sl] = values[name]
    return g
