"""The station's cleanup never stops the SITL vehicle flying. In simulated time
(``gcs-hybrid sitl``'s default), shortened (3 s of circle, a 2.5 s landing).

- A flight that ends with an error while the vehicle is in the air: the vehicle lands itself (its
  offboard-loss failsafe) and the plant exits by itself before the station stops it.
"""

from __future__ import annotations

import io

import numpy as np
import pytest

from gcs_hybrid.config import load_config
from gcs_hybrid.flight.sitl import run_sitl
from gcs_hybrid.runlog.flight_log import FlightLog

SCENARIO = "config/scenarios/sitl_paper.yaml"
SHORT = {"flight.duration_s": 3.0, "trajectory.landing_s": 2.5, "flight.status_hz": 0.5}


def test_a_flight_that_ends_with_an_error_in_the_air_lets_the_vehicle_land_first(
        tmp_path, monkeypatch):
    """A bug raised in the circle (the 300th control row, ~6 s after the takeoff's start): the
    error reaches the caller, after the vehicle landed itself and its plant exited by itself."""
    row = FlightLog.row

    def failing(self: FlightLog, values) -> None:  # type: ignore[no-untyped-def]
        if self.rows == 300:
            raise RuntimeError("a bug in the flight")
        row(self, values)

    monkeypatch.setattr(FlightLog, "row", failing)
    run = tmp_path / "run"
    run.mkdir()
    out = io.StringIO()
    with pytest.raises(RuntimeError, match="a bug in the flight"):
        run_sitl(load_config(SCENARIO, SHORT), run, out)
    assert ("sitl: the flight ended in its track phase, the vehicle last heard armed: it lands "
            "itself") in out.getvalue()
    assert "sitl: the plant exited by itself (status 0)" in out.getvalue()
    plant_out = (run / "plant" / "stdout.log").read_text()
    assert "stopped (landed and disarmed after offboard loss)" in plant_out, plant_out
    state = np.genfromtxt(run / "plant" / "state.csv", delimiter=",", names=True)
    t_error = float((run / "control.csv").read_text().splitlines()[-1].split(",", 1)[0])
    flying = state["t_s"] <= t_error
    assert state["z_m"][flying][-1] < -0.3  # it was in the air at the error
    assert state["z_m"][-1] > -0.05 and state["armed"][-1] == 0 and state["landed"][-1] == 1
