"""Scheduling priority for the real-time loops (the SITL vehicle's physics, the ground station's
control loop): a lower nice value where the OS allows it, so that a busy machine delays them
less, given back afterwards (a process that goes on with other work, a test worker say, gets its
old priority back).

Not a real-time policy (SCHED_RR): tried, it starved a MAVProxy relay on the same machine (its
round trips grew from 20 ms to 1 s and the flight through it diverged), and a lab's laptop runs
such relays and mocap bridges beside the ground station. The change is for the calling thread
(the one that runs the loop).

Where Linux groups processes by session for scheduling (``kernel.sched_autogroup_enabled``), a
nice value only ranks a process within its session's group: a browser or a video call in another
session gets as large a share of the machine as the whole group. So a loop can ask
:func:`raised_priority` to lower its session group's nice value too: the SITL vehicle (leading a
session of its own) and the ground station on the wall clock (in the session of the terminal it
was started from; a process the group shares it with, a shell, a relay, rises with it). The group
is lowered to the loop's own new nice value only if it stands above it, and given back only if
it still stands there: another loop of the session that raised it first, or whoever changed it
meanwhile, keeps it as they set it.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

_AUTOGROUP = Path("/proc/self/autogroup")


def _autogroup_nice() -> int | None:
    """This session's scheduling-group nice value, or None where there is no such group."""
    try:
        return int(_AUTOGROUP.read_text().split()[-1])
    except (OSError, ValueError, IndexError):
        return None


@contextmanager
def _raised_autogroup(target: int) -> Iterator[str]:
    """The session's group at nice ``target`` for the block (see the module)."""
    old = _autogroup_nice()
    if old is None:
        yield ""
        return
    if old <= target:
        yield f", its session's group at nice {old}"
        return
    try:
        _AUTOGROUP.write_text(str(target))
    except OSError:
        yield ""
        return
    try:
        yield f", its session's group at nice {target}"
    finally:
        if _autogroup_nice() == target:
            try:
                _AUTOGROUP.write_text(str(old))
            except OSError:  # the kernel's rate limit on these writes (EAGAIN): left raised
                pass


@contextmanager
def raised_priority(nice_decrement: int, session_group: bool = False) -> Iterator[str]:
    """Run the block at the nice value lowered by ``nice_decrement`` if permitted (with
    ``session_group``, the session's scheduling group at that nice value too, see the module);
    yields a one-line account of the priority it runs at."""
    old = os.getpriority(os.PRIO_PROCESS, 0)
    try:
        os.setpriority(os.PRIO_PROCESS, 0, old - nice_decrement)
    except OSError:  # PermissionError without CAP_SYS_NICE: run at the normal priority
        yield f"normal scheduling priority (nice {old}: raising it is not permitted)"
        return
    try:
        if not session_group:
            yield f"raised scheduling priority (nice {old - nice_decrement})"
            return
        with _raised_autogroup(old - nice_decrement) as group:
            yield f"raised scheduling priority (nice {old - nice_decrement}{group})"
    finally:
        os.setpriority(os.PRIO_PROCESS, 0, old)
