"""Scheduling priority for the real-time loops (the SITL vehicle's physics, the ground station's
control loop), raised where the OS allows it so that a busy machine delays them less, and given
back afterwards (a process that goes on with other work, a test worker say, gets its old one).

First choice: a real-time round-robin priority (Linux SCHED_RR), which other work cannot
preempt. It is safe for these loops: they block in select/epoll between steps, and Linux caps
real-time tasks at 95% of the CPU (``kernel.sched_rt_runtime_us``), so even a runaway loop
cannot freeze the machine. Else a lower nice value; else the normal priority. The change is
for the calling thread (the one that runs the loop); children do not inherit SCHED_RR.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager


@contextmanager
def raised_priority(rt_priority: int, nice_decrement: int) -> Iterator[str]:
    """Run the block at SCHED_RR priority ``rt_priority`` (1-99) if permitted, else at the nice
    value lowered by ``nice_decrement`` if permitted; yields a one-line account of which."""
    restore = _round_robin(rt_priority)
    if restore is not None:
        account = f"real-time round-robin scheduling priority {rt_priority}"
    else:
        restore, account = _nice(nice_decrement)
    try:
        yield account
    finally:
        if restore is not None:
            restore()


def _round_robin(priority: int) -> Callable[[], None] | None:
    if not hasattr(os, "sched_setscheduler"):
        return None
    try:
        policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_RR | os.SCHED_RESET_ON_FORK, os.sched_param(priority))
    except OSError:  # PermissionError without CAP_SYS_NICE or an RLIMIT_RTPRIO allowance
        return None
    return lambda: os.sched_setscheduler(0, policy, param)


def _nice(decrement: int) -> tuple[Callable[[], None] | None, str]:
    old = os.getpriority(os.PRIO_PROCESS, 0)
    try:
        os.setpriority(os.PRIO_PROCESS, 0, old - decrement)
    except OSError:
        return None, f"normal scheduling priority (nice {old}: raising it is not permitted)"
    return (lambda: os.setpriority(os.PRIO_PROCESS, 0, old),
            f"raised scheduling priority (nice {old - decrement})")
