"""Feasibility of a configuration: Assumption 1 (eq. 7) and the thrust bound of Lemma 5 (eq. 59).

With L(p, v) = I3 (l = 3, |L|_2 = 1) and c_L = sqrt(3) + sqrt(l) |L|_2 the checks are

- eq. (7):  sup|p_d''| + c_L |b|_inf < g;
- Lemma 1:  K > |b|_inf (the saturation must be able to cancel the disturbance);
- Lemma 5:  g - c_L K - sup|p_d''| > 0, so |mu| > 0 and the thrust never has to reverse;
- eq. (59): m (g + c_L K + sup|p_d''|) <= vehicle.max_thrust_N.

Accelerations in m/s^2, thrust in N, sup|p_d''| over [0, t_end] from
:func:`gcs_hybrid.reference.trajectory.acceleration_bound`. Pure: no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gcs_hybrid.config import Config
from gcs_hybrid.errors import InfeasibleConfigError
from gcs_hybrid.reference.trajectory import Reference, acceleration_bound, reference_from_config

#: L(p, v) = I3: l = 3 columns, spectral norm 1.
L_COLUMNS = 3  # l in eqs. (7) and (59)
L_NORM = 1.0


@dataclass(frozen=True)
class Check:
    """One inequality ``value <relation> limit``; ``text`` says it in one line with the numbers."""

    name: str
    value: float
    relation: str
    limit: float
    unit: str
    passed: bool
    text: str


@dataclass(frozen=True)
class FeasibilityReport:
    """All the numbers of the feasibility checks and the checks themselves."""

    gravity_m_s2: float
    mass_kg: float
    K: float
    disturbance_bound_m_s2: float
    ell: int
    L_norm: float
    c_L: float
    t_end_s: float
    accel_sup_m_s2: float
    thrust_needed_N: float
    max_thrust_N: float
    checks: tuple[Check, ...]

    @property
    def ok(self) -> bool:
        return all(c.passed for c in self.checks)

    @property
    def failures(self) -> tuple[Check, ...]:
        return tuple(c for c in self.checks if not c.passed)

    def format(self) -> str:
        """A multi-line table for a terminal: each check, its numbers, PASS/FAIL."""
        header = (f"feasibility (L = I3, c_L = sqrt(3) + sqrt(l)|L|_2 = {self.c_L:.4f}, "
                  f"sup|p_d''| = {self.accel_sup_m_s2:.4f} m/s^2 over [0, {self.t_end_s:g}] s)")
        rows = [f"{'check':<24} {'value':>12}    {'limit':>12}  {'unit':<6} result"]
        for c in self.checks:
            rows.append(f"{c.name:<24} {c.value:>12.4f} {c.relation:^3} {c.limit:>12.4f}  "
                        f"{c.unit:<6} {'PASS' if c.passed else 'FAIL'}")
        verdict = "feasible" if self.ok else "INFEASIBLE: " + "; ".join(c.text for c in
                                                                         self.failures)
        return "\n".join([header, *rows, verdict])


def check_feasibility(cfg: Config, ref: Reference | None = None,
                      t_end: float | None = None) -> FeasibilityReport:
    """Evaluate eqs. (7) and (59) and the conditions K > |b|_inf and |mu| > 0 of Lemmas 1 and 5.

    ``ref`` defaults to :func:`reference_from_config` (without a takeoff blend), ``t_end`` [s] to
    ``cfg.sim.duration_s``.
    """
    ref = reference_from_config(cfg) if ref is None else ref
    t_end = cfg.sim.duration_s if t_end is None else t_end
    g = cfg.vehicle.gravity_m_s2
    m = cfg.vehicle.mass_kg
    K = cfg.gains.K
    b = cfg.controller.disturbance_bound_m_s2
    t_max = cfg.vehicle.max_thrust_N
    c_L = math.sqrt(3.0) + math.sqrt(L_COLUMNS) * L_NORM
    accel = acceleration_bound(ref, t_end)

    assumption = accel + c_L * b  # eq. (7)
    margin = g - c_L * K - accel  # Lemma 5: |mu| >= g - c_L K - sup|p_d''|
    thrust = m * (g + c_L * K + accel)  # eq. (59): T = m |mu| <= m (g + c_L K + sup|p_d''|)

    eq7_ok = assumption < g
    k_ok = K > b
    mu_ok = margin > 0.0
    thrust_ok = thrust <= t_max
    checks = (
        Check("eq. (7) Assumption 1", assumption, "<", g, "m/s^2", eq7_ok,
              f"eq. (7) sup|p_d''| + c_L |b|_inf = {accel:.3g} + {c_L:.3g} * {b:.3g} = "
              f"{assumption:.3g} m/s^2 {'<' if eq7_ok else 'is not below'} "
              f"vehicle.gravity_m_s2 = {g:.3g} m/s^2"),
        Check("Lemma 1 K > |b|_inf", K, ">", b, "m/s^2", k_ok,
              f"Lemma 1 gains.K = {K:.3g} {'>' if k_ok else 'does not exceed'} "
              f"controller.disturbance_bound_m_s2 = {b:.3g} m/s^2"),
        Check("Lemma 5 |mu| > 0", margin, ">", 0.0, "m/s^2", mu_ok,
              f"Lemma 5 thrust margin g - c_L K - sup|p_d''| = {margin:.3g} m/s^2 "
              f"{'> 0' if mu_ok else 'is not positive (thrust would have to reverse)'}"),
        Check("eq. (59) thrust bound", thrust, "<=", t_max, "N", thrust_ok,
              f"eq. (59) thrust bound {thrust:.3g} N "
              f"{'within' if thrust_ok else 'exceeds'} vehicle.max_thrust_N = {t_max:.3g} N"),
    )
    return FeasibilityReport(g, m, K, b, L_COLUMNS, L_NORM, c_L, t_end, accel, thrust, t_max,
                             checks)


def require_feasible(cfg: Config, ref: Reference | None = None,
                     t_end: float | None = None) -> FeasibilityReport:
    """:func:`check_feasibility`, raising :class:`InfeasibleConfigError` (one line naming every
    failing check with its numbers) unless all checks pass."""
    report = check_feasibility(cfg, ref, t_end)
    if not report.ok:
        raise InfeasibleConfigError("infeasible configuration: "
                                    + "; ".join(c.text for c in report.failures))
    return report
