"""MAVProxy, headless, relays between the vehicle and a pymavlink ground station, and the ground
station arms it, enters OFFBOARD and flies it through the relay."""

from __future__ import annotations

import contextlib
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from tests.sitl_support import (
    LOOPBACK,
    PX4_OFFBOARD,
    STOP_TIMEOUT_S,
    GroundStation,
    Streamer,
    custom_mode,
    free_udp_port,
    plant_process,
)

#: Real-time flights run one at a time, on one worker (see pyproject.toml, [tool.pytest]).
pytestmark = pytest.mark.xdist_group("realtime")

MAVPROXY = Path(sys.executable).parent / "mavproxy.py"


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
            assert gcs.set_mode(PX4_OFFBOARD, tick=stream.tick)[0] == mavlink.MAV_RESULT_ACCEPTED
            command["thrust"] = 0.7
            stream.run_for(1.0)
            climbed = gcs.latest["LOCAL_POSITION_NED"].z
            command["thrust"] = 0.0
            heartbeat = gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT", 2.0, stream.tick)
            assert relay.poll() is None, "MAVProxy exited early"
        assert custom_mode(heartbeat) == (PX4_OFFBOARD, 0)
        assert climbed < -0.3, f"thrust 0.7 > hover for 1 s through the relay, yet z = {climbed}"
        assert plant.counts["input"]["messages_accepted"] > 50
    finally:
        gcs.close()
