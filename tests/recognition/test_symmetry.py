"""Symmetry reduction of the execution states (interchangeable steps, issue 21 round 7): the same goal posteriors
from one canonical state per class; the bounded recognizer's reported error stays honest."""

from __future__ import annotations

import io
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from approx_cases import PAPER, state_tv

from conftest import tv
from parc.errors import ConfigError
from parc.plan.execution import ExecState, ExecutionModel
from parc.plan.library import PlanLibrary, Rule
from parc.plan.symmetry import twin_classes
from parc.recognition import ExactRecognizer
from parc.recognition.auto import AutoRecognizer
from parc.recognition.bounded import BoundedRecognizer
from parc.recognition.exact import count_states
from parc.recognition.factory import create_recognizer
from parc.synth.scenarios import sample_scenarios


def twins_library() -> PlanLibrary:
    """Twins at two levels, twins whose symmetry an order pair breaks, and an OR choice inside a twin."""
    return PlanLibrary(
        terminals=("a", "b", "c", "d"),
        nonterminals=("G1", "G2", "G3", "S", "T"),
        goals=("G1", "G2", "G3"),
        rules=(
            Rule("G1", ("S", "b", "S")),  # twin S, unordered
            Rule("G2", ("a", "a", "c", "a"), ((0, 3),)),  # a0 before a3 breaks every pair: no twins
            Rule("G3", ("T", "a", "T", "a", "d"), ((1, 4), (3, 4))),  # T ~ T; a1 ~ a3 (both before d)
            Rule("S", ("a", "c"), ((0, 1),), probability=0.6),
            Rule("S", ("c", "a", "a"), probability=0.4),  # a ~ a inside
            Rule("T", ("b",)),
        ),
        goal_priors=(0.4, 0.35, 0.25),
        noise=PAPER,
        name="twins",
    )


def test_twin_classes_follow_the_order() -> None:
    assert twin_classes(("a", "a", "a"), (0, 0, 0)) == ((0, 1, 2),)
    assert twin_classes(("a", "a"), (0, 0b01)) == ()  # a0 before a1: not interchangeable
    assert twin_classes(("a", "b", "a"), (0, 0b101, 0)) == ((0, 2),)  # both before b
    assert twin_classes(("a", "b", "a"), (0, 0b001, 0)) == ()  # only a0 before b
    assert twin_classes(("a", "a", "b"), (0b100, 0b100, 0)) == ((0, 1),)  # both after b
    assert twin_classes(("a", "b"), (0, 0)) == ()


@pytest.mark.parametrize(
    ("mode", "level"), [("authors", True), ("uniform", True), ("authors", "residual"), ("uniform", "residual")]
)
def test_canonical_states_are_fewer_and_give_exact_posteriors(mode: str, level: bool | str) -> None:
    lib = twins_library()
    raw = ExecutionModel(lib, mode=mode)  # type: ignore[arg-type]
    sym = raw.with_symmetry(level)  # type: ignore[arg-type]
    assert (
        sym.symmetry and not raw.symmetry and sym.with_symmetry(level) is sym and sym.with_symmetry(False).mode == mode
    )  # type: ignore[arg-type]
    assert count_states(sym, 10**6) < count_states(raw, 10**6)
    if level == "residual":
        assert count_states(sym, 10**6) < count_states(raw.with_symmetry(), 10**6)
    exact = ExactRecognizer(lib, execution=raw)
    rec = BoundedRecognizer(lib, execution=sym)
    eager_sym = ExactRecognizer(lib, execution=sym)  # the eager exact recognizer over canonical states
    for s in sample_scenarios(lib, 6, seed=3, execution=raw):
        exact.reset(), rec.reset(), eager_sym.reset()
        for o in s.observed:
            e, b, q = exact.observe(o), rec.observe(o), eager_sym.observe(o)
            assert np.allclose(e.probabilities, b.probabilities, rtol=0, atol=1e-12)
            assert np.allclose(e.probabilities, q.probabilities, rtol=0, atol=1e-12)
            assert e.info["log_evidence"] == pytest.approx(b.info["log_evidence"], abs=1e-9)
            assert e.info["p_finished"] == pytest.approx(b.info["p_finished"], abs=1e-12)
            na, nb = dict(e.next_actions), dict(b.next_actions)
            assert set(na) == set(nb) and all(abs(na[k] - nb[k]) < 1e-12 for k in na)
            assert b.info["error_bound"] == 0.0 == b.info["discarded_total"]
            # the exact belief summed over each class is the reduced one
            by_class: dict[ExecState, float] = defaultdict(float)
            for st, w in exact.state_distribution():
                by_class[sym.canonical_state(st)] += w
            assert state_tv(list(by_class.items()), rec.state_distribution()) < 1e-12


