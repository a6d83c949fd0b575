"""Small-scale runs of every experiment: sane, non-empty, correctly shaped output, files present."""

from __future__ import annotations

import csv
import itertools
import math
from pathlib import Path

import pytest

from conftest import TOY
from parc.bench import BenchConfig, run_accuracy, run_ceiling, run_cost, run_fig7
from parc.bench.aggregate import without_timings
from parc.errors import ConfigError

TOY_REC = "test_bench_support:toy"


def cfg(tmp_path: Path, **kw: object) -> BenchConfig:
    base: dict[str, object] = {
        "libraries": [TOY],
        "recognizers": [TOY_REC],
        "noise": ["clean", "paper"],
        "trials": 6,
        "seed": 3,
        "out": tmp_path,
        "workers": 1,
        "progress": False,
    }
    base.update(kw)
    return BenchConfig(**base)  # type: ignore[arg-type]


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(encoding="utf-8") as f:
        return list(csv.DictReader(f))


def in_unit(v: float) -> bool:
    return -1e-9 <= v <= 1 + 1e-9


@pytest.mark.slow
def test_fig7(tmp_path: Path) -> None:
    res = run_fig7(cfg(tmp_path, recognizers=[f"{TOY_REC},{TOY_REC}:jitter=0.5"]))
    names = {f.name for f in res.files}
    assert {"fig7_by_observation.csv", "fig7_by_completion.csv", "fig7_summary.csv", "summary.md", "run.json"} <= names
    assert {"fig7_toy.png", "fig7_by_observation_toy.png"} <= names
    summ = res.tables["fig7_summary"]
    assert len(summ) == 4  # 2 recognizers × 2 noise conditions
    for r in summ:
        assert r["trials"] == 6
        assert in_unit(r["final_top1"]) and in_unit(r["ever_first"]) and in_unit(r["final_p_true"])
        assert 1.0 <= r["final_rank"] <= 3.0
    comp = res.tables["fig7_by_completion"]
    assert len(comp) == 4 * 11
    assert {r["completion_pct"] for r in comp} == set(range(0, 101, 10))
    for r in comp:
        assert 1.0 <= r["mean_rank"] <= 3.0 and in_unit(r["top1"]) and in_unit(r["p_true"])
        if r["completion_pct"] == 0:
            assert r["mean_rank"] == pytest.approx(2.0)  # uniform prior over 3 goals, ties split
            assert r["top1"] == pytest.approx(1 / 3)
    rows = read_csv(tmp_path / "fig7_by_observation.csv")
    assert rows and rows[0]["observation"] == "0" and set(rows[0]) >= {"library", "recognizer", "noise", "mean_rank"}
    assert "final top-1" in (tmp_path / "summary.md").read_text(encoding="utf-8")


def test_fig7_without_plots(tmp_path: Path) -> None:
    res = run_fig7(cfg(tmp_path, plots=False, noise=["clean"]))
    assert not any(f.suffix == ".png" for f in res.files)
    assert len(res.tables["fig7_summary"]) == 1


def test_accuracy_with_sweeps(tmp_path: Path) -> None:
    pytest.importorskip("parc.recognition.particle")
    res = run_accuracy(
        cfg(
            tmp_path,
            recognizers=[TOY_REC],
            noise=["clean"],
            noise_sweep=True,
            levels=(0.0, 0.2),
            particle_sweep=True,
            particles=(20, 50),
            sweep_trials=4,
        )
    )
    acc = res.tables["accuracy"]
    assert len(acc) == 1
    a = acc[0]
    for k in ("final_top1", "per_step_top1", "ever_first", "next1", "next3"):
        assert in_unit(a[k]), k
    assert a["next1"] <= a["next3"] + 1e-12
    frf = res.tables["first_ranked_first"]
    assert [r["k"] for r in frf] == list(range(1, len(frf) + 1))
    assert all(b["ever_first"] >= a_["ever_first"] for a_, b in itertools.pairwise(frf))  # monotone in k
    ns = res.tables["noise_sweep"]
    assert {(r["noise_type"], r["level"]) for r in ns} == {
        (t, lv) for t in ("mislabeled", "missing", "extraneous") for lv in (0.0, 0.2)
    }
    ps = res.tables["particle_sweep"]
    assert sorted(r["n_particles"] for r in ps if r["n_particles"] != "") == [20, 50]
    assert any(r["recognizer"] == TOY_REC for r in ps)  # non-pf recognizers are the reference lines
    names = {f.name for f in res.files}
    assert {"accuracy.csv", "noise_sweep.csv", "particle_sweep.csv", "noise_sweep.png", "particle_sweep.png"} <= names


