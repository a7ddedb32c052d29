"""What the bench ran on, for its JSON: the cores, the load, the platform, the Python and the
commit measured (None where git cannot say)."""

from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def _git(*args: str) -> str | None:
    try:
        proc = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                              check=False, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return proc.stdout.strip() if proc.returncode == 0 else None


def load_average() -> list[float]:
    """The 1, 5 and 15 minute load averages ([] where the system has none)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return []


def machine() -> dict[str, Any]:
    """The machine and the source measured: ``cpu_count``, ``load_average`` (1, 5, 15 min),
    ``platform``, ``python``, ``commit`` and ``dirty`` (uncommitted changes)."""
    status = _git("status", "--porcelain", "--untracked-files=no")
    return {"cpu_count": os.cpu_count(), "load_average": load_average(),
            "platform": platform.platform(), "machine": platform.machine(),
            "python": platform.python_version(), "implementation": platform.python_implementation(),
            "commit": _git("rev-parse", "HEAD"), "dirty": None if status is None else bool(status)}