@pytest.mark.parametrize(
    ("threshold", "level", "goal_mass"),
    [(0.002, True, False), (0.02, True, False), (0.002, "residual", False), (0.02, "residual", False),
     (0.02, "residual", True)],
)  # fmt: skip
def test_reported_error_never_under_reports_with_symmetry(threshold: float, level: bool | str, goal_mass: bool) -> None:
    lib = twins_library()
    exact = ExactRecognizer(lib)
    rec = BoundedRecognizer(lib, threshold=threshold, symmetry=level, goal_mass=goal_mass)  # type: ignore[arg-type]
    sym = rec.execution
    dropped = False
    for s in sample_scenarios(lib, 8, seed=11):
        exact.reset(), rec.reset()
        for o in s.observed:
            e, b = exact.observe(o), rec.observe(o)
            bound = b.info["error_bound"]
            assert tv(e.probabilities, b.probabilities) <= bound + 1e-9
            by_class: dict[ExecState, float] = defaultdict(float)
            for st, w in exact.state_distribution():
                by_class[sym.canonical_state(st)] += w
            assert state_tv(list(by_class.items()), rec.state_distribution()) <= bound + 1e-9
            dropped |= b.info["discarded_mass"] > 0
    assert dropped


@pytest.mark.parametrize("level", [True, "residual"])
def test_explanations_are_a_class_representative(level: bool | str) -> None:
    lib = twins_library()
    rec = BoundedRecognizer(lib, symmetry=level)  # type: ignore[arg-type]
    sym = rec.execution
    for o in ("a", "c", "a"):
        rec.observe(o)
    states = [st for st, _ in rec.state_distribution()]
    assert all(sym.canonical_state(st) == st for st in states)
    text = [h for h in rec.belief.explanations]
    assert text  # described from a representative
    described = [sym.describe(st) for st in states]
    if level == "residual":  # a started node shows what is left of it only: no done child inside
        assert not any("▸" in d and "✓" in d.split("▸", 1)[1] for d in described)
    else:
        assert any("✓" in d for d in described)


def test_factory_and_auto_options() -> None:
    lib = twins_library()
    rec = create_recognizer(lib, "exact:lazy=true:threshold=1e-3:symmetry=true")
    assert isinstance(rec, BoundedRecognizer) and rec.execution.symmetry
    assert not create_recognizer(lib, "exact:lazy=true").execution.symmetry  # type: ignore[attr-defined]
    res = create_recognizer(lib, "exact:lazy=true:symmetry=residual")
    assert res.execution.symmetry == "residual"  # type: ignore[attr-defined]
    with pytest.raises(ConfigError, match="symmetry"):
        create_recognizer(lib, "exact:lazy=true:symmetry=3")
    with pytest.raises(ConfigError, match="symmetry"):
        create_recognizer(lib, "exact:lazy=true:symmetry=blocks")
    with pytest.raises(ConfigError, match="symmetry"):
        create_recognizer(lib, "exact:lazy=true:symmetry=true", execution=ExecutionModel(lib))
    auto = AutoRecognizer(lib, max_states=5)  # forced onto the bounded method: with symmetry by default
    assert auto.choice == "bounded" and auto.recognizer.execution.symmetry == "residual"  # type: ignore[union-attr]
    assert "symmetry" in auto.reason
    twins = AutoRecognizer(lib, max_states=5, large_symmetry=True)
    assert twins.recognizer.execution.symmetry == "twins"  # type: ignore[union-attr]
    off = AutoRecognizer(lib, max_states=5, large_symmetry=False)
    assert not off.recognizer.execution.symmetry  # type: ignore[union-attr]


