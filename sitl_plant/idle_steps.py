"""Which physics steps the SITL vehicle passes without running them, in simulated time.

A step at which nothing is due only notes its time: the plant is integrated lazily either way
(:class:`~sitl_plant.plant_ahead.PlantAhead`). Nothing is due when no mocap frame is captured or
released, no telemetry stream and no state row is due, no injected or delayed datagram is due, no
input waits to be acted on, the commander's timers (offboard loss, data-link loss, the land
detector's hold) have not run out, its land detector's input cannot change
(:meth:`~sitl_plant.vehicle_physics.VehiclePhysics.contact_fixed_until`), and the motors do not
follow the autoland law (it reads the state at every step). In lockstep the loop goes straight
to the first step that may do something (:meth:`IdleSteps.first_busy`), so the vehicle's logs
and messages, and the station's, are those of running every step, byte for byte (tested).

Each time here is a bound taken on the early side: a step run with nothing to do changes nothing.
Passing steps is off where the vehicle must look at every step: over the emulated radio (its
serial link is serviced per step), where the link is read at every step, and under gusts (the
wind is sampled at every step).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from sitl_plant.px4_state import OFFBOARD, Motors, Px4State

if TYPE_CHECKING:
    from sitl_plant.vehicle import SitlVehicle

#: A time this close below a step's time [s * rate] counts as on it (round-off of k / rate).
_ON_STEP = 1e-9


class IdleSteps:
    """The steps ``vehicle`` may pass (module doc); ``enabled`` False: none."""

    def __init__(self, vehicle: SitlVehicle, enabled: bool) -> None:
        self._vehicle = vehicle
        self._rate_hz = vehicle.cfg.plant.physics_rate_hz
        self.enabled = enabled and vehicle.physics.defer
        self._input = True  # input handled since the last step (acted on at the next)
        self._on_floor = True  # the land detector's input at the last step run

    def ran(self, on_floor: bool) -> None:
        """A step ran; the land detector's input at it was ``on_floor``."""
        self._input = False
        self._on_floor = on_floor

    def input_handled(self) -> None:
        """Input was handled between steps: the next step acts on it."""
        self._input = True

    def first_busy(self, k: int) -> int:
        """The first step >= ``k`` that may do anything but note its time."""
        if not self.enabled or self._input:
            return k
        v = self._vehicle
        ports = v.ports
        until = min(ports.mocap.next_busy(), v.encoder.schedule.next_due,
                    ports.link.uplink.next_due(), ports.link.downlink.next_due(),
                    ports.injection.next_due(),
                    commander_quiet_until(v.px4, v.physics.contact_fixed_until(self._on_floor)))
        if until == math.inf:
            return max(k, v.logs.next_row_step(k))
        if until <= k / self._rate_hz:
            return k
        return max(k, min(first_step_at_or_after(until, self._rate_hz), v.logs.next_row_step(k)))


def commander_quiet_until(px4: Px4State, contact_until: float) -> float:
    """Until when [s] ``px4``'s :meth:`~sitl_plant.px4_state.Px4State.update` changes nothing
    and its motors keep their law, while the land detector's input stays what it was at the last
    update until ``contact_until`` [s] (-inf: the motors follow the autoland law, which reads the
    state at every step). The timers' own comparisons are strict: this is on the early side."""
    if px4.motors() == Motors.LAND:
        return -math.inf
    until = min(px4.land_detector.quiet_until(contact_until), px4.gcs_deadline())
    if px4.armed and px4.mode == OFFBOARD:
        last = px4.setpoints.last
        until = min(until, -math.inf if last is None else last + px4.offboard_loss_timeout_s)
    return until


def step_at_or_before(t: float, rate_hz: float) -> int:
    """The last step at or before time ``t`` [s] on the grid k / ``rate_hz``, a step within
    round-off after ``t`` counting as at it (for ``t`` on the grid: its step)."""
    return math.floor(t * rate_hz + _ON_STEP)


def first_step_at_or_after(t: float, rate_hz: float) -> int:
    """The first step at or after time ``t`` [s] on the grid k / ``rate_hz``, a step within
    round-off before ``t`` counting as at it: the first step at which what is due at ``t`` may
    be done (the steps before it are all earlier than ``t``). For ``t`` on the grid: its step,
    as :func:`step_at_or_before`; between two steps: the later one (the earlier one has nothing
    to do yet)."""
    return math.ceil(t * rate_hz - _ON_STEP)
