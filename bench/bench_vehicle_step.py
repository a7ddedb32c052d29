"""Cost of one SITL vehicle physics step (``SitlVehicle.step``), stepped as fast as it goes.

An in-process vehicle of ``config/scenarios/sitl_paper.yaml`` on loopback sockets, flown by this
process as a ground station (1 Hz GCS HEARTBEAT, 50 Hz SET_ATTITUDE_TARGET, ARM, OFFBOARD; the
vehicle streams its telemetry and 100 Hz mocap to sockets drained here). Timed, as the mean wall
time of ``step(k)`` [us] over each phase: resting disarmed on the floor; airborne in OFFBOARD
(hovering with changing body rates); descending in AUTO.LAND after the setpoints stop (the
offboard-loss failsafe); and disarmed on the floor again. Also the ratio of the airborne step to
one 1 ms plant grid step (``RatePlant.advance`` by one step, what the vehicle's step once cost
at least).

``python -m bench.bench_vehicle_step`` prints the table.
"""

from __future__ import annotations

import math
import socket
import tempfile
import time
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from bench.bench_sitl import LOOPBACK, loopback_socket
from bench.table import Row, print_table
from gcs_hybrid.config import load_config
from gcs_hybrid.sim.dynamics import RateCommand, RatePlant
from sitl_plant.vehicle import SitlVehicle

CONFIG = Path(__file__).resolve().parents[1] / "config" / "scenarios" / "sitl_paper.yaml"
#: Phases [s of vehicle time]: floor until ARM, climb, hover (timed), descent after the
#: setpoints stop, floor after the disarm.
FLOOR_S = 3.0
OFFBOARD_AT_S = FLOOR_S + 1.3
CLIMB_S = 3.0
HOVER_S = 10.0
#: The hover must stay this high [m] (well off the floor).
MIN_HEIGHT_M = 0.3
#: The GCS's height hold: target [m], normalised thrust per m of height error and per m/s of
#: climb rate, the hover thrust (m g / max thrust).
HEIGHT_M = 1.0
HEIGHT_GAIN = 0.05
SPEED_GAIN = 0.08
HOVER_THRUST = 0.5728


def _drain(sock: socket.socket) -> None:
    while True:
        try:
            sock.recv(65535)
        except BlockingIOError:
            return


