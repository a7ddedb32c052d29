"""The pre-flight checks (gcs_hybrid.flight.preflight): a check that fails raises its one-line
FlightError before anything is armed; each check that runs is logged. Fakes stand in for the
link and the commander (each test waits the checks' real 1 s downlink measurement)."""

from __future__ import annotations

import asyncio
import time
from collections import Counter
from types import SimpleNamespace

import pytest

from gcs_hybrid.config import load_config
from gcs_hybrid.errors import FlightError, GcsError
from gcs_hybrid.flight.preflight import preflight_checks

_CFG = load_config("config/scenarios/sitl_paper.yaml")


class _Console:
    """The context the checks write to: its ``said`` lines and ``events``."""

    def __init__(self, cfg) -> None:
        self.cfg, self.clock = cfg, time.monotonic
        self.said: list[str] = []
        self.events: list[tuple[str, dict]] = []

    def say(self, text: str) -> None:
        self.said.append(text)

    def event(self, event: str, **fields) -> None:
        self.events.append((event, fields))


def _connections(guid_options: float = 8.0) -> SimpleNamespace:
    async def wait_vehicle():
        return SimpleNamespace(autopilot=12, type=2)

    async def read_param(name: str) -> float:
        assert name == "GUID_OPTIONS"
        return guid_options

    link = SimpleNamespace(wait_vehicle=wait_vehicle, stats=SimpleNamespace(received=Counter()))
    return SimpleNamespace(link=link, commander=SimpleNamespace(read_param=read_param))


def _run(cfg, conn) -> _Console:
    ctx = _Console(cfg)
    asyncio.run(preflight_checks(ctx, conn))
    return ctx


def test_a_link_budget_the_radio_cannot_carry_refuses_the_flight():
    cfg = _CFG.replace({"link.url": "serial:/dev/ttyUSB0:57600", "controller.rate_hz": 100.0})
    with pytest.raises(FlightError, match=r"radio.s 5760 B/s .*: refuse") as refused:
        _run(cfg, _connections())
    assert isinstance(refused.value, GcsError) and "\n" not in str(refused.value)


def test_ardupilot_without_thrust_as_thrust_is_refused_and_with_it_passes():
    cfg = _CFG.replace({"link.autopilot": "ardupilot"})
    with pytest.raises(FlightError, match=r"GUID_OPTIONS = 0: bit 3"):
        _run(cfg, _connections(guid_options=0.0))
    ctx = _run(cfg, _connections(guid_options=8.0))
    budget = [fields for event, fields in ctx.events if event == "preflight"]
    assert [b["check"] for b in budget] == ["link_budget"] and budget[0]["verdict"] == "ok"
