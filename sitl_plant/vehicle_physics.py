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
from gcs_hybrid.sim.battery import BatteryState, battery_at, current_draw, discharge_steps
from gcs_hybrid.sim.dynamics import PlantState, RateCommand, make_plant
from gcs_hybrid.sim.wind import Wind
from sitl_plant.commands import MOTORS_OFF, Setpoint, land_command, stopping_point
from sitl_plant.px4_state import Motors, Px4State

#: The land detector's input: resting on the floor means within this height [m] of it ...
TOUCH_HEIGHT_M = 0.005
#: ... and slower than this [m/s].
TOUCH_SPEED_M_S = 0.05


def touching(state: PlantState) -> bool:
    """The land detector's input: ``state`` rests on the floor (NED: z = 0 is the floor)."""
    vx, vy, vz = state.v.tolist()
    return state.p[2] >= -TOUCH_HEIGHT_M and math.hypot(vx, vy, vz) < TOUCH_SPEED_M_S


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
        self._a_free = g + max(abs(b) for b in b_z) + abs(a_z)  # [m/s^2] but the thrust's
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
    until the next.

    The plant is advanced lazily: :meth:`advance` only notes the step's time ``t``; the plant
    and battery are integrated up to it (in one vectorised call over the steps since, the
    command being held over them: equal to stepping them one by one to round-off) when something
    reads :attr:`state` or :attr:`battery`, when the command changes, or when the land detector's
    input (:meth:`on_floor`) cannot be told without the state. ``defer`` False integrates every
    step at once, as gusty wind needs (its acceleration is sampled at every step).
    """

    def __init__(self, cfg: Config) -> None:
        self.vehicle = cfg.vehicle
        plant_cfg = cfg.plant
        if plant_cfg.start_on_floor:
            x, y, _ = plant_cfg.initial_position_m
            plant_cfg = replace(plant_cfg, initial_position_m=(x, y, 0.0),
                                initial_velocity_m_s=(0.0, 0.0, 0.0),
                                initial_rates_deg_s=(0.0, 0.0, 0.0))
        self.plant = make_plant(cfg.vehicle, plant_cfg, 0.0)
        self._state = self.plant.state
        #: Vehicle time [s] of the last step (the plant may not have been integrated to it yet).
        self.t = self._state.t
        wind = cfg.plant.wind
        self.wind = Wind(wind) if wind.enabled else None
        self.defer = self.wind is None or wind.gust_m_s == 0.0
        self._battery_cfg = cfg.plant.battery
        self._hover_N = cfg.vehicle.mass_kg * cfg.vehicle.gravity_m_s2
        self._battery: BatteryState = battery_at(
            self._battery_cfg, self.state.t, self._battery_cfg.charge, self._current())
        #: The last valid setpoint received (None: none yet).
        self.setpoint: Setpoint | None = None
        #: Where AUTO.LAND holds the vehicle [m, NED] (None: not landing with a position).
        self.land_hold: np.ndarray | None = None
        self._command: RateCommand = MOTORS_OFF
        self._throttle = (MOTORS_OFF, 0.0)  # (command, its normalised thrust)
        self._rate_hz = cfg.plant.physics_rate_hz
        self._contact = ContactBounds(
            self.vehicle, plant_cfg,
            tuple(wind.drag_per_mass_1_s * np.asarray(wind.velocity_m_s)) if self.wind
            else (0.0, 0.0, 0.0))
        self._free_until = self._resting_until = -math.inf
        self._bound_contact()

    def advance(self, t: float) -> None:
        """Physics step to vehicle time ``t`` [s]: the plant under the command held since the
        last step (and the wind at ``t``), its battery by the current drawn since. Deferred
        until read (see the class), unless ``defer`` is False."""
        self.t = t
        if not self.defer:
            self._catch_up()

    @property
    def state(self) -> PlantState:
        """The plant's state at the last step (integrated up to it now if need be)."""
        if self._state.t != self.t:
            self._catch_up()
        return self._state

    @property
    def battery(self) -> BatteryState:
        """The battery at the last step."""
        if self._state.t != self.t:
            self._catch_up()
        return self._battery

    @property
    def command(self) -> RateCommand:
        """What the motors execute from the last step on."""
        return self._command

    @command.setter
    def command(self, command: RateCommand) -> None:
        if command is self._command:
            return
        if self._state.t != self.t:
            self._catch_up()  # the old command up to now
        self._command = command
        self._bound_contact()

    def _catch_up(self) -> None:
        """Integrate the plant and the battery from the plant's time to the last step's."""
        t = self.t
        steps = max(round((t - self._state.t) * self._rate_hz), 1)
        thrusts = self.plant.thrust_path(self._command, steps)
        if self.wind is not None:
            self.plant.set_external_acceleration(self.wind.acceleration(t))
        self._state = self.plant.advance(t, self._command)
        self._battery = discharge_steps(self._battery_cfg, self._battery, t,
                                        [self._current_at(f) for f in thrusts])
        self._bound_contact()

    def _bound_contact(self) -> None:
        """From the state now and the command held: until when the vehicle surely is off the
        floor, or surely rests on it (:class:`ContactBounds`)."""
        st, cmd = self._state, self._command
        self._free_until = st.t + self._contact.free_for(st, cmd)
        self._resting_until = math.inf if self._contact.stays_resting(st, cmd) else -math.inf

    def on_floor(self) -> bool:
        """The land detector's input at the last step: the vehicle rests on the floor
        (:func:`touching`), from the bounds where they tell it, else from the state."""
        t = self.t
        if self._state.t != t:
            if t <= self._free_until:
                return False
            if t <= self._resting_until:
                return True
        return touching(self.state)

    @property
    def throttle(self) -> float:
        """The normalised thrust 0..1 the motors are commanded (the land detector's input)."""
        command, throttle = self._throttle
        if command is not self._command:
            throttle = normalise_thrust(self.vehicle, self._command.thrust_N)
            self._throttle = (self._command, throttle)
        return throttle

    def _current(self) -> float:
        """The current [A] the battery gives at the plant's actual thrust."""
        return self._current_at(self._state.thrust_N)

    def _current_at(self, thrust_N: float) -> float:
        return current_draw(self._battery_cfg, thrust_N, self._hover_N)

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
