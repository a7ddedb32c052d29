"""What every part of a flight shares: the config as flown, the clock and the run time, the log
(events) and the operator's console; and the connections to the vehicle and the mocap."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from gcs_hybrid.clock import Clock
from gcs_hybrid.clock.wall import Stopwatch
from gcs_hybrid.config import Config
from gcs_hybrid.mavlink.commands import Commander
from gcs_hybrid.mavlink.echo import SetpointEcho, echoes
from gcs_hybrid.mavlink.link import MavlinkLink
from gcs_hybrid.mavlink.timesync import TimeSync
from gcs_hybrid.mavlink.vehicle_state import VehicleTelemetry
from gcs_hybrid.mocap.mavlink_source import MavlinkMocapSource
from gcs_hybrid.mocap.motioncapture_source import MotionCaptureSource
from gcs_hybrid.runlog.flight_log import FlightLog


class Context:
    """``cfg`` (as flown), ``clock()`` [s] (the flight's :class:`~gcs_hybrid.clock.Clock`, also
    what it waits on), the run's start ``t_start`` (clock time [s]), the run directory, its
    ``log`` and the console ``out``."""

    def __init__(self, cfg: Config, clock: Clock, run_dir: Path, log: FlightLog,
                 out: TextIO) -> None:
        self.cfg, self.clock, self.run_dir, self.log, self.out = cfg, clock, run_dir, log, out
        self.start()

    def start(self) -> None:
        """The run starts now: run time 0, and the wall clock's stopwatch (``wall``) from 0."""
        self.t_start = self.clock()
        self.wall = Stopwatch()

    def t(self, now: float | None = None) -> float:
        """Run time [s]: since the flight started (the time of every log line and event)."""
        return (self.clock() if now is None else now) - self.t_start

    def event(self, event: str, **fields: Any) -> None:
        self.log.event(self.t(), event, **fields)

    def say(self, text: str) -> None:
        print(text, file=self.out, flush=True)


@dataclass(frozen=True)
class Connections:
    """The flight's link to the vehicle, what it hears and asks of it, the mocap source, and the
    vehicle's echo of the setpoints (None: not compared)."""

    link: MavlinkLink
    telemetry: VehicleTelemetry
    commander: Commander
    timesync: TimeSync
    mocap: MavlinkMocapSource | MotionCaptureSource
    echo: SetpointEcho | None = None

    @classmethod
    def over(cls, cfg: Config, link: MavlinkLink, event: Callable[..., None]) -> Connections:
        """The connections over ``link``: telemetry (its changes to ``event(kind, **data)``),
        commands, TIMESYNC, the configured mocap source and, where the autopilot echoes its
        setpoints, the setpoint echo (a foreign one logged as ``foreign_setpoint``)."""
        telemetry = VehicleTelemetry(link, cfg.link.autopilot,
                                     lambda kind, data: event(kind, **data))
        timesync = TimeSync(link)
        echo = (SetpointEcho(link, lambda text: event("foreign_setpoint", text=text))
                if echoes(cfg.link.autopilot) else None)
        return cls(link, telemetry, Commander(link, telemetry), timesync,
                   make_mocap_source(cfg, timesync.vehicle_to_local, link.clock), echo)

    async def close(self) -> None:
        self.mocap.close()
        await self.timesync.close()
        await self.link.close()

    def silent_s(self, now: float) -> float:
        """How long [s] the vehicle has been silent at clock time ``now`` (inf: never heard)."""
        heard = self.link.last_heard
        return float("inf") if heard is None else now - heard


def make_mocap_source(cfg: Config, vehicle_to_local: Callable[[float], float | None],
                      clock: Clock) -> MavlinkMocapSource | MotionCaptureSource:
    """The configured mocap source (``mocap_input.source``) on the flight's ``clock``."""
    if cfg.mocap_input.source == "mavlink":
        return MavlinkMocapSource(cfg.mocap_input, vehicle_to_local, clock,
                                  link_target=cfg.link.target_system)
    return MotionCaptureSource(cfg.mocap_input, clock)
