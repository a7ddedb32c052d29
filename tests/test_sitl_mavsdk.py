"""MAVSDK-Python (4.x, its asyncio API) finds the vehicle as a PX4 multicopter, reads its
attitude and position, arms it, and flies it with the offboard plugin's set_attitude_rate."""

from __future__ import annotations

import asyncio
import math
import time
from pathlib import Path

import numpy as np
import pytest

from tests.sitl_support import LOOPBACK, VEHICLE, free_udp_port, plant_process

pytest.importorskip("mavsdk", reason="mavsdk missing (test extras: pip install -e .[test])")
from mavsdk.asyncio import (  # noqa: E402
    Autopilot,
    ComponentType,
    Configuration,
    Mavsdk,
    Vehicle,
)
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.offboard import (  # noqa: E402
    AttitudeRate,
    OffboardAsync,
    OffboardError,
    OffboardResult,
)
from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync  # noqa: E402

#: Real-time flights run one at a time in each of two lanes (see pyproject.toml, [tool.pytest]).
pytestmark = pytest.mark.xdist_group("wallclock")

#: Collective thrust flown in OFFBOARD (normalised; above hover) and the climb it must give in
#: its first second, on the vehicle's clock [m].
THRUST = 0.7
CLIMB_IN_1S_M = 0.3
#: How long the thrust is flown from OFFBOARD on [s]: the first second of it is checked.
THRUST_S = 1.5
#: Deadline of each wait for the vehicle or MAVSDK to get somewhere [s] (a failure's cost only).
WAIT_S = 10.0


async def _until(probe, timeout_s: float, what: str):
    """Poll the coroutine factory ``probe`` until it returns something truthy."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        value = await probe()
        if value:
            return value
        await asyncio.sleep(0.05)
    raise AssertionError(f"{what} within {timeout_s} s")


async def _fly(port: int) -> dict:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(f"udpin://{LOOPBACK}:{port}")
        system = await sdk.first_autopilot(timeout_s=10.0)
        assert system is not None, "MAVSDK found no autopilot within 10 s"
        seen = {"autopilot": await system.autopilot_type(),
                "vehicle": await system.vehicle_type()}
        telemetry, action, offboard = (TelemetryAsync(system), ActionAsync(system),
                                       OffboardAsync(system))

        async def level_quaternion():
            q = await telemetry.attitude_quaternion()
            return q if math.isfinite(q.w) and abs(q.w - 1.0) < 1e-6 else None

        async def position():
            pv = await telemetry.position_velocity_ned()
            return pv if math.isfinite(pv.position.down_m) else None

        seen["quaternion"] = await _until(level_quaternion, 5.0, "no level attitude")
        seen["start"] = (await _until(position, 5.0, "no position")).position
        await action.arm()
        await offboard.set_attitude_rate(AttitudeRate(0.0, 0.0, 0.0, THRUST))
        await asyncio.sleep(1.2)  # PX4: a setpoint stream must exist before OFFBOARD ...
        await _start_offboard(offboard)  # ... asked again while it is denied for want of one
        seen["mode"] = await _until(
            lambda: _mode_is(telemetry, FlightMode.OFFBOARD), WAIT_S, "not in OFFBOARD")
        offboard_at = time.monotonic()

        async def climbed():
            pv = await telemetry.position_velocity_ned()
            return pv.position if pv.position.down_m < -CLIMB_IN_1S_M else None

        seen["end"] = await _until(climbed, WAIT_S, f"MAVSDK saw no {CLIMB_IN_1S_M} m climb")
        await asyncio.sleep(max(0.0, offboard_at + THRUST_S - time.monotonic()))
        await offboard.set_attitude_rate(AttitudeRate(0.0, 0.0, 0.0, 0.0))
        return seen


async def _start_offboard(offboard: OffboardAsync) -> None:
    """``offboard.start()``, again while PX4 denies it (its stream not 1 s old yet), to WAIT_S."""
    end = time.monotonic() + WAIT_S
    while True:
        try:
            await offboard.start()
            return
        except OffboardError as exc:
            if exc.result != OffboardResult.COMMAND_DENIED or time.monotonic() > end:
                raise
        await asyncio.sleep(0.1)


async def _mode_is(telemetry: TelemetryAsync, mode: FlightMode) -> bool:
    return await telemetry.flight_mode() == mode


def test_mavsdk_discovers_reads_and_flies_it_in_offboard(tmp_path) -> None:
    port = free_udp_port()
    with plant_process(tmp_path, f"udpout:{LOOPBACK}:{port}") as plant:
        seen = asyncio.run(asyncio.wait_for(_fly(port), timeout=60.0))
    assert seen["autopilot"] == Autopilot.PX4
    assert seen["vehicle"] == Vehicle.MULTICOPTER
    start, end = seen["start"], seen["end"]
    assert (start.north_m, start.east_m, start.down_m) == pytest.approx((0.0, 1.0, 0.0), abs=1e-3)
    assert end.down_m < -CLIMB_IN_1S_M
    # The climb on the vehicle's own clock (its state log, complete once it has stopped): one
    # second after it entered OFFBOARD under MAVSDK's thrust.
    state = np.genfromtxt(Path(plant.log_dir) / "state.csv", delimiter=",", names=True)
    assert np.any(state["main_mode"] == 6)
    t_offboard = state["t_s"][np.argmax(state["main_mode"] == 6)]
    assert state["t_s"][-1] >= t_offboard + 1.0, "the log ends within a second of OFFBOARD"
    first_s = (state["t_s"] >= t_offboard) & (state["t_s"] <= t_offboard + 1.0)
    assert np.all(state["cmd_thrust_N"][first_s] > VEHICLE.mass_kg * VEHICLE.gravity_m_s2)
    z_1s = np.interp(t_offboard + 1.0, state["t_s"], state["z_m"])
    print(f"MAVSDK: {-z_1s:.3f} m climbed in the first second of OFFBOARD")
    assert z_1s < -CLIMB_IN_1S_M, f"thrust {THRUST} > hover for 1 s, yet z = {z_1s} m"
    assert plant.counts["input"]["messages_accepted"] > 20
