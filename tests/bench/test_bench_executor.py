"""Executor equivalence: in-process, a process pool and a real Dask cluster give identical results."""

from __future__ import annotations

from pathlib import Path

import pytest

from conftest import TOY
from parc.bench import BenchConfig, run_fig7
from parc.bench.aggregate import without_timings
from parc.errors import ConfigError
from parc.scoring.executor import SerialExecutor, open_executor, run_tasks


def _double(xs: list[int]) -> list[int]:
    return [2 * x for x in xs]


def _config(tmp_path: Path, recognizers: str, **kw: object) -> BenchConfig:
    base: dict[str, object] = {"trials": 10, "seed": 11, "out": tmp_path, "progress": False, "plots": False}
    return BenchConfig(libraries=[TOY], recognizers=[recognizers], noise=["paper"], **{**base, **kw})  # type: ignore[arg-type]


def test_run_tasks_keeps_task_order() -> None:
    with open_executor(workers=2) as ex:
        assert run_tasks(ex, _double, [[1, 2], [3], [], [4, 5]]) == [2, 4, 6, 8, 10]
    assert run_tasks(SerialExecutor(), _double, [[7]]) == [14]


def test_serial_error_is_raised_from_result() -> None:
    fut = SerialExecutor().submit(int, "x")
    with pytest.raises(ValueError):
        fut.result()


def test_bad_workers() -> None:
    with pytest.raises(ConfigError, match="workers"), open_executor(workers=0):
        pass


@pytest.mark.dask
def test_serial_processes_and_dask_agree(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    pytest.importorskip("parc.recognition.particle")
    recs = "test_bench_support:toy,pf:30"  # the toy is reused (reset(seed=...)); pf:30 is rebuilt per trial
    serial = run_fig7(_config(tmp_path / "s", recs, workers=1))
    procs = run_fig7(_config(tmp_path / "p", recs, workers=2))
    with distributed.LocalCluster(
        processes=False, n_workers=1, threads_per_worker=1, dashboard_address=":0"
    ) as cluster:
        dask = run_fig7(_config(tmp_path / "d", recs, scheduler=cluster.scheduler_address))
    ref = without_timings(serial.tables)
    assert ref["fig7_summary"] and len(ref["fig7_summary"]) == len(recs.split(","))
    assert without_timings(procs.tables) == ref
    assert without_timings(dask.tables) == ref


@pytest.mark.dask
def test_unreachable_scheduler() -> None:
    pytest.importorskip("distributed")
    with (
        pytest.raises(ConfigError, match="cannot connect"),
        open_executor(scheduler="tcp://127.0.0.1:9", connect_timeout_s=0.5),
    ):
        pass


@pytest.mark.dask
def test_dask_cluster_on_loopback_with_a_worker_process(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    pytest.importorskip("parc.recognition.particle")
    recs = "pf:30,exact"  # importable by a separate worker process (the toy recognizer lives in tests/)
    serial = run_fig7(_config(tmp_path / "s", recs, workers=1))
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=":0", processes=True
    ) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        dask = run_fig7(_config(tmp_path / "d", recs, scheduler=cluster.scheduler_address))
    assert without_timings(dask.tables) == without_timings(serial.tables)


def test_batches_of_a_shared_particle_filter_do_not_depend_on_the_workers(tmp_path: Path) -> None:
    from parc.bench.trials import BATCH

    recs = "pf:30"  # more trials than one batch: the batches share a filter, re-seeded per trial
    serial = run_fig7(_config(tmp_path / "s", recs, workers=1, trials=BATCH + 5))
    procs = run_fig7(_config(tmp_path / "p", recs, workers=2, trials=BATCH + 5))
    assert without_timings(procs.tables) == without_timings(serial.tables)
    assert serial.tables["fig7_summary"][0]["trials"] == BATCH + 5
