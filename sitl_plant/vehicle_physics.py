"""The vehicle's physics and what its motors execute: the identified plant (on the floor at the
start if ``plant.start_on_floor``) under the wind, its battery (``plant.battery``, drawn by the
motors' thrust: :mod:`gcs_hybrid.sim.battery`), and the command PX4 would give it.

The command for the next step (:meth:`VehiclePhysics.select_command`): OFFBOARD: the last valid
setpoint; AUTO.LAND: the autoland law, holding the stopping point of when it began while
forwarded mocap gives a position, and idle on the floor (PX4's velocity loop winds the thrust
down against the floor and its maybe-landed stage idles the motors); disarmed: motors off.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from gcs_hybrid.config import Config, PlantConfig, VehicleConfig
from gcs_hybrid.mavlink.setpoints import normalise_thrust
from gcs_hybrid.sim.battery import BatteryState
from gcs_hybrid.sim.dynamics import PlantState, RateCommand
from sitl_plant.commands import MOTORS_OFF, Setpoint, land_command, stopping_point
from sitl_plant.plant_ahead import PlantAhead
from sitl_plant.px4_state import Motors, Px4State

#: The land detector's input: resting on the floor means within this height [m] of it ...
TOUCH_HEIGHT_M = 0.005
#: ... and slower than this [m/s].
TOUCH_SPEED_M_S = 0.05


def touching(state: PlantState) -> bool:
    """The land detector's input: ``state`` rests on the floor (NED: z = 0 is the floor)."""
    return _touching(state.p[2], *state.v.tolist())


def _touching(z: float, vx: float, vy: float, vz: float) -> bool:
    """:func:`touching` of a height ``z`` [m, NED] and a velocity [m/s]."""
    return z >= -TOUCH_HEIGHT_M and math.hypot(vx, vy, vz) < TOUCH_SPEED_M_S


class ContactBounds:
    """Whether the land detector's input can change while a command is held, from the plant's
    state when the command began (or was last integrated to), without integrating further.

    Bounds, not estimates, so a deferred plant answers :func:`touching` as the plant stepped
    one step at a time would (NED, z down, the floor at z = 0):

    - The vertical acceleration is g + b_z + a_z (the disturbance and the constant wind) plus
      the thrust's -(eff T / m) (R e3)_z, |(R e3)_z| <= 1; the actual thrust T lags from its value
      now towards the held command (or follows it at once), so |T| <= max(|T_now|, |T_cmd|) (the
      plant's clipping only lowers it). Hence |z''| <= a_max = g + max |b_z| + |a_z|
      + eff max(|T_now|, |T_cmd|) / m, over every disturbance step b may take, and
      z(s) <= z0 + vz0 s + a_max s^2 / 2 for the exact motion and for the plant's steps alike
      (Simpson's thrust term and the exact gravity term each stay within a_max h^2 / 2 per
      step). :meth:`free_for` is how long that bound stays above -TOUCH_HEIGHT_M, where
      touching cannot hold, less one step for round-off.
    - A vehicle resting on the floor (z >= 0, v exactly 0) whose upward thrust acceleration
      eff max(|T_now|, |T_cmd|) / m stays below g + min b_z + a_z would, free, move down in every
      step; the floor then keeps it where it is with v = 0 (``_walk_with_floor``), so it stays
      touching: :meth:`stays_resting`.
    """

    def __init__(self, vehicle: VehicleConfig, plant: PlantConfig,
                 external_m_s2: tuple[float, float, float]) -> None:
        b_z = [plant.disturbance_m_s2[2]] + [s.accel_m_s2[2] for s in plant.disturbance_steps]
        g = vehicle.gravity_m_s2
        a_z = external_m_s2[2]
        self._floor = plant.floor
        self._accel_per_N = plant.thrust_efficiency / vehicle.mass_kg
        self._a_free = g + max(abs(b) for b in b_z) + abs(a_z)  # the most |z"| bar thrust
        self._a_weight = g + min(b_z) + a_z  # the least downward pull [m/s^2]
        self._h = 1.0 / plant.physics_rate_hz

    def _thrust_accel(self, state: PlantState, command: RateCommand) -> float:
        """The most the thrust can accelerate the vehicle while ``command`` is held [m/s^2]."""
        return self._accel_per_N * max(abs(state.thrust_N), abs(float(command.thrust_N)))

    def free_for(self, state: PlantState, command: RateCommand) -> float:
        """How long [s] from ``state.t`` the vehicle surely stays above the touching height
        (0 if it may be touching now)."""
        gap = -TOUCH_HEIGHT_M - float(state.p[2])  # [m] to fall before touching could hold
        if gap <= 0.0:
            return 0.0
        a = self._a_free + self._thrust_accel(state, command)
        vz = float(state.v[2])
        s = (-vz + math.sqrt(vz * vz + 2.0 * a * gap)) / a
        return max(s - self._h, 0.0)

    def stays_resting(self, state: PlantState, command: RateCommand) -> bool:
        """Whether the vehicle rests on the floor now and cannot lift off under ``command``."""
        if not self._floor or state.p[2] < 0.0 or any(state.v.tolist()):
            return False
        return self._thrust_accel(state, command) < self._a_weight


