"""MAVProxy, headless, relays between the vehicle and a pymavlink ground station, and the ground
station arms it, enters OFFBOARD and flies it through the relay."""

from __future__ import annotations

import contextlib
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from tests.sitl_support import (
    LOOPBACK,
    PX4_OFFBOARD,
    STOP_TIMEOUT_S,
    VEHICLE,
    GroundStation,
    Streamer,
    custom_mode,
    free_udp_port,
    plant_process,
)

#: Real-time flights run one at a time in each of two lanes (see pyproject.toml, [tool.pytest]).
pytestmark = pytest.mark.xdist_group("wallclock")

MAVPROXY = Path(sys.executable).parent / "mavproxy.py"
#: Collective thrust flown (normalised; above hover) and the climb it must give in its first
#: second, on the vehicle's clock [m].
THRUST = 0.7
CLIMB_IN_1S_M = 0.3
#: How long the thrust is flown [s]: the first second of it is checked.
THRUST_S = 1.5
#: Deadline of each wait for the relayed vehicle to get somewhere [s] (a failure's cost only).
WAIT_S = 10.0


def _enter_offboard(gcs: GroundStation, stream: Streamer) -> int:
    """DO_SET_MODE OFFBOARD while streaming, asked again while the vehicle denies it (its view of
    the stream, through the relay, not 1 s old yet), until WAIT_S; the last result."""
    end = time.monotonic() + WAIT_S
    while True:
        result = gcs.set_mode(PX4_OFFBOARD, tick=stream.tick)[0]
        if result != mavlink.MAV_RESULT_DENIED or time.monotonic() > end:
            return result
        stream.run_for(0.1)


@contextlib.contextmanager
def mavproxy(workdir: Path, master: str, out: str) -> Iterator[subprocess.Popen]:
    proc = subprocess.Popen(
        [sys.executable, str(MAVPROXY), f"--master={master}", f"--out={out}", "--daemon",
         "--non-interactive", "--default-modules=link,mode,cmdlong",
         f"--state-basedir={workdir}"],
        cwd=workdir, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        yield proc
    finally:
        proc.terminate()
        try:
            proc.communicate(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate(timeout=STOP_TIMEOUT_S)


@pytest.mark.skipif(not MAVPROXY.is_file(),
                    reason=f"{MAVPROXY} missing: make installs it (pip install --no-deps mavproxy)")
def test_a_ground_station_flies_it_through_a_mavproxy_relay(tmp_path: Path) -> None:
    relay_in = free_udp_port()
    gcs = GroundStation()
    try:
        with plant_process(tmp_path / "plant", f"udpout:{LOOPBACK}:{relay_in}") as plant, \
                mavproxy(tmp_path, f"udpin:{LOOPBACK}:{relay_in}",
                         f"udpout:{LOOPBACK}:{gcs.port}") as relay:
            gcs.wait_heartbeat(timeout_s=20.0)
            command = {"thrust": 0.0}
            stream = Streamer(gcs, lambda: ((0.0, 0.0, 0.0), command["thrust"]))
            assert gcs.arm(tick=stream.tick) == mavlink.MAV_RESULT_ACCEPTED
            stream.run_for(1.2)
            assert _enter_offboard(gcs, stream) == mavlink.MAV_RESULT_ACCEPTED
            command["thrust"] = THRUST
            thrust_at = time.monotonic()
            climbed = gcs.wait_for(lambda m: m.get_type() == "LOCAL_POSITION_NED"
                                   and m.z < -CLIMB_IN_1S_M, WAIT_S, stream.tick)
            stream.run_for(thrust_at + THRUST_S - time.monotonic())
            command["thrust"] = 0.0
            heartbeat = gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT", WAIT_S, stream.tick)
            assert relay.poll() is None, "MAVProxy exited early"
        assert climbed is not None, f"no {CLIMB_IN_1S_M} m climb relayed within {WAIT_S} s"
        assert heartbeat is not None and custom_mode(heartbeat) == (PX4_OFFBOARD, 0)
        # The climb on the vehicle's own clock (its state log, complete once it has stopped):
        # one second after the thrust command reached it through the relay.
        state = np.genfromtxt(plant.log_dir / "state.csv", delimiter=",", names=True)
        lifting = state["cmd_thrust_N"] > VEHICLE.mass_kg * VEHICLE.gravity_m_s2
        assert np.any(lifting)
        t_thrust = state["t_s"][np.argmax(lifting)]
        assert np.all(lifting[(state["t_s"] >= t_thrust) & (state["t_s"] <= t_thrust + 1.0)])
        assert state["t_s"][-1] >= t_thrust + 1.0, "the log ends within a second of the thrust"
        z_1s = np.interp(t_thrust + 1.0, state["t_s"], state["z_m"])
        print(f"MAVProxy relay: {-z_1s:.3f} m climbed in the first second of thrust {THRUST}")
        assert z_1s < -CLIMB_IN_1S_M, (
            f"thrust {THRUST} > hover for 1 s through the relay, yet z = {z_1s} m")
        assert plant.counts["input"]["messages_accepted"] >= len(stream.sent)
        assert len(stream.sent) > 50
    finally:
        gcs.close()
