"""Where a sweep's chunks run: in this process, or on Dask distributed (a local cluster of
worker processes on this machine's cores, or a user's scheduler). The chunk function is the
same everywhere (:func:`gcs_hybrid.study.runner.fly_chunk`: a chunk in, its rows out).

An executor maps a function over jobs and yields ``(job, result)`` as each one finishes.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, TypeVar

from gcs_hybrid.errors import ClusterError

Job = TypeVar("Job")
Result = TypeVar("Result")
Executor = Callable[[Callable[[Any], Any], Sequence[Any]], Iterator[tuple[Any, Any]]]

#: Seconds to wait for a user's scheduler to answer.
CONNECT_TIMEOUT_S = 10.0


def in_process(fn: Callable[[Job], Result], jobs: Sequence[Job]) -> Iterator[tuple[Job, Result]]:
    """Each job in turn, here."""
    for job in jobs:
        yield job, fn(job)


def _on_client(client: Any) -> Executor:
    from distributed import as_completed

    def execute(fn: Callable[[Job], Result],
                jobs: Sequence[Job]) -> Iterator[tuple[Job, Result]]:
        futures = {client.submit(fn, job, pure=False): job for job in jobs}
        try:
            for future in as_completed(futures):
                yield futures[future], future.result()
        finally:
            client.cancel(list(futures))

    return execute


@contextmanager
def dask_execution(workers: int, scheduler: str | None = None) -> Iterator[Executor]:
    """An executor on Dask: ``scheduler`` (``tcp://host:8786``, a user's cluster) or a local
    cluster of ``workers`` processes of one thread each, on loopback, without a dashboard."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, ValueError, TypeError) as exc:
            message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ClusterError(f"--scheduler {scheduler}: cannot connect ({message})") from None
        with client:
            yield _on_client(client)
        return
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      host="127.0.0.1", dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield _on_client(client)


@contextmanager
def execution(workers: int | None, scheduler: str | None) -> Iterator[Executor]:
    """The executor of ``--workers`` / ``--scheduler``: the scheduler if given; else a local
    Dask cluster of ``workers`` processes (None: one per core), or this process for 0 or 1."""
    count = (os.cpu_count() or 1) if workers is None else workers
    if scheduler is None and count <= 1:
        yield in_process
        return
    with dask_execution(count, scheduler) as execute:
        yield execute
