"""Partial results and ``--resume``: a killed or interrupted run leaves its finished trials; a resumed run
reuses them and gives the same numbers as an uninterrupted one."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import test_bench_support

from conftest import TOY
from parc.bench import BenchConfig, run_cost, run_fig7
from parc.bench.aggregate import without_timings
from parc.bench.runner import machine_line
from parc.errors import ConfigError
from parc.scoring.report import machine_info

REC = "test_bench_support:interrupting"


def _cfg(out: Path, **kw: object) -> BenchConfig:
    base: dict[str, object] = {
        "libraries": [TOY],
        "recognizers": [REC],
        "noise": ["clean", "paper"],
        "trials": 8,
        "seed": 5,
        "out": out,
        "workers": 1,
        "progress": False,
        "plots": False,
    }
    base.update(kw)
    return BenchConfig(**base)  # type: ignore[arg-type]


@pytest.fixture
def no_interrupt() -> None:
    test_bench_support.INTERRUPT_AFTER["trials"] = 10**9


def _trial_lines(path: Path) -> list[dict[str, object]]:
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()[1:]]


def test_interrupted_run_leaves_its_trials_and_resume_completes_it(tmp_path: Path, no_interrupt: None) -> None:
    full = run_fig7(_cfg(tmp_path / "full"))
    test_bench_support.INTERRUPT_AFTER["trials"] = 9  # inside the second batch (8 trials per batch here)
    with pytest.raises(KeyboardInterrupt):
        run_fig7(_cfg(tmp_path / "cut"))
    log = tmp_path / "cut" / "fig7_trials.jsonl"
    done = _trial_lines(log)
    assert 0 < len(done) < 16  # the batches finished before the interrupt are on disk
    test_bench_support.INTERRUPT_AFTER["trials"] = 10**9
    resumed = run_fig7(_cfg(tmp_path / "cut", resume=True))
    assert resumed.resumed == len(done)
    assert without_timings(resumed.tables) == without_timings(full.tables)
    assert len(_trial_lines(log)) == 16  # complete again, ready for a later --resume


def test_a_line_cut_short_by_a_kill_is_run_again(tmp_path: Path, no_interrupt: None) -> None:
    full = run_fig7(_cfg(tmp_path, trials=24))  # batches of 20: 0-19 and 20-23 per noise condition
    log = tmp_path / "fig7_trials.jsonl"
    lines = log.read_text(encoding="utf-8").splitlines()
    kept = "\n".join(lines[:26]) + "\n" + lines[26][:30]  # as after SIGKILL mid-write
    log.write_text(kept, encoding="utf-8")
    again = run_fig7(_cfg(tmp_path, trials=24, resume=True))
    assert again.resumed == 20  # the first whole batch; the batch the cut line belongs to is run again
    assert without_timings(again.tables) == without_timings(full.tables)


def test_resume_with_more_trials_reuses_the_first_ones(tmp_path: Path, no_interrupt: None) -> None:
    run_fig7(_cfg(tmp_path, trials=20))
    more = run_fig7(_cfg(tmp_path, trials=30, resume=True))
    ref = run_fig7(_cfg(tmp_path / "ref", trials=30))
    assert more.resumed == 40  # one whole batch of 20 trials × 2 noise conditions
    assert without_timings(more.tables) == without_timings(ref.tables)


def test_resume_refuses_other_settings(tmp_path: Path, no_interrupt: None) -> None:
    run_fig7(_cfg(tmp_path))
    with pytest.raises(ConfigError, match="seed"):
        run_fig7(_cfg(tmp_path, seed=6, resume=True))
    with pytest.raises(ConfigError, match="--out"):
        run_fig7(_cfg(None, resume=True))  # type: ignore[arg-type]


def test_without_resume_a_new_run_starts_afresh(tmp_path: Path, no_interrupt: None) -> None:
    run_fig7(_cfg(tmp_path))
    res = run_fig7(_cfg(tmp_path, noise=["clean"]))
    assert res.resumed == 0
    assert len(_trial_lines(tmp_path / "fig7_trials.jsonl")) == 8


def test_cost_resume_reuses_measured_rows(tmp_path: Path) -> None:
    first = run_cost(_cfg(tmp_path, recognizers=["test_bench_support:toy"], noise=["paper"], trials=2, repeats=1))
    again = run_cost(
        _cfg(tmp_path, recognizers=["test_bench_support:toy"], noise=["paper"], trials=2, repeats=1, resume=True)
    )
    assert again.resumed == 1
    assert again.tables["cost"] == first.tables["cost"]  # the same measurement, not a new one


def test_machine_line_names_cpus_and_commit() -> None:
    m = machine_info()
    line = machine_line(m)
    assert f"{m['usable_cpus']} usable of {m['cpu_count']} CPUs" in line and m["cpu"] in line
    if m["git_commit"]:
        assert m["git_commit"] in line
    assert "(abc1234)" in machine_line({**m, "git_commit": "abc1234"})
    assert "(" not in machine_line({**m, "git_commit": None}).split("parc")[-1]
