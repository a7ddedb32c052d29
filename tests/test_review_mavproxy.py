"""A tlog written by MAVProxy (another ground station) is reviewed for what it holds.

MAVProxy runs headless on loopback with ``--master udpin`` on a free port; the test plays the
vehicle through a pymavlink ``udpout`` for a fixed count of 50 Hz frames (HEARTBEAT, ATTITUDE,
LOCAL_POSITION_NED, ATTITUDE_TARGET; their times and values from the frame's index, not from a
clock), waits until MAVProxy's tlog holds the last of them (MAVProxy flushes its log only with
``flushlogs`` set, and loses what it has not written when stopped), then stops it and reviews
the tlog it wrote.
"""

from __future__ import annotations

import importlib.util
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink import mavutil

from gcs_hybrid.flight.sitl import free_udp_port
from gcs_hybrid.review.metrics import run_metrics
from gcs_hybrid.review.run_reader import read_run
from gcs_hybrid.review.tlog import read_tlog

#: MAVProxy relays on the wall clock: in the wall-clock lane (one at a time, raised priority).
pytestmark = pytest.mark.xdist_group("wallclock")

MAVPROXY = Path(sys.executable).with_name("mavproxy.py")
#: Frames of the reviewed flight, one every PERIOD_S [s] of its own time (a HEARTBEAT every 10th).
N_FRAMES = 50
PERIOD_S = 0.02
#: The longest wait for MAVProxy to log the flight's last frame [s, wall].
LOGGED_WAIT_S = 30.0


def _logged_to(tlog: Path, ms: int) -> bool:
    """Whether ``tlog`` holds a LOCAL_POSITION_NED stamped ``ms`` [ms] or later."""
    pos = read_tlog(tlog).messages.get("LOCAL_POSITION_NED") if tlog.exists() else None
    return pos is not None and bool((pos.fields["time_boot_ms"] >= ms).any())


def _stop(proc: subprocess.Popen) -> str:
    proc.terminate()
    try:
        out, _ = proc.communicate(timeout=5)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate(timeout=5)
    return out


def _fly(vehicle, frames: int) -> None:
    """Stream ``frames`` frames as an ArduCopter in GUIDED would, at 50 Hz (heartbeat 5 Hz):
    frame i at t = i PERIOD_S of the flight's own time, sent on monotonic deadlines."""
    start = time.monotonic()
    for i in range(frames):
        t = i * PERIOD_S
        ms = round(1e3 * t)
        if i % 10 == 0:
            vehicle.mav.heartbeat_send(2, 3, 217, 4, 4)  # quadrotor, ArduPilot, GUIDED
        vehicle.mav.attitude_send(ms, 0.1, -0.05, 0.3 * t, 0.0, 0.0, 0.3)
        vehicle.mav.local_position_ned_send(ms, 0.5 * t, 1.0, -1.0, 0.5, 0.0, 0.0)
        vehicle.mav.attitude_target_send(ms, 0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.3, 0.55)
        time.sleep(max(0.0, start + (i + 1) * PERIOD_S - time.monotonic()))


@pytest.fixture(scope="module")
def mavproxy_tlog(tmp_path_factory):
    if not MAVPROXY.exists():
        pytest.skip(f"MAVProxy is not installed in this environment ({MAVPROXY} missing): "
                    "pip install --no-deps mavproxy pyserial")
    if importlib.util.find_spec("serial") is None:
        pytest.skip("pyserial is not installed, and mavproxy.py imports it at start-up")
    work = tmp_path_factory.mktemp("mavproxy")
    tlog = work / "flight.tlog"
    port = free_udp_port()
    proc = subprocess.Popen(
        [sys.executable, str(MAVPROXY), f"--master=udpin:127.0.0.1:{port}",
         f"--logfile={tlog}", f"--state-basedir={work}", "--daemon", "--non-interactive",
         "--default-modules=link", "--cmd=set flushlogs 1"],
        cwd=work, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True)
    vehicle = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1,
                                         source_component=1)
    try:
        deadline = time.monotonic() + 15
        while not (tlog.exists() and tlog.stat().st_size > 0):  # MAVProxy is up and logging
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"MAVProxy did not start logging: {_stop(proc)[-500:]}")
            _fly(vehicle, 5)
        _fly(vehicle, N_FRAMES)
        last_ms = round(1e3 * (N_FRAMES - 1) * PERIOD_S)
        deadline = time.monotonic() + LOGGED_WAIT_S
        while not _logged_to(tlog, last_ms):  # a bounded wait for an outcome, not a race
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"MAVProxy did not log the last frame: {_stop(proc)[-500:]}")
            time.sleep(0.1)
    finally:
        vehicle.close()
        _stop(proc)
    return tlog


def test_a_mavproxy_tlog_is_reviewed_for_attitude_position_setpoints_and_modes(mavproxy_tlog):
    m = run_metrics(read_run(mavproxy_tlog))
    assert m["cut"] is False
    assert m["attitude_source"].startswith("tlog ATTITUDE (")
    assert m["position_source"].startswith("tlog LOCAL_POSITION_NED (")
    assert m["duration_s"] >= (N_FRAMES - 1) * PERIOD_S  # the last frame no earlier than due
    rates = {(r["message"], r["system"]): r for r in m["message_rates"]}
    for name in ("ATTITUDE", "LOCAL_POSITION_NED", "ATTITUDE_TARGET"):
        assert rates[name, 1]["count"] >= N_FRAMES and 20 < rates[name, 1]["rate_hz"] < 60, name
    assert ("HEARTBEAT", 255) in rates  # MAVProxy's own heartbeat is in its log too
    assert m["thrust_setpoint_min"] == m["thrust_setpoint_max"] == pytest.approx(0.55)
    assert m["tlog_modes"][0]["mode"] == "GUIDED" and m["tlog_modes"][0]["system"] == 1
    vehicle = next(x for x in m["link"] if x["system"] == 1)
    # Loopback loses nothing: every frame of the flight (3 messages, a HEARTBEAT every 10th).
    assert vehicle["lost"] == 0 and vehicle["received"] >= 3 * N_FRAMES + N_FRAMES // 10
    x_lo, x_hi = m["position_range_m"][0]  # x = 0.5 m/s t, from frame 0 to frame N_FRAMES - 1
    assert x_hi - x_lo == pytest.approx(0.5 * (N_FRAMES - 1) * PERIOD_S, abs=1e-6)
    assert not math.isnan(x_lo)
