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
from gcs_hybrid.sim.dynamics import PlantPath, PlantState, RateCommand, make_plant
from gcs_hybrid.sim.wind import Wind
from sitl_plant.commands import MOTORS_OFF, Setpoint, land_command, stopping_point
from sitl_plant.px4_state import Motors, Px4State

#: The land detector's input: resting on the floor means within this height [m] of it ...
TOUCH_HEIGHT_M = 0.005
#: ... and slower than this [m/s].
TOUCH_SPEED_M_S = 0.05


#: How many steps the plant is integrated ahead at most (the plant's longest chunk).
LOOKAHEAD_STEPS = 50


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
    until the next.

    The plant is integrated ahead and read lazily: :meth:`advance` only notes the step's time
    ``t``. When something needs the state (:attr:`state`, :attr:`battery`, :meth:`on_floor`
    where :class:`ContactBounds` cannot tell) beyond the states already integrated, the plant
    integrates the held command over the next steps in one vectorised call
    (:meth:`~gcs_hybrid.sim.dynamics.RatePlant.advance_path`: equal to stepping it one step at
    a time, to round-off), as many as the previous command was held (a setpoint stream's
    period; at most :data:`LOOKAHEAD_STEPS`, at least up to ``t``); later reads take their
    step's row. A command change at step k restarts the plant from the state at k, so the
    steps integrated past k are dropped. ``defer`` False integrates each step as it comes (and
    samples the wind at every step, as gusts need).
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
        #: Vehicle time [s] of the last step (the plant may not have been read at it yet).
        self.t = self._state.t
        wind = cfg.plant.wind
        self.wind = Wind(wind) if wind.enabled else None
        #: Integrate ahead (False: step by step, the wind sampled at every step).
        self.defer = self.wind is None or wind.gust_m_s == 0.0
        self._rate_hz = cfg.plant.physics_rate_hz
        self._battery_cfg = cfg.plant.battery
        self._hover_N = cfg.vehicle.mass_kg * cfg.vehicle.gravity_m_s2
        self._battery: BatteryState = battery_at(
            self._battery_cfg, self._state.t, self._battery_cfg.charge,
            self._current_at(self._state.thrust_N))
        #: The last valid setpoint received (None: none yet).
        self.setpoint: Setpoint | None = None
        #: Where AUTO.LAND holds the vehicle [m, NED] (None: not landing with a position).
        self.land_hold: np.ndarray | None = None
        self._command: RateCommand = MOTORS_OFF
        self._throttle = (MOTORS_OFF, 0.0)  # (command, its normalised thrust)
        self._path: PlantPath | None = None  # the states integrated ahead ...
        self._path_t0 = 0.0  # ... after the one at this time [s]
        self._command_t = 0.0  # when the command began [s]
        self._last_hold_s = 0.0  # how long the one before was held [s]
        self._contact = ContactBounds(
            self.vehicle, plant_cfg,
            tuple(wind.drag_per_mass_1_s * np.asarray(wind.velocity_m_s)) if self.wind
            else (0.0, 0.0, 0.0))
        self._free_until = self._resting_until = -math.inf
        self._bound_contact()

    def advance(self, t: float) -> None:
        """Physics step to vehicle time ``t`` [s]: the plant under the command held since the
        last step (and the wind at ``t``), its battery by the current drawn since. Integrated
        when read (see the class), at once if ``defer`` is False."""
        self.t = t
        if not self.defer:
            self._catch_up()

    @property
    def state(self) -> PlantState:
        """The plant's state at the last step."""
        if self._state.t != self.t:
            self._catch_up()
        return self._state

    @property
    def battery(self) -> BatteryState:
        """The battery at the last step."""
        if self._battery.t != self.t:
            if self._state.t != self.t:
                self._catch_up()
            self._battery = self._discharged(self.t)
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
        if self._path is not None:  # drop the steps integrated past now
            self._battery = self._discharged(self.t)
            self.plant.set_state(self._state)
            self._path = None
        self._last_hold_s, self._command_t = self.t - self._command_t, self.t
        self._command = command
        self._bound_contact()

    def _row(self, t: float) -> int | None:
        """The path's row of the step at ``t`` [s] (None: not integrated yet)."""
        if self._path is None:
            return None
        i = round((t - self._path_t0) * self._rate_hz) - 1
        return i if i < len(self._path) else None

    def _catch_up(self) -> None:
        """The plant's and the battery's states at the last step, integrating ahead if need be."""
        t = self.t
        i = self._row(t)
        if i is None:
            self._integrate_ahead(t)
            i = self._row(t)
        self._state = self._path.state(i, t)
        if t > self._free_until and t > self._resting_until:
            self._bound_contact()  # the last bounds ran out

    def _integrate_ahead(self, t: float) -> None:
        """A new path from the end of the current one (or from the state read last, where the
        plant is), through ``t`` [s] at least and as long as the command is expected to last."""
        if self._path is None:
            start = self._state.t
        else:
            start = self._path_t0 + len(self._path) / self._rate_hz
            self._battery = self._discharged(start)
        needed = round((t - start) * self._rate_hz)
        expected = round((self._command_t + self._last_hold_s - start) * self._rate_hz)
        ahead = min(expected, LOOKAHEAD_STEPS) if expected > 0 else LOOKAHEAD_STEPS
        steps = max(needed, ahead) if self.defer else needed
        if self.wind is not None:
            self.plant.set_external_acceleration(self.wind.acceleration(t))
        self._path = self.plant.advance_path(start + steps / self._rate_hz, self._command)
        self._path_t0 = start

    def _discharged(self, t: float) -> BatteryState:
        """The battery at ``t`` [s] (in the path's span), drawn by the path's thrusts."""
        if self._path is None:
            return self._battery
        j0 = round((self._battery.t - self._path_t0) * self._rate_hz)
        j1 = round((t - self._path_t0) * self._rate_hz)
        if j1 <= j0:
            return self._battery
        currents = [self._current_at(f) for f in self._path.thrust_N[j0:j1].tolist()]
        return discharge_steps(self._battery_cfg, self._battery, t, currents)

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
            i = self._row(t)
            if i is not None:  # integrated already: its row says it
                return _touching(self._path.p[i, 2], *self._path.v[i].tolist())
        return touching(self.state)

    @property
    def throttle(self) -> float:
        """The normalised thrust 0..1 the motors are commanded (the land detector's input)."""
        command, throttle = self._throttle
        if command is not self._command:
            throttle = normalise_thrust(self.vehicle, self._command.thrust_N)
            self._throttle = (self._command, throttle)
        return throttle

    def _current_at(self, thrust_N: float) -> float:
        """The current [A] the battery gives at the actual thrust ``thrust_N`` [N]."""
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
