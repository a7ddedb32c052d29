"""The phases of a flight, which may follow which, and the time-driven advance (pure).

The phase names are logged as they are (``phase`` events, the status line)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from enum import StrEnum

from gcs_hybrid.config import TrajectoryConfig


class Phase(StrEnum):
    PREFLIGHT = "preflight"
    ARMING = "arming"
    TAKEOFF = "takeoff"  #: the reference's C4 blend from the start position to the trajectory
    TRACK = "track"
    LAND = "land"  #: the ground station's controlled landing (planned or a failsafe's)
    TOUCHDOWN = "touchdown"  #: on the floor: thrust ramped to idle for the land detector
    VEHICLE_LAND = "vehicle-land"  #: setpoints stopped; the vehicle lands itself
    DISARMED = "disarmed"


#: The phases in which setpoints fly the vehicle.
FLYING = frozenset((Phase.TAKEOFF, Phase.TRACK, Phase.LAND, Phase.TOUCHDOWN))
#: Which phase may follow which. A flying vehicle can be disarmed at once (the operator's second
#: signal) or handed to its own landing (a failsafe without pose or link) in any flying phase.
TRANSITIONS: Mapping[Phase, frozenset[Phase]] = {
    Phase.PREFLIGHT: frozenset((Phase.ARMING,)),
    Phase.ARMING: frozenset((Phase.TAKEOFF,)),
    Phase.TAKEOFF: frozenset((Phase.TRACK, Phase.LAND, Phase.VEHICLE_LAND, Phase.DISARMED)),
    Phase.TRACK: frozenset((Phase.LAND, Phase.VEHICLE_LAND, Phase.DISARMED)),
    Phase.LAND: frozenset((Phase.TOUCHDOWN, Phase.VEHICLE_LAND, Phase.DISARMED)),
    Phase.TOUCHDOWN: frozenset((Phase.VEHICLE_LAND, Phase.DISARMED)),
    Phase.VEHICLE_LAND: frozenset((Phase.DISARMED,)),
    Phase.DISARMED: frozenset(),
}


class PhaseError(RuntimeError):
    """A transition the table does not allow: a bug of the ground station."""


class Phases:
    """The current phase; ``enter`` moves to the next one (as :data:`TRANSITIONS` allows) and
    reports it to ``on_enter``."""

    def __init__(self, on_enter: Callable[[Phase], None]) -> None:
        self.phase = Phase.PREFLIGHT
        self._on_enter = on_enter

    def start(self) -> None:
        """Report the first phase (preflight)."""
        self._on_enter(self.phase)

    def enter(self, phase: Phase) -> None:
        if phase not in TRANSITIONS[self.phase]:
            raise PhaseError(f"phase {self.phase} cannot be followed by {phase}")
        self.phase = phase
        self._on_enter(phase)


def advance(phase: Phase, t_ref: float, trajectory: TrajectoryConfig) -> Phase | None:
    """The phase that follows ``phase`` at reference time ``t_ref`` [s] (0 at the takeoff start):
    track once the takeoff blend ends (``trajectory.takeoff_s``), land at ``land_at_s``; None
    while it goes on."""
    if phase is Phase.TAKEOFF and t_ref >= trajectory.takeoff_s:
        return Phase.TRACK
    if phase is Phase.TRACK and t_ref >= trajectory.land_at_s:
        return Phase.LAND
    return None

