"""The paper's experiment (its circle, on the identified mQX, with the gains recommended for a real
flight: kw 10, jerk_psd 10) flown over a radio: `gcs-hybrid sitl` with a serial link opens a
pseudo-terminal pair, the plant talks through its emulated SiK-class radio pair at 57600 baud
(config/scenarios/sitl_radio.yaml: SiK's defaults, 1% of air packets lost each way) and the
ground station opens the other end with pymavlink, as it would a USB radio. The flight converges
and ends disarmed on the floor; the link budget printed in preflight is what the radio carried;
a radio too slow for 50 Hz setpoints is refused before arming.

One flight (a module fixture, 13 s of trajectory: ~29 s of wall time) and one refusal (~4 s).
"""

from __future__ import annotations

import io
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from gcs_hybrid.config import load_config
from gcs_hybrid.errors import NoGoError
from gcs_hybrid.flight.sitl import run_sitl

#: Its module-scoped fixtures are computed once: the whole module on one worker.
pytestmark = pytest.mark.xdist_group("test_serial_flight")


SCENARIO = "config/scenarios/sitl_radio.yaml"
GCS = [sys.executable, "-m", "gcs_hybrid.cli"]
FLIGHT_S = 13.0
#: RMS of the tracking-error norm after 10 s [m]. Measured over this radio with a busy core: 3.4-9.1
#: mm in 10 flights (UDP: ~2-3 mm; each setpoint spends ~25-95 ms in the radio); with the paper's
#: kw 40 it was 7.0-12.5 mm, and once 43.5 mm in a full suite (one 6.3 cm excursion after a lost
#: setpoint held a noisy rate command). 3 cm is the bound, a physical one.
RMS_ERR_AFTER_10S_M = 0.03
#: The GO / NO-GO table's row of the link budget: (up, down, load %, capacity, verdict).
BUDGET = re.compile(r"link_budget +(?P<verdict>GO|NO-GO) +(\d+) B/s up \+ (\d+) B/s down = "
                    r"(\d+)%[^<]*<= 100% of the radio's (\d+) B/s")
#: The budget's uplink is computed from the configured rates with the largest payloads: what
#: crossed the radio while setpoints streamed is within this of it (1% of packets are lost) ...
UPLINK_TOLERANCE = 0.05
#: ... and its downlink is the messages counted over 1 s in preflight at their largest frames,
#: where one 1 Hz HEARTBEAT and SYS_STATUS more or less is 76 B/s of ~640 (12%): the downlink
#: over the flight is within this of it. (Counted in bytes on the floor, where MAVLink 2 trims
#: the zero rates off ATTITUDE, it was 502 B/s against 607 in flight: 21% short.)
DOWNLINK_TOLERANCE = 0.15


def _frames(tlog: Path) -> list[tuple[float, int, int, str]]:
    """(wall time [s], source system, frame bytes, type) of each frame in a tlog."""
    conn = mavutil.mavlink_connection(str(tlog), robust_parsing=True)
    out = []
    try:
        while (msg := conn.recv_match()) is not None:
            if msg.get_type() != "BAD_DATA":
                out.append((msg._timestamp, msg.get_srcSystem(), len(msg.get_msgbuf()),
                            msg.get_type()))
    finally:
        conn.close()
    return out


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> dict:
    run = tmp_path_factory.mktemp("radio-flight") / "run"
    run.mkdir()
    cfg = load_config(SCENARIO, {"flight.duration_s": FLIGHT_S, "flight.status_hz": 0.5,
                                 "trajectory.landing_s": 2.5})  # the landing is not under test
    out = io.StringIO()
    start = time.monotonic()
    summary = run_sitl(cfg, run, out)
    wall = time.monotonic() - start
    print(f"radio flight: {wall:.1f} s of wall time")
    events = [json.loads(line) for line in (run / "events.jsonl").read_text().splitlines()]
    return {"run": run, "summary": summary, "out": out.getvalue(), "events": events,
            "counts": json.loads((run / "plant" / "counts.json").read_text())}


