"""A tlog written by MAVProxy (another ground station) is reviewed for what it holds.

MAVProxy runs headless on loopback with ``--master udpin`` on a free port; the test plays the
vehicle for a second through a pymavlink ``udpout`` (HEARTBEAT, ATTITUDE, LOCAL_POSITION_NED,
ATTITUDE_TARGET), then stops MAVProxy and reviews the tlog it wrote.
"""

from __future__ import annotations

import importlib.util
import math
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink import mavutil

from gcs_hybrid.review.metrics import run_metrics
from gcs_hybrid.review.run_reader import read_run

MAVPROXY = Path(sys.executable).with_name("mavproxy.py")


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(proc: subprocess.Popen) -> str:
    proc.terminate()
    try:
        out, _ = proc.communicate(timeout=5)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate(timeout=5)
    return out


def _fly_for(vehicle, seconds: float) -> None:
    """Stream as an ArduCopter in GUIDED would, at 50 Hz (heartbeat 5 Hz)."""
    t0 = time.monotonic()
    i = 0
    while (t := time.monotonic() - t0) < seconds:
        ms = int(1e3 * t)
        if i % 10 == 0:
            vehicle.mav.heartbeat_send(2, 3, 217, 4, 4)  # quadrotor, ArduPilot, GUIDED
        vehicle.mav.attitude_send(ms, 0.1, -0.05, 0.3 * t, 0.0, 0.0, 0.3)
        vehicle.mav.local_position_ned_send(ms, 0.5 * t, 1.0, -1.0, 0.5, 0.0, 0.0)
        vehicle.mav.attitude_target_send(ms, 0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.3, 0.55)
        i += 1
        time.sleep(0.02)


@pytest.fixture(scope="module")
def mavproxy_tlog(tmp_path_factory):
    if not MAVPROXY.exists():
        pytest.skip(f"MAVProxy is not installed in this environment ({MAVPROXY} missing): "
                    "pip install --no-deps mavproxy pyserial")
    if importlib.util.find_spec("serial") is None:
        pytest.skip("pyserial is not installed, and mavproxy.py imports it at start-up")
    work = tmp_path_factory.mktemp("mavproxy")
    tlog = work / "flight.tlog"
    port = _free_udp_port()
    proc = subprocess.Popen(
        [sys.executable, str(MAVPROXY), f"--master=udpin:127.0.0.1:{port}",
         f"--logfile={tlog}", f"--state-basedir={work}", "--daemon", "--non-interactive",
         "--default-modules=link"],
        cwd=work, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True)
    vehicle = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1,
                                         source_component=1)
    try:
        deadline = time.monotonic() + 15
        while not (tlog.exists() and tlog.stat().st_size > 0):  # MAVProxy is up and logging
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"MAVProxy did not start logging: {_stop(proc)[-500:]}")
            _fly_for(vehicle, 0.1)
        _fly_for(vehicle, 1.0)
    finally:
        vehicle.close()
        _stop(proc)
    return tlog


def test_a_mavproxy_tlog_is_reviewed_for_attitude_position_setpoints_and_modes(mavproxy_tlog):
    m = run_metrics(read_run(mavproxy_tlog))
    assert m["cut"] is False
    assert m["attitude_source"].startswith("tlog ATTITUDE (")
    assert m["position_source"].startswith("tlog LOCAL_POSITION_NED (")
    assert m["duration_s"] >= 0.9
    rates = {(r["message"], r["system"]): r for r in m["message_rates"]}
    for name in ("ATTITUDE", "LOCAL_POSITION_NED", "ATTITUDE_TARGET"):
        assert rates[name, 1]["count"] >= 40 and 20 < rates[name, 1]["rate_hz"] < 60, name
    assert ("HEARTBEAT", 255) in rates  # MAVProxy's own heartbeat is in its log too
    assert m["thrust_setpoint_min"] == m["thrust_setpoint_max"] == pytest.approx(0.55)
    assert m["tlog_modes"][0]["mode"] == "GUIDED" and m["tlog_modes"][0]["system"] == 1
    vehicle = next(x for x in m["link"] if x["system"] == 1)
    assert vehicle["lost"] == 0 and vehicle["received"] >= 150  # loopback loses nothing
    x_lo, x_hi = m["position_range_m"][0]
    assert x_hi - x_lo == pytest.approx(0.5 * 1.0, abs=0.2) and not math.isnan(x_lo)
