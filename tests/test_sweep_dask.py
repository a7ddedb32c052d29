"""A sweep on a real Dask cluster (a scheduler and 2 workers talking TCP on loopback, reached
as a user's cluster is, with ``--scheduler``'s address) gives the same results, to the byte, as
the same sweep in this process: the chunk function is pure; a scheduler that cannot be reached is
one line.

A computing test (no realtime xdist group). The cluster's workers are threads of this process
(``processes=False``, so at most one more busy core): with two worker processes starting beside
the suite's two real-time lanes on 2 cores, a fuzzed SITL flight once counted 9,870 of the
10,000 datagrams sent to its mocap port (tests/test_fuzz_flight.py).
``python -m bench.bench_sweep`` runs the default local cluster of worker processes.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from distributed import LocalCluster

from gcs_hybrid.cli import main
from gcs_hybrid.study import execution
from gcs_hybrid.study.execution import dask_execution, in_process
from gcs_hybrid.study.runner import run_sweep
from gcs_hybrid.study.spec import load_spec

ROOT = Path(__file__).resolve().parent.parent
SPEC = {"base": str(ROOT / "config" / "scenarios" / "upside_down.yaml"), "samples": 4,
        "chunk_size": 4, "set": {"sim.duration_s": 5.0, "plant.floor": False},
        "grid": {"controller.level": ["full", "kinematic"]}, "attitude": "uniform",
        "random": {"plant.initial_position_m": {"ball": 1.0},
                   "mocap.seed": {"integers": [0, 1000]}}}


def test_a_local_dask_cluster_of_two_workers_gives_the_in_process_results(tmp_path):
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(SPEC, sort_keys=False))
    spec = load_spec(path)
    here = run_sweep(spec, tmp_path / "here", in_process)
    with (LocalCluster(n_workers=2, threads_per_worker=1, processes=False, protocol="tcp",
                       host="127.0.0.1", dashboard_address=None) as cluster,
          dask_execution(workers=0, scheduler=cluster.scheduler_address) as execute):
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        there = run_sweep(spec, tmp_path / "dask", execute)
    assert there.chunks_flown == 2 and there.summary["flights"] == 8
    results = [(tmp_path / d / "results.csv").read_text() for d in ("here", "dask")]
    assert results[0] == results[1]
    assert {k: v for k, v in there.summary.items() if k != "results"} == {
        k: v for k, v in here.summary.items() if k != "results"}


@pytest.mark.parametrize(("address", "message"), [
    ("nonsense", "--scheduler nonsense: cannot connect (missing port number"),
    ("tcp://127.0.0.1:9", "--scheduler tcp://127.0.0.1:9: cannot connect (Timed out"),
])
def test_a_scheduler_that_cannot_be_reached_is_one_line_and_exit_status_2(
        tmp_path, capsys, monkeypatch, address, message):
    monkeypatch.setattr(execution, "CONNECT_TIMEOUT_S", 0.5)  # port 9 (discard): nobody there
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(SPEC, sort_keys=False))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--scheduler",
                 address]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"gcs-hybrid: {message}") and err.count("\n") == 1, err
    assert not (tmp_path / "out").exists()
