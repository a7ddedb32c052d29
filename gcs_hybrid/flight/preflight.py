"""The pre-flight checks, before anything is armed: the vehicle heard, ArduPilot's GUID_OPTIONS,
the link budget against the downlink measured over 1 s (each logged as a ``preflight`` event)."""

from __future__ import annotations

import asyncio
from collections import Counter

from gcs_hybrid.errors import FlightError
from gcs_hybrid.flight.context import Connections, Context
from gcs_hybrid.mavlink.autopilot import guid_options_take_thrust
from gcs_hybrid.mavlink.budget import downlink_Bps, link_budget
from gcs_hybrid.reference.feasibility import require_feasible


async def preflight_checks(ctx: Context, conn: Connections) -> None:
    """Run the checks; the first that fails raises its one-line :class:`FlightError` (an
    infeasible reference: :func:`gcs_hybrid.reference.feasibility.require_feasible`'s error)."""
    cfg, link = ctx.cfg, conn.link
    require_feasible(cfg)
    hb = await link.wait_vehicle()
    ctx.say(f"vehicle: system {cfg.link.target_system} on {cfg.link.url} "
            f"(autopilot {hb.autopilot}, type {hb.type})")
    if cfg.link.autopilot == "ardupilot":
        value = await conn.commander.read_param("GUID_OPTIONS")
        if not guid_options_take_thrust(value):
            raise FlightError(f"GUID_OPTIONS = {int(value)}: bit 3 (thrust as thrust) is not set; "
                              f"ArduPilot would read the thrust field as a climb rate")
    received0, t0 = Counter(link.stats.received), ctx.clock()
    await asyncio.sleep(1.0)  # the TIMESYNC exchange settles; downlink measured meanwhile
    down = downlink_Bps(link.stats.received - received0, ctx.clock() - t0,
                        cfg.link.signing_key_file is not None)
    budget = link_budget(cfg, down)
    ctx.say(budget.text())
    ctx.event("preflight", check="link_budget", verdict=budget.verdict, text=budget.text())
    if budget.verdict == "refuse":
        raise FlightError(budget.text())
    if budget.verdict == "warn":
        ctx.event("warning", text=budget.text())
