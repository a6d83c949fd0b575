"""One factory for every recognizer (specs, options, errors), the auto recognizer, mode="uniform" and
after_end from the CLI and the pipeline config, and recursive libraries (never a RecursionError)."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

from conftest import NOISY, kitchen, tv
from parc.cli import main
from parc.config import loads_config
from parc.errors import ConfigError, PlanLibraryError, StateSpaceTooLarge
from parc.plan.execution import ExecutionModel
from parc.plan.library import PlanLibrary, Rule
from parc.plan.noise import NoiseModel
from parc.recognition import FLAG_TRUNCATED, ExactRecognizer, ParticleFilterRecognizer, recognize
from parc.recognition.auto import AUTO_THRESHOLD_SYMMETRY_FITS, AutoRecognizer
from parc.recognition.exact import count_states
from parc.recognition.factory import create_recognizer, parse_spec
from parc.synth.scenarios import sample_scenario, sample_scenarios


def test_specs_build_the_right_recognizer() -> None:
    lib = kitchen(NOISY)
    assert isinstance(create_recognizer(lib), AutoRecognizer)  # the default
    assert isinstance(create_recognizer(lib, "exact"), ExactRecognizer)
    pf = create_recognizer(lib, "pf:200:bootstrap", seed=3)
    assert isinstance(pf, ParticleFilterRecognizer) and pf.proposal == "bootstrap" and pf.n_particles == 200
    pf = create_recognizer(lib, "pf:50:adapted:systematic")
    assert isinstance(pf, ParticleFilterRecognizer) and (pf.proposal, pf.resampling) == ("adapted", "systematic")
    pf = create_recognizer(lib, "particle", budget_ms=5)
    assert isinstance(pf, ParticleFilterRecognizer) and pf.n_particles == 1000 and pf.budget_ms == 5
    pf = create_recognizer(lib, "pf:100:budget_ms=2", budget_ms=9)  # the spec's options win
    assert isinstance(pf, ParticleFilterRecognizer) and pf.budget_ms == 2
    assert parse_spec("PF:10:Bootstrap").options == (("n_particles", 10), ("proposal", "bootstrap"))
    custom = create_recognizer(lib, "parc.recognition.exact:ExactRecognizer:max_states=1000")
    assert isinstance(custom, ExactRecognizer) and custom.max_states == 1000


def test_bad_specs_and_options_name_what_is_valid() -> None:
    lib = kitchen()
    with pytest.raises(ConfigError, match="expected auto, exact, pf:N"):
        create_recognizer(lib, "magic")
    with pytest.raises(ConfigError, match="positive number of particles"):
        create_recognizer(lib, "pf:0")
    with pytest.raises(ConfigError, match=r"recognizer 'exact': bad option 'n_particles' \(expected .*max_states"):
        create_recognizer(lib, "exact", n_particles=5)
    with pytest.raises(ConfigError, match="proposal: expected one of 'adapted', 'bootstrap'"):
        create_recognizer(lib, "pf:10:fancy")
    with pytest.raises(ConfigError, match="resampling: expected one of"):
        create_recognizer(lib, "pf:10:adapted:residual")
    with pytest.raises(ConfigError, match="after_end"):
        create_recognizer(lib, "exact", after_end=2.0)
    with pytest.raises(ConfigError, match="not key=value"):
        create_recognizer(lib, "pf:10:adapted:optimal:oops")


def test_auto_picks_exact_on_small_and_the_filter_on_large_state_spaces() -> None:
    lib = kitchen(NOISY)
    auto = create_recognizer(lib, "auto", seed=0)
    assert isinstance(auto, AutoRecognizer) and auto.choice == "exact"
    trace = ["e", "c", "d"]
    got = recognize(auto, trace)
    ref = recognize(ExactRecognizer(lib), trace)
    assert [b.probabilities for b in got] == [b.probabilities for b in ref]
    assert got[-1].info["auto"] == "exact" and "50 reachable states" in got[-1].info["auto_reason"]
    assert got[-1].info["auto_bound"] == 0.0
    # above the bound (finite state space): the bounded exact recognizer (issue 21), with its error bound
    small = create_recognizer(lib, "auto:max_states=10", seed=0)
    assert isinstance(small, AutoRecognizer) and small.choice == "bounded"
    b = recognize(small, trace)[-1]
    assert b.info["auto"] == "bounded" and "more than 10" in small.reason and f"threshold {AUTO_THRESHOLD_SYMMETRY_FITS:g}" in small.reason  # (over canonical states)
    assert b.info["auto_bound"] == b.info["error_bound"] and 0.0 <= b.info["auto_bound"] <= 1.0
    assert tv(b.probabilities, got[-1].probabilities) <= b.info["auto_bound"] + 1e-12


def test_auto_switches_to_the_filter_when_exact_steps_exceed_the_budget() -> None:
    lib = kitchen(NOISY)
    auto = AutoRecognizer(lib, budget_ms=1e-6, patience=2, seed=0)  # every exact step is over budget
    beliefs = recognize(auto, ["e", "c", "d", "a"])
    assert [b.info["auto"] for b in beliefs] == ["exact", "exact", "particle", "particle"]
    assert "switched to the particle filter after observation 2" in auto.reason
    ref = recognize(ExactRecognizer(lib), ["e", "c", "d", "a"])
    assert tv(beliefs[-1].probabilities, ref[-1].probabilities) < 1e-9  # 50 states <= N: still exact
    auto.reset()
    assert auto.choice == "exact" and auto.belief.info["auto"] == "exact"


def _or_library() -> PlanLibrary:
    """G -> a (0.5) | <b, c> (0.5)."""
    return PlanLibrary(
        ("a", "b", "c"), ("G",), ("G",), (Rule("G", ("a",), probability=0.5), Rule("G", ("b", "c"), probability=0.5))
    )


def test_uniform_mode_honours_the_or_probabilities() -> None:
    """Issue 11: P(a first) = 1/2 (not 1/3) in next_steps, the sampler and the exact recognizer."""
    lib = _or_library()
    em = ExecutionModel(lib, mode="uniform")
    first = {lib.terminals[s.action]: s.probability for s in em.next_steps(em.initial_state(0))}
    assert first == pytest.approx({"a": 0.5, "b": 0.25, "c": 0.25})
    sc = sample_scenarios(lib, 20_000, seed=0, execution=em)
    share = np.mean([s.actions[0] == "a" for s in sc])
    assert share == pytest.approx(0.5, abs=4 * np.sqrt(0.25 / 20_000))
    ex = create_recognizer(lib, "exact", mode="uniform")
    assert dict(ex.belief.next_actions) == pytest.approx({"a": 0.5, "b": 0.25, "c": 0.25})
    # with one rule per node, uniform is "uniform over the next terminals"; authors: uniform over children
    one = PlanLibrary(("a", "b", "c"), ("G", "H"), ("G",), (Rule("G", ("a", "H")), Rule("H", ("b", "c"))))
    em = ExecutionModel(one, mode="uniform")
    assert {one.terminals[s.action]: s.probability for s in em.next_steps(em.initial_state(0))} == pytest.approx(
        {"a": 1 / 3, "b": 1 / 3, "c": 1 / 3}
    )
    em = ExecutionModel(one)
    assert {one.terminals[s.action]: s.probability for s in em.next_steps(em.initial_state(0))} == pytest.approx(
        {"a": 1 / 2, "b": 1 / 4, "c": 1 / 4}
    )


def test_mode_and_after_end_are_cli_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from parc.corpus import save_library

    path = tmp_path / "or.yaml"
    save_library(_or_library(), path)
    monkeypatch.setattr("sys.stdin", io.StringIO("a\n"))
    assert main(["recognize", str(path), "--exact", "--json", "--mode", "uniform", "--after-end", "0"]) == 0
    rec = next(r for x in capsys.readouterr().out.splitlines() if (r := json.loads(x))["type"] == "belief")
    assert rec["info"]["p_end"] == pytest.approx(1.0)  # after_end = 0: a finished plan emits nothing more
    monkeypatch.setattr("sys.stdin", io.StringIO(""))
    with pytest.raises(SystemExit):
        main(["recognize", str(path), "--mode", "random"])


def test_pipeline_config_fields() -> None:
    cfg = loads_config("library: teadomain\nrecognizer: {type: 'pf:300:bootstrap', after_end: 0.0, mode: uniform}\n")
    assert (cfg.recognizer.type, cfg.recognizer.after_end, cfg.recognizer.mode) == ("pf:300:bootstrap", 0.0, "uniform")
    assert loads_config("library: teadomain\n").recognizer.type == "auto"  # the default
    with pytest.raises(ConfigError, match=r"recognizer\.type"):
        loads_config("library: teadomain\nrecognizer: {type: magic}\n")
    with pytest.raises(ConfigError, match=r"recognizer\.mode"):
        loads_config("library: teadomain\nrecognizer: {mode: random}\n")
    rec = create_recognizer(kitchen(), cfg.recognizer.type, seed=0, after_end=0.0, mode="uniform")
    assert isinstance(rec, ParticleFilterRecognizer) and rec.execution.mode == "uniform"
    assert rec.execution.after_end == 0.0


# -- recursive libraries with a way out (issue 14, item 2) --------------------------------------------------
def _recursive(kind: str) -> PlanLibrary:
    a_b = ("a", "b")
    if kind == "left":  # G -> G a | b
        rules = (Rule("G", ("G", "a"), ((0, 1),)), Rule("G", ("b",)))
        return PlanLibrary(a_b, ("G",), ("G",), rules, noise=NoiseModel(mislabeled=0.1, missing=0.05))
    if kind == "unordered":  # G -> {G, a} | b
        rules = (Rule("G", ("G", "a")), Rule("G", ("b",)))
        return PlanLibrary(a_b, ("G",), ("G",), rules, noise=NoiseModel(mislabeled=0.1, missing=0.05))
    if kind == "unit":  # G -> H | b ; H -> G | a
        rules = (Rule("G", ("H",)), Rule("G", ("b",)), Rule("H", ("G",)), Rule("H", ("a",)))
        return PlanLibrary(a_b, ("G", "H"), ("G",), rules, noise=NoiseModel(mislabeled=0.1))
    if kind == "mutual":  # G -> H a | b ; H -> G b | a
        rules = (
            Rule("G", ("H", "a"), ((0, 1),)),
            Rule("G", ("b",)),
            Rule("H", ("G", "b"), ((0, 1),)),
            Rule("H", ("a",)),
        )
        return PlanLibrary(a_b, ("G", "H"), ("G",), rules, noise=NoiseModel(mislabeled=0.1, extraneous=0.05))
    rules = (Rule("G", ("a", "G"), ((0, 1),), probability=0.9), Rule("G", ("b",), probability=0.1))  # right
    return PlanLibrary(a_b, ("G",), ("G",), rules, noise=NoiseModel(mislabeled=0.1, missing=0.05))


@pytest.mark.parametrize("kind", ["left", "unordered", "unit", "mutual", "right"])
def test_recursive_libraries_run_everywhere_without_recursion_error(kind: str) -> None:
    lib = _recursive(kind)
    em = ExecutionModel(lib)
    steps = em.next_steps(em.initial_state(0))
    assert steps and sum(s.probability for s in steps) == pytest.approx(1.0)
    scen = sample_scenarios(lib, 30, seed=0)
    assert all(s.actions for s in scen)
    with pytest.raises(StateSpaceTooLarge, match="recursion reachable") as err:  # auto reads the flag, not the text
        count_states(em, 1000)
    assert err.value.recursive and err.value.lower_bound is None
    auto = create_recognizer(lib, "auto", seed=0, max_enumerated=300)
    assert isinstance(auto, AutoRecognizer) and auto.choice == "particle"
    for spec in ("auto", "pf:100", "pf:100:bootstrap"):
        # max_enumerated: the unordered recursion's missing-action chains explode combinatorially
        rec = create_recognizer(lib, spec, seed=0, max_enumerated=300)
        for s in scen[:3]:
            for b in recognize(rec, s.observed):
                assert sum(b.probabilities) == pytest.approx(1.0)
    if kind in ("left", "unordered", "unit", "mutual"):  # the first expansion nests without bound: cut, flagged
        assert em.n_truncated > 0
        pf = ParticleFilterRecognizer(lib, n_particles=300, seed=0)
        assert FLAG_TRUNCATED in pf.belief.flags or any(
            FLAG_TRUNCATED in b.flags for b in recognize(pf, ["b", "a", "a"])
        )


def test_a_plan_that_rarely_ends_hits_the_samplers_bound_with_a_clear_message() -> None:
    lib = PlanLibrary(
        ("a", "b"),
        ("G",),
        ("G",),
        (Rule("G", ("a", "G"), ((0, 1),), probability=0.999), Rule("G", ("b",), probability=0.001)),
    )
    with pytest.raises(PlanLibraryError, match=r"max_steps=50 steps without finishing .*raise max_steps"):
        for seed in range(5):
            sample_scenario(lib, seed, max_steps=50)
    pf = ParticleFilterRecognizer(lib, n_particles=100, seed=0)  # 300 nested repetitions: no RecursionError
    beliefs = recognize(pf, ["a"] * 300)
    assert sum(beliefs[-1].probabilities) == pytest.approx(1.0) and beliefs[-1].explanations
