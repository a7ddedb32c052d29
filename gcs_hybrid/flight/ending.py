"""How a flight ended, as the command line reports it: an exit status and one line.

- 0: flown as planned (takeoff, trajectory, landing, disarm).
- ``EXIT_FAILSAFE`` (3): a failsafe ended it (``geofence``, ``mocap_timeout``, ``link_lost``), or
  the vehicle stopped answering the disarm; the line names each failsafe in order with its action,
  and the vehicle's last known state.
- ``EXIT_VEHICLE_TAKEN`` (5): among those failsafes, the vehicle was taken out of the ground
  station's hands (:data:`gcs_hybrid.flight.taken.TAKEN`: a mode change, a disarm or a reboot it
  did not ask for, another sender's setpoints flown): whoever or whatever did it (another
  system, a pilot's switch, the vehicle's own failsafe) is not the ground station, and a script
  tells that from the station's own failsafes.
- 128 + the signal's number (130 for SIGINT, 143 for SIGTERM): the operator ended it (a
  controlled landing; a disarm at once on the second signal). Not a fault of the vehicle, but
  not the planned flight either: the shell's status of a process stopped by that signal, so that a
  script tells it from a failsafe, from 2 (bad input, or a vehicle not heard: nothing flown) and
  from 1 (a GO / NO-GO check said NO-GO: not armed, :class:`gcs_hybrid.errors.NoGoError`). A
  failsafe during an operator's landing makes it 3 (or 5).
- ``EXIT_LOG_LOST`` (4): flown as planned, but a file of the run log could not be written to
  the end (a full disk, a file size limit: :mod:`gcs_hybrid.runlog.writer`); the line names each
  with its error. With a failsafe or the operator's signal their status stays, and their line
  says the log was lost too.
"""

from __future__ import annotations

import signal
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from gcs_hybrid.flight.taken import TAKEN

EXIT_FAILSAFE = 3
EXIT_LOG_LOST = 4
EXIT_VEHICLE_TAKEN = 5
OPERATOR = "operator"


@dataclass(frozen=True)
class Failsafe:
    """One failsafe: its kind, the action taken, and when [s, run time]."""

    kind: str
    action: str
    t: float


@dataclass(frozen=True)
class Ending:
    exit_status: int
    text: str | None  #: one line, None for a flight flown as planned


def flight_ending(failsafes: Sequence[Failsafe], vehicle: str, operator_signal: str | None = None,
                  error: str | None = None) -> Ending:
    """The ending of a flight with these failsafes (in order), the vehicle's last known state
    (``vehicle``: "disarmed", "still armed", ...), the operator's first signal (its name, e.g.
    "SIGINT") and an error that ended it (a command the vehicle did not answer), if any."""
    faults = [f for f in failsafes if f.kind != OPERATOR]
    if error is not None:
        return Ending(EXIT_FAILSAFE, f"flight ended by an error after takeoff: {error}; {vehicle}")
    if faults:
        chain = ", then ".join(f"{f.kind} ({f.action})" for f in faults)
        status = EXIT_VEHICLE_TAKEN if any(f.kind in TAKEN for f in faults) else EXIT_FAILSAFE
        return Ending(status, f"flight ended by failsafe {chain}, {vehicle}")
    if operator_signal is not None:
        actions = ", then ".join(f.action for f in failsafes)
        return Ending(128 + signal.Signals[operator_signal].value,
                      f"flight ended by the operator ({operator_signal}: {actions}), {vehicle}")
    return Ending(0, None)


def log_lost_ending(ending: Ending, lost: Mapping[str, str]) -> Ending:
    """``ending`` once the run log's files ``lost`` (name: error) could not be written: its
    status, or EXIT_LOG_LOST for a flight flown as planned; its line, saying so."""
    if not lost:
        return ending
    files = ", ".join(f"{name} ({error})" for name, error in lost.items())
    if ending.text is None:
        return Ending(EXIT_LOG_LOST, f"the run log was lost: {files}")
    return Ending(ending.exit_status or EXIT_LOG_LOST,
                  f"{ending.text}; and the run log was lost: {files}")