def test_auto_over_canonical_states_is_exact() -> None:
    """``auto:symmetry=true``: auto counts and runs the canonical states (exact here), the posteriors exact's."""
    lib = twins_library()
    auto = create_recognizer(lib, "auto:symmetry=true")
    exact = ExactRecognizer(lib)
    assert auto.choice == "exact" and auto.recognizer.execution.symmetry  # type: ignore[attr-defined]
    for s in sample_scenarios(lib, 3, seed=5):
        auto.reset(), exact.reset()
        for o in s.observed:
            assert np.allclose(auto.observe(o).probabilities, exact.observe(o).probabilities, rtol=0, atol=1e-12)


def test_auto_over_its_bound_runs_the_eager_tables_over_canonical_states_where_they_fit() -> None:
    """588 states over a bound of 300, 181 canonical ones (residual) under it: ``auto`` takes the exact recognizer's
    tables over those (exact posteriors), says so, and without ``large_symmetry`` the bounded method as before."""
    lib = twins_library()
    auto = AutoRecognizer(lib, max_states=300)
    assert auto.choice == "exact" and auto.recognizer.execution.symmetry == "residual"  # type: ignore[union-attr]
    assert "symmetry reduced: residual" in auto.reason and "181 reachable states" in auto.reason
    exact = ExactRecognizer(lib)
    for s in sample_scenarios(lib, 3, seed=7):
        auto.reset(), exact.reset()
        for o in s.observed:
            b = auto.observe(o)
            assert b.info["auto_bound"] == 0.0
            assert np.allclose(b.probabilities, exact.observe(o).probabilities, rtol=0, atol=1e-12)
    twins = AutoRecognizer(lib, max_states=200, large_symmetry="twins")  # 227 canonical states: over, bounded
    assert twins.choice == "bounded" and twins.recognizer.execution.symmetry == "twins"  # type: ignore[union-attr]
    off = AutoRecognizer(lib, max_states=300, large_symmetry=False)
    assert off.choice == "bounded" and not off.recognizer.execution.symmetry  # type: ignore[union-attr]


def test_exact_over_its_bound_runs_over_canonical_states_where_they_fit() -> None:
    """588 states over ``max_states=300``, 181 canonical ones under it: ``exact`` runs over those (the same posteriors
    to rounding, its reason says so); within its bound it is unchanged; ``large_symmetry=False``, an explicit
    ``symmetry`` option, or canonical states over the bound too: refused as before."""
    from parc.errors import StateSpaceTooLarge
    from parc.recognition.pruned import PrunedRecognizer, available

    lib = twins_library()
    full = ExactRecognizer(lib)
    assert full.n_reachable == 588 and full.reason is None and not full.execution.symmetry
    small = ExactRecognizer(lib, max_states=300)
    assert small.n_reachable == 181 and small.execution.symmetry == "residual"
    assert small.reason is not None and "181 canonical states" in small.reason and "more than 300" in small.reason
    spec = create_recognizer(lib, "exact:max_states=300")
    assert isinstance(spec, ExactRecognizer) and spec.n_reachable == 181
    for s in sample_scenarios(lib, 4, seed=11):
        full.reset(), small.reset(), spec.reset()
        for o in s.observed:
            want = full.observe(o)
            got = small.observe(o)
            assert np.allclose(got.probabilities, want.probabilities, rtol=0, atol=1e-12)
            assert np.array_equal(spec.observe(o).probabilities, got.probabilities)
            assert [a for a, _ in got.next_actions] == [a for a, _ in want.next_actions]
    with pytest.raises(StateSpaceTooLarge, match="max_states=300") as refused:
        ExactRecognizer(lib, max_states=300, large_symmetry=False)
    assert "canonical" not in str(refused.value)
    with pytest.raises(StateSpaceTooLarge, match=r"max_states=100.*canonical states \(symmetry residual\) exceed"):
        ExactRecognizer(lib, max_states=100)  # 181 canonical states: over the bound too
    with pytest.raises(StateSpaceTooLarge):
        create_recognizer(lib, "exact:max_states=300:symmetry=false")  # the unreduced states asked for
    with pytest.raises(StateSpaceTooLarge):
        create_recognizer(lib, "exact:max_states=300:large_symmetry=false")
    assert create_recognizer(lib, "exact:max_states=300:symmetry=twins").n_reachable == 227  # type: ignore[attr-defined]
    if available():
        pr = PrunedRecognizer(lib, max_states=300, threshold=0.0)
        assert pr.n_reachable == 181 and pr.execution.symmetry == "residual"


