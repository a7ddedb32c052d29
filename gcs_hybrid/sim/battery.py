"""The vehicle's battery: a 1S LiPo's voltage under load as its charge is drawn down (pure).

Model (``plant.battery``, :class:`~gcs_hybrid.config.BatteryConfig`):

- the open-circuit voltage OCV(charge) [V] is interpolated in :data:`OCV_CHARGE` /
  :data:`OCV_V`, the rest voltage of a 1S LiPo cell against its state of charge (0 empty, 1 full);
- the current [A] is ``idle_current_a`` (the flight board and radio, drawn armed or not) plus
  ``hover_current_a`` (T / (m g))^(3/2), T the motors' actual thrust [N]: by momentum theory a
  rotor's induced power is T^(3/2) / sqrt(2 rho A), and at a near-constant voltage the current
  goes as the power. With the defaults: 1.9 A in hover (T = 0.785 N), 4.3 A at the mQX's
  1.37 N maximum thrust;
- the voltage under load is OCV(charge) - I R, R = ``internal_resistance_ohm`` (the cell, its
  wiring and connector);
- the charge falls by I dt / capacity (``capacity_mah``; 1 mAh = 3.6 C) and stops at 0.

The defaults stand for the mQX's pack (a 1S 200 mAh LiPo); its currents and resistance are
assumed, not measured: in hover 3.92 V full, 3.3 V at 4.8 % charge, 6.3 min from full to empty.
The thrust does not depend on the voltage (the identified plant has no such term; PX4 scales
its outputs by the battery voltage to hide it). The lockstep simulator has no battery; the SITL
vehicle (``sitl_plant``) steps it with its physics.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

from gcs_hybrid.config import BatteryConfig

#: State of charge (0 empty .. 1 full) and the open-circuit voltage [V] of a 1S LiPo cell at it:
#: a typical rest-voltage curve of a LiPo cell (the RC hobby's "LiPo voltage chart": 4.20 V full,
#: a plateau of 3.7-3.9 V between 20 and 60 %, the knee below 10 %), its end at 3.0 V, the
#: discharge cut-off of LiPo cell data sheets. Typical, not measured on the mQX's pack.
OCV_CHARGE = (0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
OCV_V = (3.0, 3.61, 3.69, 3.73, 3.77, 3.80, 3.84, 3.87, 3.95, 4.02, 4.11, 4.20)
#: Coulombs in a milliamp-hour.
COULOMB_PER_MAH = 3.6


@dataclass(frozen=True)
class BatteryState:
    """The battery at time ``t`` [s]: ``charge`` (0..1), the ``current_a`` [A] drawn and the
    ``voltage_v`` [V] under that load."""

    t: float
    charge: float
    current_a: float
    voltage_v: float


def open_circuit_voltage(charge: float) -> float:
    """OCV [V] at the state of charge ``charge`` (clipped to 0..1): linear between the table's
    points (as ``numpy.interp``; a scalar's bisection is a tenth of its cost, at every physics
    step)."""
    if charge <= 0.0:
        return OCV_V[0]
    if charge >= 1.0:
        return OCV_V[-1]
    k = bisect.bisect_right(OCV_CHARGE, charge)
    x0, x1, y0, y1 = OCV_CHARGE[k - 1], OCV_CHARGE[k], OCV_V[k - 1], OCV_V[k]
    return y0 + (y1 - y0) * (charge - x0) / (x1 - x0)


def current_draw(cfg: BatteryConfig, thrust_N: float, hover_thrust_N: float) -> float:
    """The current [A] drawn while the motors make ``thrust_N`` [N] (>= 0); ``hover_thrust_N``
    [N]: the thrust m g at which they draw ``cfg.hover_current_a``."""
    return cfg.idle_current_a + cfg.hover_current_a * (max(thrust_N, 0.0) / hover_thrust_N) ** 1.5


def battery_at(cfg: BatteryConfig, t: float, charge: float, current_a: float) -> BatteryState:
    """The battery at ``t`` [s] with ``charge`` (0..1), drawing ``current_a`` [A]."""
    voltage = open_circuit_voltage(charge) - current_a * cfg.internal_resistance_ohm
    return BatteryState(t, charge, current_a, voltage)


def discharge(cfg: BatteryConfig, state: BatteryState, t: float, current_a: float
              ) -> BatteryState:
    """The battery at ``t`` [s] (not before ``state.t``): the current ``state.current_a`` drawn
    over [state.t, t], then ``current_a`` [A] drawn at ``t``."""
    if t < state.t:
        raise ValueError(f"t: {t!r} s is earlier than the battery's time {state.t!r} s")
    used = state.current_a * (t - state.t) / (cfg.capacity_mah * COULOMB_PER_MAH)
    return battery_at(cfg, t, max(state.charge - used, 0.0), current_a)


def discharge_steps(cfg: BatteryConfig, state: BatteryState, t: float,
                    currents_a: list[float]) -> BatteryState:
    """The battery at ``t`` [s] after ``len(currents_a)`` (>= 1) equal steps from ``state.t``,
    ``currents_a[i]`` [A] drawn from the end of step i: :func:`discharge` step by step, in one
    sum (equal to round-off; the charge stops at 0 alike, as no step adds charge)."""
    if t < state.t:
        raise ValueError(f"t: {t!r} s is earlier than the battery's time {state.t!r} s")
    drawn_a = state.current_a + sum(currents_a[:-1])
    used = drawn_a * (t - state.t) / len(currents_a) / (cfg.capacity_mah * COULOMB_PER_MAH)
    return battery_at(cfg, t, max(state.charge - used, 0.0), currents_a[-1])
