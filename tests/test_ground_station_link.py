"""The ground station's link: a flight through a MAVProxy relay, and MAVLink 2 signing (setpoints
from an unsigned or wrongly keyed sender do not move the plant: in simulated time, a pymavlink
ground station in lockstep with the plant)."""

from __future__ import annotations

import asyncio
import io
import socket
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import load_config
from gcs_hybrid.flight.flight import Flight
from gcs_hybrid.flight.sitl import free_udp_port, start_plant, stop_plant
from gcs_hybrid.mavlink.signing import enable_signing
from tests.sitl_support import (
    HOVER_THRUST,
    LOOPBACK,
    PX4_OFFBOARD,
    GroundStation,
    custom_mode,
    is_armed,
)
from tests.test_sitl_mavproxy import MAVPROXY, mavproxy

SCENARIO = "config/scenarios/sitl_paper.yaml"
#: Deadline for a running plant's state.csv to reach a vehicle time (flushed every 0.1 s of it)
#: [s, vehicle time].
STATE_WAIT_S = 0.5


# On the wall clock: MAVProxy runs on it.
@pytest.mark.xdist_group("wallclock")  # MAVProxy relays on the wall clock
@pytest.mark.skipif(not MAVPROXY.is_file(),
                    reason=f"{MAVPROXY} missing: make installs it (pip install --no-deps mavproxy)")
def test_the_paper_flight_through_a_mavproxy_relay(tmp_path):
    cfg = load_config(SCENARIO, {"flight.duration_s": 12.0, "flight.status_hz": 0.5,
                                 "trajectory.landing_s": 2.5})  # the landing is not under test
    relay_in, gcs_port, mocap_port = free_udp_port(), free_udp_port(), free_udp_port()
    run = tmp_path / "run"
    run.mkdir()
    gs_cfg = cfg.replace({"link.url": f"udpin:{LOOPBACK}:{gcs_port}",
                          "mocap_input.url": f"udpin:{LOOPBACK}:{mocap_port}"})
    flight = Flight(gs_cfg, run, io.StringIO())
    with mavproxy(tmp_path, f"udpin:{LOOPBACK}:{relay_in}", f"udpout:{LOOPBACK}:{gcs_port}"):
        plant = start_plant(cfg, run / "plant", relay_in, mocap_port)
        try:
            summary = asyncio.run(flight.run())
        finally:
            stop_plant(plant)
    assert summary["converged"], summary
    print(f"through MAVProxy: max |e| over the last 10 s "
          f"{1e3 * max(summary['max_abs_err_last_10s_m']):.1f} mm, RMS after 10 s "
          f"{1e3 * summary['rms_err_after_10s_m']:.2f} mm")
    assert max(summary["max_abs_err_last_10s_m"]) < 0.10
    phases = [line for line in (run / "events.jsonl").read_text().splitlines() if '"phase"' in line]
    assert '"disarmed"' in phases[-1]


def _key_file(tmp_path: Path, key: bytes) -> Path:
    path = tmp_path / f"key-{key[:2].hex()}"
    path.write_text(key.hex())
    return path


@pytest.fixture
def signed_plant(tmp_path):
    key = bytes(range(32))
    cfg = load_config(SCENARIO, {"plant.signing_key_file": str(_key_file(tmp_path, key)),
                                 "plant.start_on_floor": True})
    port = free_udp_port()
    gcs = GroundStation(port)
    plant_dir = tmp_path / "plant"
    with socket.create_server((LOOPBACK, 0)) as listener:
        plant = start_plant(cfg, plant_dir, port, free_udp_port(), listener.getsockname()[1])
        try:
            gcs.attach(listener, plant, plant_dir)
            gcs.wait_heartbeat()
            yield gcs, key, plant_dir
        finally:
            stop_plant(plant)
            gcs.close()


def _sign_outgoing(gcs: GroundStation, key: bytes) -> None:
    """Sign what ``gcs`` sends with ``key``; still read whatever comes back."""
    enable_signing(gcs.mav, key, gcs.unix())
    gcs.mav.signing.allow_unsigned_callback = lambda *_: True


def _flying(gcs: GroundStation) -> bool:
    """The vehicle's last HEARTBEAT says armed, in OFFBOARD."""
    hb = gcs.latest.get("HEARTBEAT")
    return hb is not None and is_armed(hb) and custom_mode(hb) == (PX4_OFFBOARD, 0)


def _try_to_fly(gcs: GroundStation, seconds: float) -> float:
    """Stream climb setpoints, from 1.2 s on ask for OFFBOARD and arming (again every 0.5 s
    until the vehicle says it is flying: a request the vehicle took for early is not the end),
    keep streaming; the vehicle time [s] of the last ATTITUDE heard (when the attempt ended)."""
    start = gcs.now()
    end, ask_at = start + seconds, start + 1.2
    while (now := gcs.now()) < end:
        gcs.setpoint((0.0, 0.0, 0.0), min(1.0, 1.5 * HOVER_THRUST))
        if now >= ask_at and not _flying(gcs):
            for cmd, params in ((mavlink.MAV_CMD_DO_SET_MODE, (1.0, 6.0)),
                                (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))):
                p = [*params, *([0.0] * (7 - len(params)))]
                gcs.send(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, *p))
            ask_at = now + 0.5
        gcs.pump(0.02)
    return gcs.latest["ATTITUDE"].time_boot_ms * 1e-3


def _state_until(gcs: GroundStation, plant_dir: Path, t_s: float) -> np.ndarray:
    """The running plant's state.csv (complete rows; it is flushed every 100 ms) once it holds
    the row of vehicle time ``t_s`` (``gcs`` keeping the time going meanwhile)."""
    end = gcs.now() + STATE_WAIT_S
    while True:
        text = (plant_dir / "state.csv").read_text()
        rows = text[:text.rfind("\n") + 1]
        if rows.count("\n") > 1:
            table = np.atleast_1d(np.genfromtxt(io.StringIO(rows), delimiter=",", names=True))
            if table["t_s"][-1] >= t_s:
                return table
        assert gcs.now() < end, f"state.csv has no row of t = {t_s} s after {STATE_WAIT_S} s"
        gcs.pump(0.02)


@pytest.mark.parametrize("sender_key", [None, bytes(32)], ids=["unsigned", "wrong key"])
def test_unsigned_or_wrongly_signed_setpoints_do_not_move_the_plant(signed_plant, sender_key):
    gcs, _, plant_dir = signed_plant
    if sender_key is not None:
        _sign_outgoing(gcs, sender_key)
    t_end = _try_to_fly(gcs, 2.5)
    state = _state_until(gcs, plant_dir, t_end)
    assert np.all(state["armed"] == 0)
    assert np.all(state["z_m"] == 0.0)
    heartbeat = gcs.latest["HEARTBEAT"]
    assert not heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED


def test_correctly_signed_setpoints_fly_it(signed_plant):
    gcs, key, plant_dir = signed_plant
    _sign_outgoing(gcs, key)
    t_end = _try_to_fly(gcs, 3.0)
    state = _state_until(gcs, plant_dir, t_end)
    flown = state[state["t_s"] <= t_end]
    assert flown["armed"][-1] == 1 and flown["z_m"][-1] < -0.05  # armed and climbing
