"""Scheduling priority for the real-time loops (the SITL vehicle's physics, the ground station's
control loop): raised where the OS allows it, so that a busy machine delays them less."""

from __future__ import annotations

import os


def raise_priority(increment: int) -> str:
    """Lower this process's nice value by ``increment`` (> 0) if permitted; a one-line account."""
    try:
        now = os.nice(-increment)
    except OSError:  # PermissionError without CAP_SYS_NICE: run at the normal priority
        return f"normal scheduling priority (nice {os.nice(0)}: raising it is not permitted)"
    return f"raised scheduling priority (nice {now})"
