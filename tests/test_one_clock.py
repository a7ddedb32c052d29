"""One clock: outside gcs_hybrid/clock nothing in the runtime (the ground station's package and
the SITL vehicle's) reads the host's clock or sleeps directly; everything reads time and waits
through the injectable clock, so the same code flies in simulated time and on the wall clock."""

from __future__ import annotations

import asyncio
import re
import threading
import types
from pathlib import Path

from gcs_hybrid.clock import Clock, sim_clock, wall_clock

ROOT = Path(__file__).resolve().parent.parent
#: The wall-clock reads and waits of the standard library and asyncio.
FORBIDDEN = re.compile(r"\btime\.(monotonic|monotonic_ns|time|time_ns|perf_counter|"
                       r"perf_counter_ns|sleep|process_time)\b|\basyncio\.sleep\b|"
                       r"\bloop\.time\(|get_running_loop\(\)\.time\(|\bfrom time import\b|"
                       r"\bdatetime\.now\(")
#: Where reading the host's clock and waiting on it is the point: the clock's own package.
ALLOWED = "gcs_hybrid/clock/"


def _runtime_sources() -> list[Path]:
    return sorted([*ROOT.glob("gcs_hybrid/**/*.py"), *ROOT.glob("sitl_plant/**/*.py")])


def _code_lines(path: Path) -> list[tuple[int, str]]:
    """The lines outside docstrings and comments (a docstring may name what it avoids)."""
    out, in_doc = [], False
    for n, line in enumerate(path.read_text().splitlines(), 1):
        stripped = line.strip()
        quotes = stripped.count('"""')
        if in_doc or quotes:
            if quotes == 1:
                in_doc = not in_doc
            continue
        out.append((n, line.split("#", 1)[0]))
    return out


def test_nothing_outside_the_clock_reads_the_wall_clock_or_sleeps() -> None:
    found = []
    for path in _runtime_sources():
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith(ALLOWED):
            continue
        found += [f"{rel}:{n}: {line.strip()}" for n, line in _code_lines(path)
                  if FORBIDDEN.search(line)]
    assert not found, "read the time or wait through gcs_hybrid.clock:\n" + "\n".join(found)


def test_the_scan_finds_each_way_of_reading_the_clock(tmp_path: Path) -> None:
    lines = ["t = time.monotonic()", "await asyncio.sleep(1)", "x = loop.time()",
             "time.sleep(0.1)", "t0 = time.perf_counter()", "s = time.time()",
             "from time import monotonic", "asyncio.get_running_loop().time()"]
    for line in lines:
        assert FORBIDDEN.search(line), line
    clean = ["t = clock()", "await clock.sleep(1)", "t = self.loop.time_s", "w = wall.monotonic()"]
    for line in clean:
        assert not FORBIDDEN.search(line), line
    src = tmp_path / "m.py"
    src.write_text('"""Never time.monotonic()."""\nx = 1  # not time.sleep(1)\ny = time.time()\n')
    assert [n for n, line in _code_lines(src) if FORBIDDEN.search(line)] == [3]


# -- computing beside the loop (issue 19: the pre-flight evaluation held the loop for seconds) --
def _offload_beside_a_ticking_loop(clock: Clock, wait_s: float) -> tuple[int, list[str]]:
    """Offload a computation that ends once the loop has run on (or after ``wait_s``); the
    thread it ran in, and what happened in which order."""
    seen: list[str] = []
    ticked = threading.Event()

    def computation() -> int:
        seen.append("computing" if ticked.wait(wait_s) else "computed without the loop")
        return threading.get_ident()

    async def main() -> int:
        asyncio.get_running_loop().call_soon(lambda: (seen.append("loop"), ticked.set()))
        return await clock.offload(computation)

    return asyncio.run(main()), seen


def test_on_the_wall_clock_a_computation_is_offloaded_and_the_loop_runs_on() -> None:
    thread, seen = _offload_beside_a_ticking_loop(wall_clock(), wait_s=5.0)
    assert thread != threading.get_ident() and seen == ["loop", "computing"]


def test_in_simulated_time_a_computation_runs_at_once() -> None:
    """No thread: its finishing moment would depend on the host, and the run would differ."""
    channels = types.SimpleNamespace(watch_input=None, watch_output=None)
    thread, seen = _offload_beside_a_ticking_loop(sim_clock(lambda: 0.0, channels), wait_s=0.05)
    assert thread == threading.get_ident() and seen == ["computed without the loop", "loop"]
