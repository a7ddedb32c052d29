"""The wall-clock tests (xdist group ``wallclock``: one lane, one at a time: the few smoke tests
that fly on the host's clock, with MAVSDK, MAVProxy, ``gcs-hybrid sitl --realtime`` and
``fly``) get the raised scheduling priority the product's real-time loops ask for
(gcs_hybrid.flight.priority), so that the computing tests on the other workers do not starve
them; it is given back after. Every other SITL test flies in simulated time and needs none."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from gcs_hybrid.flight.priority import raised_priority

#: Nice decrement of a wall-clock test's process (the ground station's own, _LOOP_NICE).
WALLCLOCK_NICE = 5


@pytest.fixture(autouse=True)
def _wallclock_priority(request: pytest.FixtureRequest) -> Iterator[None]:
    group = request.node.get_closest_marker("xdist_group")
    if group is None or group.args[0] != "wallclock":
        yield
        return
    with raised_priority(WALLCLOCK_NICE):
        yield
