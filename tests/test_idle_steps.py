"""A SITL flight in simulated time is deterministic, and passing idle physics steps
(:mod:`sitl_plant.idle_steps`) changes nothing: one scenario and seed flown twice, with
``plant.pass_idle_steps`` and without, logs the same on both sides (control.csv, events.jsonl,
summary.json, the vehicle's state.csv), value for value: only the wall-time figures and the
loopback ports (chosen free each run, named in a pre-flight check's text) differ. The scenario
goes through what sets the vehicle's timers and queues: uplink and downlink latency and loss, a
mocap dropout, an uplink outage long enough for PX4's offboard-loss failsafe (AUTO.LAND then
steps every step), the landing and the touchdown."""

from __future__ import annotations

import io
import json
import math
import re
from fractions import Fraction
from pathlib import Path
from types import SimpleNamespace

from hypothesis import given
from hypothesis import strategies as st

from gcs_hybrid.config import MocapConfig, load_config
from gcs_hybrid.flight.sitl import run_sitl
from sitl_plant.idle_steps import IdleSteps, first_step_at_or_after, step_at_or_before
from sitl_plant.mocap_stream import MocapStream
from sitl_plant.px4_state import Px4State
from sitl_plant.telemetry import StreamSchedule

FAULTS = {"flight.duration_s": 6.0, "trajectory.landing_s": 2.5, "flight.status_hz": 0.5,
          "plant.link.uplink_latency_s": 0.013, "plant.link.downlink_latency_s": 0.007,
          "plant.link.uplink_loss": 0.05, "plant.link.downlink_loss": 0.05,
          "mocap.dropouts_s": [[6.0, 6.15]]}
_PORT = re.compile(r"127\.0\.0\.1:\d+")
#: The summary's wall-clock figures (how long the run took on this machine).
WALL_KEYS = {"wall_s", "realtime_factor"}


def _fly(tmp_path: Path, name: str, pass_idle: bool, extra: dict) -> Path:
    run = tmp_path / name
    run.mkdir()
    cfg = load_config("config/scenarios/sitl_paper.yaml",
                      {**FAULTS, **extra, "plant.pass_idle_steps": pass_idle})
    run_sitl(cfg, run, io.StringIO())
    return run


def _vehicle_log(run: Path, t_end: float) -> list[str]:
    """The vehicle's state rows to the flight's end (after it, the vehicle runs on alone until
    the station's SIGTERM reaches it, a moment of wall time later)."""
    return [line for line in (run / "plant" / "state.csv").read_text().splitlines()
            if line[0].isalpha() or float(line.split(",", 1)[0]) <= t_end]


def _same_flight(tmp_path: Path, extra: dict) -> dict:
    """Fly with idle steps passed and with every step run; the vehicle's counts."""
    passed = _fly(tmp_path, "passed", True, extra)
    every = _fly(tmp_path, "every", False, extra)
    assert (passed / "control.csv").read_bytes() == (every / "control.csv").read_bytes()
    events = [_PORT.sub("PORT", (run / "events.jsonl").read_text()) for run in (passed, every)]
    assert events[0] == events[1]
    summaries = [{k: v for k, v in json.loads(_PORT.sub("PORT", (run / "summary.json")
                                                        .read_text())).items()
                  if k not in WALL_KEYS} for run in (passed, every)]
    assert summaries[0] == summaries[1]
    counts = [json.loads((run / "plant" / "counts.json").read_text()) for run in (passed, every)]
    # To the end of the flight or of the vehicle, whichever came first.
    t_end = min(json.loads(events[0].splitlines()[-1])["t"], counts[0]["vehicle_time_s"])
    rows = [_vehicle_log(run, t_end) for run in (passed, every)]
    assert len(rows[0]) > 100 * t_end and rows[0] == rows[1]
    loops = [c["realtime"] for c in counts]
    assert loops[1]["steps_passed"] == 0
    # Most steps before the autoland are passed; the autoland steps every step. Measured: 49 %
    # while the station ignored the vehicle's AUTO.LAND (the flight ended 10.7 s in), 35 % since
    # it hands the vehicle over at once and waits for its landing (14.4 s, 5.4 s of AUTO.LAND).
    assert loops[0]["steps_passed"] > 0.3 * (loops[0]["steps"] + loops[0]["steps_passed"])
    return counts[0]


def test_a_faulty_flight_flown_twice_logs_the_same_with_idle_steps_passed_or_not(
        tmp_path: Path) -> None:
    counts = _same_flight(tmp_path, {"plant.link.uplink_outages_s": [[8.0, 9.5]]})
    assert counts["uplink_lost"] > 0 and counts["downlink_lost"] > 0
    assert counts["mocap"]["dropped_scheduled"] > 0
    assert counts["offboard_losses_s"]  # AUTO.LAND flew it down


@given(st.integers(0, 10**7), st.integers(1, 997), st.sampled_from([100.0, 250.0, 1000.0]))
def test_the_first_step_at_or_after_a_time_is_the_grids_and_the_step_before_it_is_earlier(
        n: int, d: int, rate_hz: float) -> None:
    t = n / d  # [s], on the grid or between two steps
    k = first_step_at_or_after(t, rate_hz)
    exact = Fraction(n, d) * Fraction(rate_hz)  # t in steps, exactly
    assert k == math.ceil(exact) or (k == math.floor(exact) and exact - k < Fraction(1, 10**8))
    if exact == math.floor(exact):  # on the grid: its step, as the step at or before it
        assert k == step_at_or_before(t, rate_hz) == exact


def _idle_vehicle(mocap: MocapStream, streams: StreamSchedule) -> SimpleNamespace:
    """A vehicle on the floor, disarmed, with nothing queued: only ``mocap`` and ``streams``
    are ever due (and a state row every 1,000 steps)."""
    never = SimpleNamespace(next_due=lambda: math.inf)
    return SimpleNamespace(
        cfg=SimpleNamespace(plant=SimpleNamespace(physics_rate_hz=1000.0)),
        physics=SimpleNamespace(defer=True, contact_fixed_until=lambda on_floor: math.inf),
        ports=SimpleNamespace(mocap=mocap, injection=never,
                              link=SimpleNamespace(uplink=never, downlink=never)),
        encoder=SimpleNamespace(schedule=streams),
        px4=Px4State(1.0, landed=True),
        logs=SimpleNamespace(next_row_step=lambda k: -(-k // 1000) * 1000))


def _first_busy(mocap_hz: float, stream_hz: float) -> int:
    """The first busy step from step 1 of an idle vehicle whose mocap captures at ``mocap_hz``
    (the first at one period) and whose one stream went out at 0 at ``stream_hz``."""
    streams = StreamSchedule({"A": stream_hz}, 0.0)
    streams.due(0.0)
    idle = IdleSteps(_idle_vehicle(MocapStream(MocapConfig(rate_hz=mocap_hz), 0.0), streams),
                     enabled=True)
    idle.ran(on_floor=True)
    return idle.first_busy(1)


def test_the_steps_before_a_mocap_capture_or_a_stream_between_two_steps_are_passed() -> None:
    assert _first_busy(100.0, 0.0) == 10  # the capture at 0.01 s (was the step before)
    assert _first_busy(10.0, 30.0) == 34  # the stream at 1/30 s, between steps 33 and 34
    assert _first_busy(10.0, 50.0) == 20  # at 0.02 s, on the grid
