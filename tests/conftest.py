"""The real-time test modules (xdist groups ``realtime-a`` and ``realtime-b``: two lanes, each
flying one flight at a time) run their own peers in the test process:
pymavlink ground stations streaming setpoints, MAVSDK, the flight itself. They get the raised
scheduling priority the product's loops ask for (gcs_hybrid.flight.priority), for the whole module,
so that the computing tests on the other worker do not starve them; it is given back after."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from gcs_hybrid.flight.priority import raised_priority

#: Nice decrement of a real-time test module's process (the ground station's own, _LOOP_NICE).
REALTIME_NICE = 5


def _realtime(module: object) -> bool:
    marks = getattr(module, "pytestmark", [])
    marks = marks if isinstance(marks, list) else [marks]
    return any(m.name == "xdist_group" and str(m.args[0]).startswith("realtime")
               for m in marks)


@pytest.fixture(scope="module", autouse=True)
def _realtime_priority(request: pytest.FixtureRequest) -> Iterator[None]:
    if not _realtime(request.module):
        yield
        return
    with raised_priority(REALTIME_NICE):
        yield
