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

from gcs_hybrid.config import Config
from gcs_hybrid.mavlink.setpoints import normalise_thrust
from gcs_hybrid.sim.battery import BatteryState, battery_at, current_draw, discharge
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


class VehiclePhysics:
    """The plant and its battery, their states at the last step, and the command it executes
    until the next."""

    def __init__(self, cfg: Config) -> None:
        self.vehicle = cfg.vehicle
        plant_cfg = cfg.plant
        if plant_cfg.start_on_floor:
            x, y, _ = plant_cfg.initial_position_m
            plant_cfg = replace(plant_cfg, initial_position_m=(x, y, 0.0),
                                initial_velocity_m_s=(0.0, 0.0, 0.0),
                                initial_rates_deg_s=(0.0, 0.0, 0.0))
        self.plant = make_plant(cfg.vehicle, plant_cfg, 0.0)
        self.state = self.plant.state
        self.wind = Wind(cfg.plant.wind) if cfg.plant.wind.enabled else None
        self._battery_cfg = cfg.plant.battery
        self._hover_N = cfg.vehicle.mass_kg * cfg.vehicle.gravity_m_s2
        self.battery: BatteryState = battery_at(
            self._battery_cfg, self.state.t, self._battery_cfg.charge, self._current())
        #: The last valid setpoint received (None: none yet).
        self.setpoint: Setpoint | None = None
        #: Where AUTO.LAND holds the vehicle [m, NED] (None: not landing with a position).
        self.land_hold: np.ndarray | None = None
        self.command: RateCommand = MOTORS_OFF

    def advance(self, t: float) -> PlantState:
        """Advance the plant to vehicle time ``t`` [s] under the command held since the last
        step (and the wind at ``t``), and its battery by the current drawn since."""
        if self.wind is not None:
            self.plant.set_external_acceleration(self.wind.acceleration(t))
        self.state = self.plant.advance(t, self.command)
        self.battery = discharge(self._battery_cfg, self.battery, t, self._current())
        return self.state

    @property
    def throttle(self) -> float:
        """The normalised thrust 0..1 the motors are commanded (the land detector's input)."""
        return normalise_thrust(self.vehicle, self.command.thrust_N)

    def _current(self) -> float:
        """The current [A] the battery gives at the plant's actual thrust."""
        return current_draw(self._battery_cfg, self.state.thrust_N, self._hover_N)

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