class VehiclePhysics:
    """The plant and its battery, their states at the last step, and the command it executes
    until the next: :class:`~sitl_plant.plant_ahead.PlantAhead` integrates them lazily, and
    :class:`ContactBounds` tells the land detector where the vehicle surely is off the floor or
    resting on it without reading the state."""

    def __init__(self, cfg: Config) -> None:
        self.vehicle = cfg.vehicle
        plant_cfg = cfg.plant
        if plant_cfg.start_on_floor:
            x, y, _ = plant_cfg.initial_position_m
            plant_cfg = replace(plant_cfg, initial_position_m=(x, y, 0.0),
                                initial_velocity_m_s=(0.0, 0.0, 0.0),
                                initial_rates_deg_s=(0.0, 0.0, 0.0))
        self._free_until = self._resting_until = -math.inf
        self.ahead = PlantAhead(cfg, plant_cfg, self._refresh_bounds)
        self.plant, self.wind = self.ahead.plant, self.ahead.wind
        #: The last valid setpoint received (None: none yet).
        self.setpoint: Setpoint | None = None
        #: Where AUTO.LAND holds the vehicle [m, NED] (None: not landing with a position).
        self.land_hold: np.ndarray | None = None
        self._throttle = (MOTORS_OFF, 0.0)  # (command, its normalised thrust)
        wind = cfg.plant.wind
        self._contact = ContactBounds(
            self.vehicle, plant_cfg,
            tuple(wind.drag_per_mass_1_s * np.asarray(wind.velocity_m_s)) if self.wind
            else (0.0, 0.0, 0.0))
        self._bound_contact()

    @property
    def t(self) -> float:
        """Vehicle time [s] of the last step."""
        return self.ahead.t

    @property
    def defer(self) -> bool:
        """Whether the plant is integrated ahead (:class:`PlantAhead`)."""
        return self.ahead.defer

    @defer.setter
    def defer(self, defer: bool) -> None:
        self.ahead.defer = defer

    def advance(self, t: float) -> None:
        """Physics step to vehicle time ``t`` [s] (see :meth:`PlantAhead.advance`)."""
        self.ahead.advance(t)

    @property
    def state(self) -> PlantState:
        """The plant's state at the last step."""
        return self.ahead.state

    @property
    def battery(self) -> BatteryState:
        """The battery at the last step."""
        return self.ahead.battery

    @property
    def command(self) -> RateCommand:
        """What the motors execute from the last step on."""
        return self.ahead.command

    @command.setter
    def command(self, command: RateCommand) -> None:
        self.ahead.command = command

    def _refresh_bounds(self, command_changed: bool) -> None:
        """After the state came up to a step: new contact bounds once the last ran out (or for a
        new command)."""
        t = self.ahead.t
        if command_changed or (t > self._free_until and t > self._resting_until):
            self._bound_contact()

    def _bound_contact(self) -> None:
        """From the state now and the command held: until when the vehicle surely is off the
        floor, or surely rests on it (:class:`ContactBounds`)."""
        st, cmd = self.ahead.read_state, self.ahead.command
        self._free_until = st.t + self._contact.free_for(st, cmd)
        self._resting_until = math.inf if self._contact.stays_resting(st, cmd) else -math.inf

    def on_floor(self) -> bool:
        """The land detector's input at the last step: the vehicle rests on the floor
        (:func:`touching`), from the bounds where they tell it, else from the state."""
        ahead, t = self.ahead, self.ahead.t
        if ahead.read_state.t != t:
            if t <= self._free_until:
                return False
            if t <= self._resting_until:
                return True
            i = ahead.row(t)
            if i is not None:  # integrated already: its row says it
                return _touching(ahead.path.p[i, 2], *ahead.path.v[i].tolist())
        return touching(self.state)

    def contact_fixed_until(self, on_floor: bool) -> float:
        """Until when [s] :meth:`on_floor` surely keeps the value ``on_floor`` it had at the last
        step, the command held (-inf: it may change at the next step)."""
        return self._resting_until if on_floor else self._free_until

    @property
    def throttle(self) -> float:
        """The normalised thrust 0..1 the motors are commanded (the land detector's input)."""
        command, throttle = self._throttle
        if command is not self.command:
            throttle = normalise_thrust(self.vehicle, self.command.thrust_N)
            self._throttle = (self.command, throttle)
        return throttle

    def select_command(self, t: float, px4: Px4State) -> None:
        """The command for the steps after ``t``, from what ``px4`` lets the motors do."""
        motors = px4.motors()
        if motors != Motors.LAND:
            self.land_hold = None
        if motors == Motors.OFFBOARD and self.setpoint is not None:
            self.command = self.setpoint.command
        elif motors == Motors.LAND:
            if touching(self.state):  # PX4's landing idles once its detector sees the floor
                self.command = MOTORS_OFF  # (this plant's idle is no thrust)
            elif not px4.position.valid(t):
                self.command = land_command(self.vehicle, self.state, None)
            else:
                if self.land_hold is None:
                    self.land_hold = stopping_point(self.state)
                self.command = land_command(self.vehicle, self.state, self.land_hold)
        else:
            self.command = MOTORS_OFF
