"""Plant speed: the lockstep simulator advances the plant in 10 ms chunks for a 60 s flight.

``python -m bench.bench_plant`` prints median and p99 wall time per 10 ms advance [us] and
simulated seconds per wall second, for the rate plant in flight, the rate plant resting on the
floor (the per-step contact path) and the torque plant; plus the mocap capture cost.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from bench.table import print_table
from gcs_hybrid.config import MocapConfig, PlantConfig, VehicleConfig
from gcs_hybrid.rotations import quat_to_matrix
from gcs_hybrid.sim.dynamics import RateCommand, RatePlant, TorqueCommand, TorquePlant
from gcs_hybrid.sim.mocap import MocapEmulator

CHUNK_S = 0.01
FLIGHT_S = 60.0


def _time_flight(plant: RatePlant | TorquePlant, command_at, flight_s: float) -> np.ndarray:
    """Wall seconds of each 10 ms advance over ``flight_s`` simulated seconds."""
    n = round(flight_s / CHUNK_S)
    out = np.empty(n)
    clock = time.perf_counter
    for k in range(n):
        cmd = command_at(k * CHUNK_S)
        t_end = (k + 1) * CHUNK_S
        start = clock()
        plant.advance(t_end, cmd)
        out[k] = clock() - start
    return out


def _rows(name: str, per_chunk: np.ndarray) -> list[tuple[str, float, str]]:
    return [
        (f"{name}: 10 ms advance, median", float(np.median(per_chunk)) * 1e6, "us"),
        (f"{name}: 10 ms advance, p99", float(np.percentile(per_chunk, 99)) * 1e6, "us"),
        (f"{name}: simulated / wall", len(per_chunk) * CHUNK_S / float(per_chunk.sum()), "s/s"),
    ]


def run() -> list[tuple[str, float, str]]:
    vehicle = VehicleConfig()
    hover = vehicle.mass_kg * vehicle.gravity_m_s2

    def rate_cmd(t: float) -> RateCommand:
        return RateCommand(hover * (1.0 + 0.02 * math.sin(t)),
                           np.array([0.3 * math.sin(2 * t), 0.3 * math.cos(2 * t), 0.2]))

    def torque_cmd(t: float) -> TorqueCommand:
        return TorqueCommand(hover, np.array([1e-6 * math.sin(t), 1e-6 * math.cos(t), 0.0]))

    flying = PlantConfig(floor=False)  # never touches the floor: times the free-flight path
    rows: list[tuple[str, float, str]] = []
    rows += _rows("rate plant, flying",
                  _time_flight(RatePlant(vehicle, flying), rate_cmd, FLIGHT_S))
    on_floor = PlantConfig(initial_position_m=(0.0, 0.0, 0.0))
    rows += _rows("rate plant, on the floor",
                  _time_flight(RatePlant(vehicle, on_floor),
                               lambda t: RateCommand(0.0, np.zeros(3)), 10.0))
    rows += _rows("torque plant, flying",
                  _time_flight(TorquePlant(vehicle, replace(flying, model="torque")), torque_cmd,
                               10.0))
    mocap = MocapEmulator(MocapConfig())
    p, r = np.zeros(3), quat_to_matrix(np.array([1.0, 0.0, 0.0, 0.0]))
    times = mocap.capture_times(0.0, 60.0)
    start = time.perf_counter()
    for t in times:
        mocap.capture(float(t), p, r)
    rows.append(("mocap capture", (time.perf_counter() - start) / len(times) * 1e6, "us"))
    return rows


if __name__ == "__main__":
    print_table(run(), "plant")
