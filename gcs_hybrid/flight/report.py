"""What a flight reports: the one-line status at ``flight.status_hz`` and the summary
(summary.json) of what was flown, read back from control.csv by name."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from gcs_hybrid.flight.console import Status, status_line
from gcs_hybrid.flight.context import Connections, Context
from gcs_hybrid.flight.control_step import ControlStep
from gcs_hybrid.flight.course import Course
from gcs_hybrid.flight.ending import Ending, flight_ending, log_lost_ending
from gcs_hybrid.flight.mocap_intake import MocapIntake
from gcs_hybrid.flight.operator import OperatorSignals
from gcs_hybrid.flight.phases import Phase
from gcs_hybrid.flight.response import FailsafeResponse
from gcs_hybrid.runlog.flight_log import FlightLog
from gcs_hybrid.runlog.schema import CONTROL
from gcs_hybrid.runlog.summary import table_summary, unwrapped_yaw


class Report:
    """The status line and the summary, from the flight's parts."""

    def __init__(self, ctx: Context, conn: Connections, course: Course, intake: MocapIntake,
                 control: ControlStep, response: FailsafeResponse,
                 operator: OperatorSignals) -> None:
        self.ctx, self.conn, self.course, self.intake = ctx, conn, course, intake
        self.control, self.response, self.operator = control, response, operator
        self._link_prev = (ctx.clock(), 0)  #: (clock time, messages) at the last status line

    def status(self, t: float, phase: Phase) -> None:
        """Print the status line at run time ``t`` [s]."""
        frame, err = self.intake.frame, math.nan
        if self.course.ref is not None and frame is not None:
            err = float(np.linalg.norm(frame.position
                                       - self.course.at(self.ctx.t(frame.t_capture)).p))
        recent = self.control.latency.recent
        self.ctx.say(status_line(Status(
            phase=phase, t=t, error_m=err, h=self.control.ctrl.state.h,
            mocap_hz=self.conn.mocap.stats.rate_hz, link_hz=self._link_rate(),
            loop_ms=1e3 * float(np.median(recent)) if recent else 0.0,
            mode=self.conn.telemetry.state.mode)))

    def _link_rate(self) -> float:
        """Messages per second from the vehicle since the previous status line."""
        total = sum(self.conn.link.stats.received.values())
        now = self.ctx.clock()
        then, before = self._link_prev
        self._link_prev = (now, total)
        return (total - before) / max(now - then, 1e-9)

    def _vehicle_at_end(self) -> str:
        """The vehicle's last known state, for the ending's line."""
        silent_s = self.conn.silent_s(self.ctx.clock())
        if silent_s > self.ctx.cfg.link.link_timeout_s:
            return f"the vehicle not heard for {silent_s:.1f} s (its own failsafe acts)"
        return "still armed" if self.conn.telemetry.state.armed else "disarmed"

    def summary(self) -> dict[str, Any]:
        ctx, conn, mocap, link = self.ctx, self.conn, self.conn.mocap, self.conn.link
        # Those counted since the loop's last check (during the disarm's wait) too.
        self.intake.log_rejections(mocap.stats.rejected)
        summary = self._tracking()
        lat = self.control.latency
        first = self.intake.first_receive
        flown = max(ctx.clock() - (ctx.t_start if first is None else first), 1e-9)
        summary.update({
            "latency_p50_ms": 1e3 * lat.percentile(50),
            "latency_p99_ms": 1e3 * lat.percentile(99),
            "latency_max_ms": 1e3 * lat.max_s if lat.count else math.nan,
            "mocap_rate_hz": mocap.stats.accepted / flown,
            "missed_frames": mocap.stats.dropped,
            "late_frames": self.intake.late,
            "mocap_rejected": self.intake.rejected(mocap.stats.rejected),
            "failsafes": [f.kind for f in self.response.failsafes],
            "link_messages": sum(link.stats.received.values()),
            "link_rejected": dict(sorted(link.stats.rejected.items())),
            "link_bad_frames": link.stats.bad,
            "link_foreign_messages": link.stats.foreign,
            # ATTITUDE_TARGETs compared with the setpoints sent (0: the second-sender check
            # never ran: the vehicle does not stream them).
            "setpoint_echoes": 0 if conn.echo is None else conn.echo.echoes,
            "timesync_rtt_ms": (1e3 * conn.timesync.rtt_s if conn.timesync.rtt_s is not None
                                else math.nan),
            "level": ctx.cfg.controller.level, "h0": ctx.cfg.controller.h0,
            "simulated_time": ctx.clock.simulated, "wall_s": (wall_s := ctx.wall.elapsed()),
            "realtime_factor": ctx.t() / wall_s,
        })
        ending = flight_ending(self.response.failsafes, self._vehicle_at_end(),
                               self.operator.first, self.response.error)
        summary["ending"] = {"exit_status": ending.exit_status, "text": ending.text}
        return summary

    def _tracking(self) -> dict[str, Any]:
        """The tracking figures of control.csv (none without a control step)."""
        table = read_table(self.ctx.log)
        if not len(table):
            return {}
        tr = self.ctx.cfg.trajectory
        t_to = self.course.t_takeoff or 0.0
        summary = table_summary(CONTROL, table, self.control.ctrl.state.jumps,
                                t_to + tr.takeoff_s, t_to + tr.land_at_s)
        # The yaw correction starts with the takeoff: count it from there.
        early = CONTROL.column(table, "t") <= t_to + tr.takeoff_s + 10.0
        yaw = unwrapped_yaw(CONTROL.quantity(table[early], "q"))
        summary["yaw_travel_deg"] = float(np.degrees(yaw[-1] - yaw[0]))
        return summary


def read_table(log: FlightLog) -> np.ndarray:
    """The control table written so far (:meth:`FlightLog.table_rows`): (N, CONTROL.width)."""
    rows = log.table_rows()
    if not rows:  # no control step was flown
        return np.zeros((0, CONTROL.width))
    return np.genfromtxt(rows, delimiter=",").reshape(-1, CONTROL.width)


def with_lost_logs(summary: dict[str, Any], lost: Mapping[str, str]) -> None:
    """Name in ``summary`` the run log's files ``lost`` (``log_lost``: name -> error) and make
    its ``ending`` say so (:func:`~gcs_hybrid.flight.ending.log_lost_ending`); nothing lost,
    nothing changed."""
    if not lost:
        return
    summary["log_lost"] = dict(lost)
    before = summary["ending"]
    ending = log_lost_ending(Ending(before["exit_status"], before["text"]), lost)
    summary["ending"] = {"exit_status": ending.exit_status, "text": ending.text}
