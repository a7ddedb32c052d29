"""The errors the project raises for bad input or a refused operation: one hierarchy.

Every one derives from :class:`GcsError` and carries a one-line message naming what was wrong and
what was expected. The command lines catch :class:`GcsError` only, print its message and exit
with its :attr:`~GcsError.exit_status`; anything else is a bug and shows its traceback.
"""

from __future__ import annotations


class GcsError(Exception):
    """Bad input or a refused operation (one-line message)."""

    #: The exit status of a command line that stops on this error.
    exit_status = 2


class ConfigError(GcsError, ValueError):
    """A configuration value is missing, unknown or out of range (message names the key)."""


class InfeasibleConfigError(GcsError):
    """The configuration fails a feasibility check; the message is one line naming it."""


class SigningKeyError(GcsError):
    """A key file that is missing or not a 32-byte key (one-line message naming the file)."""


class KernelBuildError(GcsError):
    """The C compiler found for the control kernel failed on it (the message: its first line)."""


class LinkError(GcsError):
    """The link could not be opened, or the vehicle does not answer (one-line message)."""


class CommandError(LinkError):
    """A COMMAND_LONG the vehicle refused, or whose effect never showed.

    ``command``: the MAV_CMD sent; ``result``: the MAV_RESULT of its last COMMAND_ACK (a
    pymavlink ``MAV_RESULT_*`` value), None when no COMMAND_ACK came.
    """

    def __init__(self, message: str, command: int, result: int | None) -> None:
        super().__init__(message)
        self.command, self.result = command, result


class MocapSourceError(GcsError):
    """A mocap source cannot run (endpoint, backend, connection); the message says why."""


class FlightError(GcsError):
    """A pre-flight check failed: nothing was armed (one-line message)."""


class NoGoError(FlightError):
    """A GO / NO-GO check before arming said NO-GO: nothing was armed (the message names the
    checks). Its own exit status, as a dry run's NO-GO has, apart from bad input's 2."""

    exit_status = 1


class ClusterError(GcsError):
    """The Dask cluster given with ``--scheduler`` cannot be reached (one-line message)."""


class RunDirError(GcsError):
    """The run directory given with ``--out`` cannot be used."""


class TlogError(GcsError):
    """A file that is not a tlog at all."""


class ReviewError(GcsError):
    """Input that cannot be reviewed at all; the message is one line naming the file and what
    was expected."""