def test_it_flies_the_papers_experiment_over_the_radio(flight):
    summary, run = flight["summary"], flight["run"]
    phases = [e["phase"] for e in flight["events"] if e["event"] == "phase"]
    assert phases == ["preflight", "arming", "takeoff", "track", "land", "touchdown",
                      "disarmed"], flight["out"]
    assert "serial:" in flight["out"] and "radio.tty:57600" in flight["out"]
    radio = flight["counts"]["radio"]
    print(f"RMS tracking error after 10 s over the radio: "
          f"{1e3 * summary['rms_err_after_10s_m']:.1f} mm; radio {radio}")
    assert summary["converged"], flight["out"]
    assert summary["rms_err_after_10s_m"] <= RMS_ERR_AFTER_10S_M
    assert summary["failsafes"] == []
    state = np.genfromtxt(run / "plant" / "state.csv", delimiter=",", names=True)
    assert state["z_m"][-1] > -0.05 and state["armed"][-1] == 0  # on the floor, disarmed
    # It went through the radio: packets both ways, some lost (1%), none overflowed.
    for way in ("uplink", "downlink"):
        assert radio[way]["packets"] > 100 and radio[way]["overflow_bytes"] == 0
    assert radio["uplink"]["lost_packets"] > 0
    assert not (run / "radio.tty").exists()  # the plant removed its link


def test_the_link_budget_is_what_the_radio_carried(flight):
    """The preflight budget's bytes per second, both ways, against those that crossed the radio
    while the setpoints streamed (from the plant's tlog, whose bytes are the radio's)."""
    match = BUDGET.search(flight["out"])
    assert match, flight["out"]
    up, down, load, capacity = (int(x) for x in match.groups()[1:])
    assert capacity == 5760 and match["verdict"] == "GO"
    assert 50 < load <= 100 and "(over the margin)" in match.group(0)  # a 57600-baud radio: busy
    frames = _frames(flight["run"] / "plant" / "link.tlog")
    setpoints = [f[0] for f in frames if f[3] == "SET_ATTITUDE_TARGET"]
    t0, t1 = setpoints[0], setpoints[-1]

    def rate(system: int) -> float:
        return sum(f[2] for f in frames if f[1] == system and t0 <= f[0] < t1) / (t1 - t0)

    up_measured, down_measured = rate(255), rate(1)
    print(f"budget {up} B/s up, {down} B/s down; over the radio {up_measured:.0f} B/s up, "
          f"{down_measured:.0f} B/s down over {t1 - t0:.1f} s")
    assert up_measured == pytest.approx(up, rel=UPLINK_TOLERANCE)
    assert down_measured == pytest.approx(down, rel=DOWNLINK_TOLERANCE)
    # The tlog's bytes are the radio's: all the plant sent went into it; what the plant read
    # came out of it (less what was still on the way when it stopped: a few frames).
    radio = flight["counts"]["radio"]
    assert sum(f[2] for f in frames if f[1] == 1) == radio["downlink"]["offered_bytes"]
    read = sum(f[2] for f in frames if f[1] == 255)
    assert 0 <= radio["uplink"]["delivered_bytes"] - read <= 8 * 51


def test_a_radio_too_slow_for_the_setpoints_is_no_go_and_refused_before_arming(tmp_path):
    run = tmp_path / "run"
    done = subprocess.run([*GCS, "sitl", SCENARIO, "--out", str(run),
                           "--set", "link.url=serial:radio:9600"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == NoGoError.exit_status == 1, done.stdout + done.stderr
    assert done.stderr == ("gcs-hybrid: NO-GO: link_budget: not armed (see the table; --force "
                           "arms anyway)\n")
    match = BUDGET.search(done.stdout)
    assert match and match.group(5) == "960" and match["verdict"] == "NO-GO", done.stdout
    assert int(match.group(4)) > 100
    events = [json.loads(x) for x in (run / "events.jsonl").read_text().splitlines()]
    assert not any(e["event"] == "armed" for e in events)
    state = np.genfromtxt(run / "plant" / "state.csv", delimiter=",", names=True)
    assert np.all(state["armed"] == 0)