class _Gcs:
    """The ground station: sends to the vehicle's link port; holds the height HEIGHT_M with a
    PD law on the LOCAL_POSITION_NED it hears."""

    def __init__(self, sock: socket.socket, vehicle_addr: tuple[str, int]) -> None:
        self.sock = sock
        self.addr = vehicle_addr
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.reader = mavlink.MAVLink(None)
        self.z, self.vz = 0.0, 0.0  # the last LOCAL_POSITION_NED [m, m/s, NED]

    def listen(self) -> None:
        """Read what the vehicle sent (keeping its last position)."""
        while True:
            try:
                data = self.sock.recv(65535)
            except BlockingIOError:
                return
            for msg in self.reader.parse_buffer(data) or []:
                if msg.get_type() == "LOCAL_POSITION_NED":
                    self.z, self.vz = msg.z, msg.vz

    def thrust(self) -> float:
        """Normalised thrust: hover plus the PD law's correction towards HEIGHT_M."""
        correction = HEIGHT_GAIN * (self.z + HEIGHT_M) + SPEED_GAIN * self.vz
        return min(max(HOVER_THRUST + correction, 0.3), 0.8)

    def send(self, msg: mavlink.MAVLink_message) -> None:
        self.sock.sendto(bytes(msg.pack(self.mav)), self.addr)

    def command(self, cmd: int, p1: float, p2: float = 0.0) -> None:
        self.send(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, p1, p2, 0, 0, 0, 0, 0))

    def input_at(self, k: int, setpoints: bool) -> None:
        """What it sends before physics step k (1 kHz)."""
        if k % 1000 == 1:
            self.send(mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
        if setpoints and k % 20 == 0:
            t = k / 1000.0
            thrust = self.thrust()
            self.send(mavlink.MAVLink_set_attitude_target_message(
                k, 1, 1, 128, [1.0, 0.0, 0.0, 0.0], 0.1 * math.sin(2.0 * t),
                -0.1 * math.sin(3.0 * t), 0.3, thrust))


def _run_phase(vehicle: SitlVehicle, gcs: _Gcs, mocap: socket.socket, k0: int, k1: int,
               setpoints: bool, heights: list[float] | None = None) -> float:
    """Step k0..k1-1 with the GCS's input; the mean wall time of ``step`` [s]. ``heights``
    collects the height [m] every 0.5 s (read between steps, untimed)."""
    busy = 0.0
    clock = time.perf_counter
    for k in range(k0, k1):
        if k % 20 == 0:
            gcs.listen()
            _drain(mocap)
        gcs.input_at(k, setpoints)
        if heights is not None and k % 500 == 0:
            heights.append(-float(vehicle.physics.state.p[2]))
        start = clock()
        vehicle.step(k)
        busy += clock() - start
    return busy / (k1 - k0)


def _plant_step_s(n: int = 20000) -> float:
    """Mean wall time of one 1 ms grid step of the rate plant in flight [s]."""
    cfg = load_config(CONFIG)
    plant = RatePlant(cfg.vehicle, cfg.plant.__class__(floor=False))
    cmd = RateCommand(0.785, np.array([0.1, -0.1, 0.3]))
    start = time.perf_counter()
    for k in range(1, n + 1):
        plant.advance(k * 1e-3, cmd)
    return (time.perf_counter() - start) / n


def run() -> list[Row]:
    gcs_sock, mocap_sock = loopback_socket(), loopback_socket()
    cfg = load_config(CONFIG).replace({
        "plant.mavlink_url": f"udpout:{LOOPBACK}:{gcs_sock.getsockname()[1]}",
        "plant.mocap_url": f"udpout:{LOOPBACK}:{mocap_sock.getsockname()[1]}"})
    with tempfile.TemporaryDirectory() as log_dir:
        vehicle = SitlVehicle(cfg, Path(log_dir))
        gcs = _Gcs(gcs_sock, vehicle.link.sock.local_address)
        vehicle.loop.start()  # arrivals are stamped on its clock; the vehicle outruns it
        k_arm = round(FLOOR_S * 1000)
        floor = _run_phase(vehicle, gcs, mocap_sock, 1, k_arm, False)
        gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        k_offboard = round(OFFBOARD_AT_S * 1000)
        _run_phase(vehicle, gcs, mocap_sock, k_arm, k_offboard, True)
        gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1.0, 6.0)  # PX4 custom main mode OFFBOARD
        k_hover = k_offboard + round(CLIMB_S * 1000)
        _run_phase(vehicle, gcs, mocap_sock, k_offboard, k_hover, True)
        k_stop = k_hover + round(HOVER_S * 1000)
        heights: list[float] = []
        hover = _run_phase(vehicle, gcs, mocap_sock, k_hover, k_stop, True, heights)
        airborne = vehicle.px4.mode.name == "OFFBOARD" and min(heights) > MIN_HEIGHT_M
        k = k_stop
        descent_steps, descent = 0, 0.0
        while vehicle.px4.armed and k < k_stop + 20000:
            descent += _run_phase(vehicle, gcs, mocap_sock, k, k + 1, False)
            descent_steps += 1
            k += 1
        disarmed = not vehicle.px4.armed
        landed = _run_phase(vehicle, gcs, mocap_sock, k, k + 3000, False)
        vehicle.close()
    gcs_sock.close()
    mocap_sock.close()
    if not airborne:
        raise RuntimeError("bench_vehicle_step: the vehicle did not hover in OFFBOARD "
                           f"(heights {min(heights):.2f}..{max(heights):.2f} m)")
    if not disarmed:
        raise RuntimeError("bench_vehicle_step: the vehicle did not land and disarm")
    plant_step = _plant_step_s()
    return [
        ("step, on the floor disarmed", floor * 1e6, "us"),
        ("step, airborne in OFFBOARD", hover * 1e6, "us", "<= 30"),
        ("step, descending in AUTO.LAND", descent / max(descent_steps, 1) * 1e6, "us"),
        ("step, on the floor after the disarm", landed * 1e6, "us"),
        ("one plant grid step (1 ms)", plant_step * 1e6, "us"),
        ("airborne step / plant grid step", hover / plant_step, "x"),
    ]


if __name__ == "__main__":
    print_table(run(), "SITL vehicle step")
