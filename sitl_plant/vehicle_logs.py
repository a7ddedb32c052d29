"""The vehicle's logs in its log dir: ``config.yaml`` (the configuration it runs), ``link.tlog``
(every MAVLink frame in and out), ``state.csv`` (:data:`gcs_hybrid.runlog.schema.STATE` at
``plant.state_log_hz``) and, at the end, ``counts.json``.

The tlog and state.csv are flushed every 100 ms of vehicle time: a reader of a running plant's
log (a test, a person) sees all but its last 100 ms.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml

from gcs_hybrid.config import Config
from gcs_hybrid.estimation.actuator_model import clip_command
from gcs_hybrid.runlog.schema import STATE
from gcs_hybrid.runlog.tlog import TlogWriter
from gcs_hybrid.runlog.writer import CsvWriter
from gcs_hybrid.sim.dynamics import PlantState, RateCommand
from sitl_plant.px4_state import Px4State


class VehicleLogs:
    """The open logs of one vehicle; ``clock`` gives the vehicle time [s] they flush on."""

    def __init__(self, cfg: Config, log_dir: Path, clock: Callable[[], float]) -> None:
        self.log_dir = Path(log_dir)
        self._vehicle = cfg.vehicle
        self.log_dir.mkdir(parents=True, exist_ok=True)
        (self.log_dir / "config.yaml").write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
        self.tlog = TlogWriter(self.log_dir / "link.tlog", clock)
        self.state_log = CsvWriter(self.log_dir / "state.csv", STATE.columns, clock)
        self._every = max(1, round(cfg.plant.physics_rate_hz / cfg.plant.state_log_hz))
        self._clipped: tuple[RateCommand | None, tuple] = (None, ())  # (command, as clipped)

    def row_due(self, k: int) -> bool:
        """Physics step ``k`` writes a state row (one every ``physics_rate_hz / state_log_hz``)."""
        return k % self._every == 0

    def next_row_step(self, k: int) -> int:
        """The first step >= ``k`` that writes a state row."""
        return -(-k // self._every) * self._every

    def write_row(self, state: PlantState, command: RateCommand, px4: Px4State) -> None:
        """One state.csv row: the true state, the command as executed (clipped), PX4's status."""
        if self._clipped[0] is not command:  # a command is held over many rows
            self._clipped = (command, clip_command(self._vehicle, command.thrust_N,
                                                   np.asarray(command.body_rates)))
        thrust_c, rates_c = self._clipped[1]
        self.state_log.row(STATE.row(
            t=state.t, p=state.p, v=state.v, q=state.q, w=state.w, thrust=state.thrust_N,
            cmd_thrust=thrust_c, cmd_w=rates_c, armed=px4.armed, main_mode=px4.mode.main,
            sub_mode=px4.mode.sub, landed=px4.landed))

    def poll(self) -> None:
        """Flush what is due (every 100 ms of vehicle time)."""
        self.state_log.poll()
        self.tlog.poll()

    def close(self, counts: dict[str, object]) -> None:
        """Write ``counts.json`` and close the logs."""
        (self.log_dir / "counts.json").write_text(json.dumps(counts, indent=2) + "\n")
        self.state_log.close()
        self.tlog.close()