def test_cost(tmp_path: Path) -> None:
    res = run_cost(cfg(tmp_path, noise=["paper"], trials=3, repeats=2))
    (row,) = res.tables["cost"]
    assert row["observations"] > 0 and row["repeats"] == 2
    assert 0 < row["obs_median_ms"] <= row["obs_p95_ms"] <= row["obs_max_ms"]
    assert row["init_ms"] > 0 and row["peak_mem_mb"] > 0
    text = (tmp_path / "summary.md").read_text(encoding="utf-8")
    assert "tracemalloc" in text and "31 ms" in text


def test_ceiling(tmp_path: Path) -> None:
    pytest.importorskip("parc.recognition.exact")
    pytest.importorskip("parc.recognition.particle")
    res = run_ceiling(cfg(tmp_path, recognizers=["pf:20,pf:500,exact"], trials=8))
    rows = res.tables["ceiling"]
    assert {(r["noise"], r["n_particles"]) for r in rows} == {(c, n) for c in ("clean", "paper") for n in (20, 500)}
    for r in rows:
        assert r["trials"] == 8 and in_unit(r["pf_final_top1"]) and in_unit(r["exact_final_top1"])
        assert r["mean_kl"] >= 0 and in_unit(r["mean_tv"])
        assert r["final_top1_diff"] == pytest.approx(r["pf_final_top1"] - r["exact_final_top1"])
    by = {(r["noise"], r["n_particles"]): r for r in rows}
    assert by[("paper", 500)]["mean_tv"] < by[("paper", 20)]["mean_tv"]  # more particles, closer to exact
    small = res.tables["ceiling_smallest_n"]
    assert len(small) == 2
    steps = res.tables["ceiling_by_step"]
    assert steps and all(s["kl"] >= 0 and not math.isnan(s["tv"]) for s in steps)
    assert "ceiling.png" in {f.name for f in res.files}


@pytest.mark.slow
def test_same_seed_same_numbers_and_seed_matters(tmp_path: Path) -> None:
    a = run_fig7(cfg(tmp_path / "a", noise=["paper"]))
    b = run_fig7(cfg(tmp_path / "b", noise=["paper"]))
    c = run_fig7(cfg(tmp_path / "c", noise=["paper"], seed=4))
    assert without_timings(a.tables) == without_timings(b.tables)
    assert a.tables["fig7_by_observation"] != c.tables["fig7_by_observation"]


def test_recognizer_spec_options() -> None:
    from parc.bench.specs import RecognizerSpec

    s = RecognizerSpec.parse("pf:1000:adapted:budget_ms=2.5")
    assert (s.kind, s.n_particles, s.label) == ("pf", 1000, "pf:1000:adapted:budget_ms=2.5")
    assert s.options == (("n_particles", 1000), ("proposal", "adapted"), ("budget_ms", 2.5))
    assert RecognizerSpec.parse("pf").n_particles == 1000  # the default, written once (parc.defaults)
    assert RecognizerSpec.parse("exact:max_states=5000").options == (("max_states", 5000),)
    c = RecognizerSpec.parse("test_bench_support:toy:jitter=0.5")
    assert (c.kind, c.factory) == ("custom", "test_bench_support:toy")
    with pytest.raises(ConfigError, match="key=value"):
        RecognizerSpec.parse("exact:oops")


def test_config_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="trials"):
        run_fig7(cfg(tmp_path, trials=0))
    with pytest.raises(ConfigError, match="more than once"):
        run_fig7(cfg(tmp_path, recognizers=[f"{TOY_REC},{TOY_REC}"]))
    with pytest.raises(ConfigError, match="expected pf:N"):
        run_fig7(cfg(tmp_path, recognizers=["pf:abc"]))
    with pytest.raises(ConfigError, match="mislabeled"):
        run_fig7(cfg(tmp_path, noise=["bogus=1"]))
