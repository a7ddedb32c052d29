"""The SITL vehicle's plant and battery integrated ahead of its physics steps and read lazily
(:class:`PlantAhead`): a step only notes its time; the plant is integrated when something reads
its state, over as many steps as the command is expected to be held, in one vectorised call."""

from __future__ import annotations

from collections.abc import Callable

from gcs_hybrid.config import Config, PlantConfig
from gcs_hybrid.sim.battery import BatteryState, battery_at, current_draw, discharge_steps
from gcs_hybrid.sim.dynamics import PlantPath, PlantState, RateCommand, make_plant
from gcs_hybrid.sim.wind import Wind
from sitl_plant.commands import MOTORS_OFF

#: How many steps the plant is integrated ahead at most (the plant's longest chunk).
LOOKAHEAD_STEPS = 50


class PlantAhead:
    """The plant (``plant_cfg``: its start) and its battery, their states at the last step, and
    the command held since.

    :meth:`advance` only notes the step's time ``t``. When something needs the state
    (:attr:`state`, :attr:`battery`) beyond the states already integrated, the plant integrates
    the held command over the next steps in one vectorised call
    (:meth:`~gcs_hybrid.sim.dynamics.RatePlant.advance_path`: equal to stepping it one step at
    a time, to round-off), as many as the previous command was held (a setpoint stream's
    period; at most :data:`LOOKAHEAD_STEPS`, at least up to ``t``); later reads take their
    step's row (:meth:`row`). A command change at step k restarts the plant from the state at
    k, so the steps integrated past k are dropped. ``defer`` False integrates each step as it
    comes (and samples the wind at every step, as gusts need). ``on_state(command_changed)`` is
    called after the state was brought up to a step and after a command change.
    """

    def __init__(self, cfg: Config, plant_cfg: PlantConfig,
                 on_state: Callable[[bool], None]) -> None:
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
        self._command: RateCommand = MOTORS_OFF
        self._path: PlantPath | None = None  # the states integrated ahead ...
        self._path_t0 = 0.0  # ... after the one at this time [s]
        self._command_t = 0.0  # when the command began [s]
        self._last_hold_s = 0.0  # how long the one before was held [s]
        self._on_state = on_state

    @property
    def read_state(self) -> PlantState:
        """The state read last (at :attr:`t` or before), without integrating."""
        return self._state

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
        self._on_state(True)

    def row(self, t: float) -> int | None:
        """The path's row of the step at ``t`` [s] (None: not integrated yet)."""
        if self._path is None:
            return None
        i = round((t - self._path_t0) * self._rate_hz) - 1
        return i if i < len(self._path) else None

    @property
    def path(self) -> PlantPath | None:
        """The states integrated ahead (rows: :meth:`row`)."""
        return self._path

    def _catch_up(self) -> None:
        """The plant's and the battery's states at the last step, integrating ahead if need be."""
        t = self.t
        i = self.row(t)
        if i is None:
            self._integrate_ahead(t)
            i = self.row(t)
        self._state = self._path.state(i, t)
        self._on_state(False)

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

    def _current_at(self, thrust_N: float) -> float:
        """The current [A] the battery gives at the actual thrust ``thrust_N`` [N]."""
        return current_draw(self._battery_cfg, thrust_N, self._hover_N)
