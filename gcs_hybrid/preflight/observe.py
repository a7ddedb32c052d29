"""The dry-run window: what the vehicle and the mocap show, gathered from the live connections
into :class:`~gcs_hybrid.preflight.observations.Observations`, with a status line at
``flight.status_hz`` meanwhile.

The window opens when the link and the mocap source start and ends ``window_s`` after the
vehicle's first HEARTBEAT (``link.connect_timeout_s`` without one: ``flight.preflight_s`` before
arming, ``flight.dry_run_s`` in a dry run), once the TIMESYNC exchange, a SYS_STATUS and two
mocap frames are in, for at most ``flight.preflight_wait_s`` more: the checks get
what they need by counts, and a stream that is missing costs a bounded wait. The link budget's
downlink is counted from the first HEARTBEAT to the end.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.errors import LinkError
from gcs_hybrid.flight.context import Connections, Context
from gcs_hybrid.mocap.pipeline import PoseFrame
from gcs_hybrid.preflight.observations import (
    AttitudeSample,
    HeartbeatSeen,
    LinkSeen,
    MocapSeen,
    Observations,
)

#: TIMESYNC round trips the window waits for.
MIN_EXCHANGES = 3
#: The window's sleep between looks at the counts [s].
TICK_S = 0.05


def dry_run_line(t: float, obs: Observations, mode: str, link_hz: float) -> str:
    """The live status line of the dry run at ``t`` [s] since its start (pure formatting)."""
    hb = obs.link.heartbeat
    vehicle = "not heard" if hb is None else f"{mode} {'ARMED' if hb.armed else 'disarmed'}"
    rtt = "--" if obs.link.rtt_s is None else f"{1e3 * obs.link.rtt_s:.1f}"
    battery = "--" if obs.battery_v is None else f"{obs.battery_v:.2f}"
    frames = obs.mocap.frames
    where = ("not seen" if not frames
             else "[" + ", ".join(f"{x:+.2f}" for x in frames[-1].position) + "] m")
    return (f"dry-run   t={t:5.1f}s  vehicle {vehicle}  link {link_hz:5.1f}msg/s  rtt {rtt}ms  "
            f"mocap {len(frames)} frames {where}  battery {battery}V")


class Observer:
    """Gathers the observations over ``window_s`` [s]; ``frames`` is the list the flight's mocap
    pump appends to."""

    def __init__(self, ctx: Context, conn: Connections, frames: list[PoseFrame],
                 window_s: float) -> None:
        self.ctx, self.conn, self.frames, self.window_s = ctx, conn, frames, window_s
        self.attitude: list[AttitudeSample] = []
        self.heartbeat: Any = None
        self.heartbeats = 0
        self._received0: Counter = Counter()
        self._t_heard: float | None = None

    def _on_heartbeat(self, msg: Any) -> None:
        if (msg.type != mavlink.MAV_TYPE_GCS
                and msg.get_srcComponent() == self.ctx.cfg.link.target_component):
            self.heartbeat, self.heartbeats = msg, self.heartbeats + 1
            if self._t_heard is None:
                self._t_heard = self.ctx.clock()
                self._received0 = Counter(self.conn.link.stats.received)

    def _on_attitude(self, msg: Any) -> None:
        t = self.conn.timesync.vehicle_to_local(msg.time_boot_ms * 1e-3)
        self.attitude.append(AttitudeSample(
            self.ctx.clock() if t is None else t, msg.roll, msg.pitch, msg.yaw,
            np.array([msg.rollspeed, msg.pitchspeed, msg.yawspeed])))

    async def observe(self) -> Observations:
        """Watch the window (see the module's docstring) and return what it saw."""
        link = self.conn.link
        link.subscribe("HEARTBEAT", self._on_heartbeat)
        link.subscribe("ATTITUDE", self._on_attitude)
        try:
            await self._window()
            guid = await self._guid_options() if self.heartbeat is not None else None
        finally:
            link.unsubscribe("HEARTBEAT", self._on_heartbeat)
            link.unsubscribe("ATTITUDE", self._on_attitude)
        return self.observations(guid)

    async def _window(self) -> None:
        cfg, clock = self.ctx.cfg, self.ctx.clock
        start = clock()
        wait, last_status, last_count = cfg.link.connect_timeout_s, start, 0
        while True:
            now = clock()
            if now == start or now - last_status >= 1.0 / cfg.flight.status_hz:
                count = sum(self.conn.link.stats.received.values())
                link_hz = (count - last_count) / max(now - last_status, 1e-9)
                last_status, last_count = now, count
                self.ctx.say(dry_run_line(now - start, self.observations(None),
                                          self.conn.telemetry.state.mode, link_hz))
            if self._t_heard is None:
                if now - start >= wait:
                    return
            elif now - self._t_heard >= self.window_s and (
                    self._complete()
                    or now - self._t_heard >= self.window_s + cfg.flight.preflight_wait_s):
                return
            await self.ctx.clock.sleep(TICK_S)

    def _complete(self) -> bool:
        """Whether every stream the checks judge has shown enough."""
        received = self.conn.link.stats.received
        return (self.conn.timesync.exchanges >= MIN_EXCHANGES and len(self.frames) >= 2
                and received["SYS_STATUS"] > self._received0["SYS_STATUS"])

    async def _guid_options(self) -> float | None:
        """ArduPilot's GUID_OPTIONS (None on PX4, or without an answer)."""
        if self.ctx.cfg.link.autopilot != "ardupilot":
            return None
        try:
            return await self.conn.commander.read_param("GUID_OPTIONS")
        except LinkError:
            return None

    def observations(self, guid_options: float | None) -> Observations:
        """What was seen so far."""
        cfg, stats, conn = self.ctx.cfg, self.conn.link.stats, self.conn
        hb = self.heartbeat
        seen = None if hb is None else HeartbeatSeen(
            hb.type, hb.autopilot, conn.telemetry.state.mode, conn.telemetry.state.armed,
            self.heartbeats)
        budget_s = 0.0 if self._t_heard is None else self.ctx.clock() - self._t_heard
        link = LinkSeen(seen, dict(stats.received - self._received0), budget_s,
                        dict(stats.rejected), cfg.link.signing_key_file is not None,
                        conn.timesync.rtt_s, conn.timesync.exchanges)
        ms = conn.mocap.stats
        mocap = MocapSeen(tuple(self.frames), ms.received, dict(ms.rejected), ms.time_fallbacks)
        return Observations(link, mocap, tuple(self.attitude), conn.telemetry.state.battery_v,
                            guid_options)