def test_cli_says_when_exact_runs_over_canonical_states(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from parc.cli import main
    from parc.plan.io import dump_library

    lib_path = tmp_path / "twins.yaml"
    lib_path.write_text(dump_library(twins_library()), encoding="utf-8")
    monkeypatch.setattr("sys.stdin", io.StringIO("a\nc\n"))
    rc = main(["recognize", str(lib_path), "-r", "exact:max_states=300"])
    out, err = capsys.readouterr()
    assert rc == 0 and len(out.splitlines()) == 2
    assert err.count("parc recognize: exact recognizer over 181 canonical states (symmetry reduced: residual)") == 1
    monkeypatch.setattr("sys.stdin", io.StringIO("a\n"))
    rc = main(["recognize", str(lib_path), "-r", "exact:max_states=300:large_symmetry=false"])
    out, err = capsys.readouterr()
    assert rc != 0 and "max_states=300" in err and "Traceback" not in err


def test_particle_filters_run_over_canonical_states_by_default() -> None:
    """Both filters, from the class and from the factory alike: ``residual`` by default, ``symmetry=false`` for the
    unreduced states, none on a recursive library; the adapted filter holding every canonical state is exact."""
    from parc.recognition.particle import DEFAULT_SYMMETRY, ParticleFilterRecognizer

    lib = twins_library()
    assert DEFAULT_SYMMETRY == "residual"
    for spec in ("pf:1000", "pf:1000:bootstrap"):
        assert create_recognizer(lib, spec, seed=1).execution.symmetry == "residual"  # type: ignore[attr-defined]
        assert not create_recognizer(lib, f"{spec}:symmetry=false", seed=1).execution.symmetry  # type: ignore[attr-defined]
    assert ParticleFilterRecognizer(lib, seed=1).execution.symmetry == "residual"
    assert ParticleFilterRecognizer(lib, seed=1, symmetry="twins").execution.symmetry == "twins"
    with pytest.raises(ValueError, match="symmetry"):
        ParticleFilterRecognizer(lib, seed=1, symmetry="twins", execution=ExecutionModel(lib))
    rec = PlanLibrary(("a", "b"), ("G",), ("G",), (Rule("G", ("a", "G"), ((0, 1),), probability=0.9),
                                                   Rule("G", ("b",), probability=0.1)))  # fmt: skip
    assert not ParticleFilterRecognizer(rec, seed=1).execution.symmetry
    assert not create_recognizer(rec, "pf:100", seed=1).execution.symmetry  # type: ignore[attr-defined]
    pf, exact = ParticleFilterRecognizer(lib, n_particles=1000, seed=3), ExactRecognizer(lib)  # 181 states < N
    for s in sample_scenarios(lib, 3, seed=11):
        pf.reset(), exact.reset()
        for o in s.observed:
            assert np.allclose(pf.observe(o).probabilities, exact.observe(o).probabilities, rtol=0, atol=1e-9)
