"""Sweeps: flights per minute of ``gcs-hybrid sweep`` on this machine, in this process (one
worker) and on a local Dask cluster of two worker processes (its start counted, as a user
waits for it): config/sweeps/quick.yaml's random starts (20 s each), ``--flights`` of them in
chunks of each ``--chunk`` size: the batch's cost per step is mostly per chunk, so larger chunks
fly more flights per minute.

``python -m bench.bench_sweep [--flights N] [--chunk N [N ...]]``
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from bench.table import Row, print_table
from gcs_hybrid.study.execution import dask_execution, in_process
from gcs_hybrid.study.runner import run_sweep
from gcs_hybrid.study.spec import load_spec

SPEC = "config/sweeps/quick.yaml"


def _flights_per_minute(flights: int, chunk: int, workers: int) -> tuple[float, float]:
    """(flights per minute, wall time [s]) of a fresh sweep of ``flights`` flights."""
    spec = dataclasses.replace(load_spec(SPEC), samples=flights, chunk_size=chunk)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        if workers <= 1:
            run_sweep(spec, Path(tmp), in_process)
        else:
            with dask_execution(workers) as execute:
                run_sweep(spec, Path(tmp), execute)
        wall = time.perf_counter() - start
    return 60.0 * flights / wall, wall


def run(flights: int = 2000, chunks: tuple[int, ...] = (50, 500)) -> Iterator[Row]:
    for chunk in chunks:
        for workers in (1, 2):
            rate, wall = _flights_per_minute(flights, chunk, workers)
            where = "in process" if workers == 1 else f"Dask, {workers} workers"
            yield f"{flights} x 20 s flights, chunks of {chunk} ({where}): wall", wall, "s"
            yield f"  flights per minute ({where}, chunks of {chunk})", rate, "1/min"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flights", type=int, default=2000)
    ap.add_argument("--chunk", type=int, nargs="+", default=[50, 500],
                    help="flights per chunk (each size is measured)")
    args = ap.parse_args()
    print_table(run(args.flights, tuple(args.chunk)), "sweeps")


if __name__ == "__main__":
    main()
