"""Cold start of the commands, after a first run has compiled the control kernel: wall time of a
fresh process from its start to the end of a minimal job.

- ``gcs-hybrid sim`` of a 0.1 s flight (imports, config, kernel load, simulation, run directory);
- ``gcs-hybrid fly`` up to its first pre-flight check (imports, config, kernel load, link and mocap
  sockets opened), stopped there by a 0.2 s HEARTBEAT timeout on a port no vehicle uses (the
  0.2 s is taken off);
- ``sitl-plant --help`` (the plant's imports; a SITL run starts the plant and ``fly`` together).

Each command runs once untimed to fill the kernel cache, then 3 times; the median is reported.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from bench.table import Row, print_table

BIN = Path(sys.executable).parent
SCENARIO = "config/scenarios/sitl_paper.yaml"
FLY_TIMEOUT_S = 0.2


def _commands(out: str) -> list[tuple[str, list[str], float]]:
    return [
        ("gcs-hybrid sim, 0.1 s flight",
         [str(BIN / "gcs-hybrid"), "sim", SCENARIO, "--out", out, "--set", "sim.duration_s=0.1"],
         0.0),
        ("gcs-hybrid fly, to its first check",
         [str(BIN / "gcs-hybrid"), "fly", SCENARIO, "--out", out,
          "--set", f"link.connect_timeout_s={FLY_TIMEOUT_S}",
          "--set", "link.url=udpin:127.0.0.1:0", "--set", "mocap_input.url=udpin:127.0.0.1:0"],
         FLY_TIMEOUT_S),
        ("sitl-plant, imports", [str(BIN / "sitl-plant"), "--help"], 0.0),
    ]


def _wall(cmd: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(cmd, capture_output=True, check=False)
    return time.perf_counter() - start


def run() -> Iterator[Row]:
    with tempfile.TemporaryDirectory() as out:
        for name, cmd, wait in _commands(out):
            _wall(cmd)
            yield name, statistics.median(_wall(cmd) for _ in range(3)) - wait, "s", "<= 3"


if __name__ == "__main__":
    print_table(run(), "cold start")
