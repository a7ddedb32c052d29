"""Flying a sweep: :func:`fly_chunk` (a chunk's flights in, their result rows out: pure, the
same wherever it runs) and :func:`run_sweep` (the chunks not yet done, through an executor, each
one's rows written as it finishes; then results.csv and summary.json).

Within a chunk the flights are flown with the batched simulator
(:func:`gcs_hybrid.sim.lockstep.simulate_batch`), one batch per value of the keys a batch
shares (:data:`BATCH_KEYS`). A flight whose config fails the feasibility checks (eqs. 7, 59) is
not flown: its row says ``feasible`` false.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gcs_hybrid.clock import wall
from gcs_hybrid.config import Config, config_from_dict
from gcs_hybrid.reference.feasibility import check_feasibility
from gcs_hybrid.reference.trajectory import reference_from_config
from gcs_hybrid.sim.lockstep import BATCH_KEYS, simulate_batch
from gcs_hybrid.study.chunks import (
    chunk_ranges,
    done_chunk,
    open_sweep_dir,
    write_chunk,
    write_results,
)
from gcs_hybrid.study.execution import Executor
from gcs_hybrid.study.expand import check_spec, flight_config, flight_overrides, yaml_value
from gcs_hybrid.study.metrics import flight_metrics, unflown_metrics
from gcs_hybrid.study.report import Progress, sweep_summary
from gcs_hybrid.study.spec import AttitudeAxis, Distribution, SweepSpec


@dataclass(frozen=True)
class ChunkJob:
    """Chunk ``index`` of a sweep: its ``flights`` (indices)."""

    spec: SweepSpec
    index: int
    flights: range


def _batch_key(cfg: Config) -> tuple[Any, ...]:
    return tuple(getattr(getattr(cfg, section), key)
                 for section, key in (name.split(".") for name in BATCH_KEYS))


def _feasible(cfg: Config) -> bool:
    start = np.array(cfg.plant.initial_position_m)
    return check_feasibility(cfg, reference_from_config(cfg, start_position=start)).ok


def _inputs(spec: SweepSpec, i: int) -> dict[str, Any]:
    """Flight ``i``'s index, draw and varied config values (a list of numbers as one column
    per component, ``key[j]``; any other list as one YAML cell)."""
    out: dict[str, Any] = {"flight": i, "draw": i // spec.grid_size}
    overrides = flight_overrides(spec, i)
    for key in spec.varied_keys():
        value = overrides[key]
        if isinstance(value, list) and all(isinstance(v, (int, float)) for v in value):
            out.update({f"{key}[{j}]": v for j, v in enumerate(value)})
        else:
            out[key] = yaml_value(value) if isinstance(value, (list, dict)) else value
    return out


def fly_chunk(job: ChunkJob) -> list[dict[str, Any]]:
    """The result rows of the chunk's flights, in flight order: inputs, ``feasible`` and the
    figures of :data:`.metrics.METRICS` (and the summary's ``rms_err_after_10s_m``)."""
    cfgs = {i: flight_config(job.spec, i) for i in job.flights}
    rows = {i: {**_inputs(job.spec, i), "feasible": _feasible(cfg)} for i, cfg in cfgs.items()}
    groups: dict[tuple[Any, ...], list[int]] = {}
    for i, cfg in cfgs.items():
        if rows[i]["feasible"]:
            groups.setdefault(_batch_key(cfg), []).append(i)
        else:
            rows[i].update(unflown_metrics(), rms_err_after_10s_m=float("nan"))
    for idx in groups.values():
        flights = simulate_batch([cfgs[i] for i in idx], tables=True)
        for i, flight in zip(idx, flights, strict=True):
            assert flight.table is not None
            rows[i].update(flight_metrics(cfgs[i], flight.table, flight.summary),
                           rms_err_after_10s_m=float(flight.summary["rms_err_after_10s_m"]))
    return [rows[i] for i in job.flights]


def identity(spec: SweepSpec) -> dict[str, Any]:
    """What a sweep directory's results depend on (sweep.json): the spec but its name and the
    base's path, the base config in full."""
    plain = dataclasses.asdict(spec)
    return {k: v for k, v in plain.items() if k not in ("name", "base")}


def spec_from_identity(data: Mapping[str, Any], name: str, base: str) -> SweepSpec:
    """The spec of a sweep directory: its sweep.json (:func:`identity`, as read back from JSON)
    with the spec's ``name`` and ``base`` path (summary.json's ``sweep`` and ``base``)."""
    attitude = data["attitude"]
    return SweepSpec(
        name=name, base=base, base_config=config_from_dict(data["base_config"]),
        samples=data["samples"], seed=data["seed"], chunk_size=data["chunk_size"],
        fixed=tuple((k, v) for k, v in data["fixed"]),
        grid=tuple((k, tuple(v)) for k, v in data["grid"]),
        random=tuple((k, Distribution(d["kind"], tuple(d["args"]), tuple(d["center"])))
                     for k, d in data["random"]),
        attitude=None if attitude is None else AttitudeAxis(
            None if attitude["axis"] is None else tuple(attitude["axis"]),
            tuple(attitude["angle_deg"])))


@dataclass(frozen=True)
class SweepRun:
    """A run of :func:`run_sweep`: the summary and how many chunks it flew and found done."""

    summary: dict[str, Any]
    chunks_flown: int
    chunks_done_before: int


def run_sweep(spec: SweepSpec, out: Path, execute: Executor, limit: int | None = None,
              progress: Callable[[Progress], None] = lambda p: None,
              clock: Callable[[], float] = wall.monotonic) -> SweepRun:
    """Fly the first ``limit`` flights of the sweep (all without it) into ``out``, the chunks
    not done yet through ``execute``; write results.csv and summary.json; return the summary.
    ``progress`` is called after each chunk, ``clock`` [s] times the run."""
    check_spec(spec)
    total = spec.flights if limit is None else min(limit, spec.flights)
    open_sweep_dir(out, identity(spec))
    ranges = chunk_ranges(total, spec.chunk_size)
    rows = {k: done_chunk(out, k, r) for k, r in enumerate(ranges)}
    todo = [ChunkJob(spec, k, r) for k, r in enumerate(ranges) if rows[k] is None]
    before = len(ranges) - len(todo)
    start, state = clock(), Progress(total, total - sum(len(j.flights) for j in todo), 0, 0.0)
    progress(state)
    for job, chunk_rows in execute(fly_chunk, todo):
        rows[job.index] = write_chunk(out, job.index, chunk_rows)
        state = Progress(total, state.done + len(job.flights),
                         state.flown + len(job.flights), clock() - start)
        progress(state)
    every = [row for k in range(len(ranges)) for row in rows[k] or ()]
    summary = sweep_summary(spec, every, out)
    write_results(out, every, summary)
    return SweepRun(summary, len(todo), before)
