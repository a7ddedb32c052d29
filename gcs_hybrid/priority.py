"""Scheduling priority for the real-time loops (the SITL vehicle's physics, the ground station's
control loop): a lower nice value where the OS allows it, so that a busy machine delays them
less, given back afterwards (a process that goes on with other work, a test worker say, gets its
old priority back).

Not a real-time policy (SCHED_RR): tried, it starved a MAVProxy relay on the same machine (its
round trips grew from 20 ms to 1 s and the flight through it diverged), and a lab's laptop runs
such relays and mocap bridges beside the ground station. The change is for the calling thread
(the one that runs the loop).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def raised_priority(nice_decrement: int) -> Iterator[str]:
    """Run the block at the nice value lowered by ``nice_decrement`` if permitted; yields a
    one-line account of the priority it runs at."""
    old = os.getpriority(os.PRIO_PROCESS, 0)
    try:
        os.setpriority(os.PRIO_PROCESS, 0, old - nice_decrement)
    except OSError:  # PermissionError without CAP_SYS_NICE: run at the normal priority
        yield f"normal scheduling priority (nice {old}: raising it is not permitted)"
        return
    try:
        yield f"raised scheduling priority (nice {old - nice_decrement})"
    finally:
        os.setpriority(os.PRIO_PROCESS, 0, old)
