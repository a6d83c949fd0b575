"""Property-based tests (hypothesis): generated libraries validate and round-trip; sampled executions respect
every partial order; the sampler's goal and OR-choice frequencies match the library's probabilities."""

from __future__ import annotations

import math
import warnings
from collections import Counter
from collections.abc import Sequence
from functools import cache

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from parc.plan.execution import ExecutionModel
from parc.plan.io import dump_library, loads_library
from parc.plan.library import PlanLibrary, Rule
from parc.plan.noise import NoiseModel, NoiseSpec
from parc.synth.generator import generate_library
from parc.synth.scenarios import sample_scenarios

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def derivable(lib: PlanLibrary, goal: str, seq: Sequence[str]) -> bool:
    """Independent check (not using ExecutionModel): can ``goal`` derive exactly ``seq`` with some choice of
    rules and some interleaving that respects every rule's partial order?

    A symbol derives a set of positions P: a terminal one position holding it; a rule's children a partition
    of P in which, for each order pair (i, j), every position of child i precedes every position of child j.
    """

    @cache
    def derives(sym: str, pos: frozenset[int]) -> bool:
        if lib.is_terminal(sym):
            return len(pos) == 1 and seq[next(iter(pos))] == sym
        return any(split(rule, tuple(sorted(pos))) for rule in lib.rules_for(sym))

    def split(rule: Rule, pos: tuple[int, ...]) -> bool:
        n = len(rule.children)
        if len(pos) < n:
            return False
        preds = [rule.predecessors(j) for j in range(n)]
        parts: list[list[int]] = [[] for _ in range(n)]
        closed = [False] * n

        def assign(k: int) -> bool:
            if k == len(pos):
                return all(parts) and all(derives(c, frozenset(p)) for c, p in zip(rule.children, parts, strict=True))
            for j in range(n):
                if closed[j] or any(not parts[i] for i in preds[j]):
                    continue
                newly = [i for i in preds[j] if not closed[i]]
                for i in newly:
                    closed[i] = True
                parts[j].append(pos[k])
                if assign(k + 1):
                    return True
                parts[j].pop()
                for i in newly:
                    closed[i] = False
            return False

        return assign(0)

    return derives(goal, frozenset(range(len(seq))))


def test_derivable_checker_itself() -> None:
    lib = loads_library("terminals: [a, b, c, d]\ngoals: [G]\nrules:\n  G: <a, S>, d\n  S: b, c\n")
    assert derivable(lib, "G", ["b", "a", "c", "d"])  # interleaving of unordered siblings
    assert derivable(lib, "G", ["a", "b", "c", "d"])
    assert not derivable(lib, "G", ["c", "b", "a", "d"])  # S's order broken
    assert not derivable(lib, "G", ["a", "b", "d", "c"])  # d must come last
    assert not derivable(lib, "G", ["a", "b", "c"])


generated = st.builds(
    dict,
    n_actions=st.integers(1, 6),
    n_goals=st.integers(1, 4),
    depth=st.integers(3, 4),
    and_branching=st.integers(1, 3),
    or_branching=st.integers(1, 3),
    order_probability=st.sampled_from([0.0, 1 / 3, 0.5, 1.0]),
    family=st.sampled_from(["massardi", "alternating"]),
    seed=st.integers(0, 2**32 - 1),
)


@pytest.mark.slow
@SETTINGS
@given(generated)
def test_generated_libraries_validate_round_trip_and_respect_orders(params: dict[str, object]) -> None:
    lib = generate_library(**params)  # type: ignore[arg-type]  # filterwarnings=error: no warning may escape
    assert loads_library(dump_library(lib)) == lib
    for s in sample_scenarios(lib, 5, seed=1):
        assert derivable(lib, s.goal, s.actions), (s.goal, s.actions)


@settings(max_examples=15, deadline=None)
@given(generated, st.sampled_from(["authors", "uniform"]))
def test_noisy_uniform_mode_executions_respect_orders(params: dict[str, object], mode: str) -> None:
    mislabeled = 0.2 if int(params["n_actions"]) > 1 else 0.0  # type: ignore[call-overload]  # one action: nothing to mislabel to
    lib = generate_library(**params, noise=NoiseModel(mislabeled, 0.1, 0.1))  # type: ignore[arg-type]
    em = ExecutionModel(lib, mode="uniform" if mode == "uniform" else "authors")
    for s in sample_scenarios(lib, 5, seed=2, execution=em):
        assert derivable(lib, s.goal, s.actions)


# -- arbitrary libraries round-trip through YAML exactly ------------------------------------------------
names = st.one_of(
    st.from_regex(r"[A-Za-z][A-Za-z0-9_]{0,6}", fullmatch=True),
    st.from_regex(r"[A-Z][a-z]{0,5}\([a-z]{1,5}(, [a-z]{1,4})?\)", fullmatch=True),
    st.sampled_from(["yes", "No", "1.5", "null", "#x", "a: b", "~", "x y", "é", "Pour(water, mug)"]),
)
probs = st.floats(0.01, 10.0, allow_nan=False)


@st.composite
def libraries(draw: st.DrawFn) -> PlanLibrary:
    syms = draw(st.lists(names, min_size=2, max_size=10, unique=True))
    k = draw(st.integers(1, len(syms) - 1))
    nts, terms = syms[:k], syms[k:]
    rules: list[Rule] = []
    for idx, nt in enumerate(nts):
        below = nts[idx + 1 :] + terms  # layered: no recursion without a way out
        n_alts = draw(st.integers(1, 3))
        weighted = draw(st.booleans())
        for _ in range(n_alts):
            kids = draw(st.lists(st.sampled_from(below), min_size=1, max_size=4))
            pairs = draw(st.lists(st.tuples(st.integers(0, len(kids) - 1), st.integers(0, len(kids) - 1)), max_size=4))
            order = tuple((min(i, j), max(i, j)) for i, j in pairs if i != j)
            label = draw(st.sampled_from(["", "", "alt", "x, y"]))
            rules.append(Rule(nt, tuple(kids), order, draw(probs) if weighted else None, label))
    goals = draw(st.lists(st.sampled_from(nts), min_size=1, max_size=len(nts), unique=True))
    priors = draw(st.none() | st.lists(probs, min_size=len(goals), max_size=len(goals)).map(tuple))
    rate = st.sampled_from([0.0, 0.05, 0.1, 1 / 3, 1e-7])
    overrides = {}
    for t in draw(st.lists(st.sampled_from(terms), max_size=2 if len(terms) > 1 else 0, unique=True)):
        conf = draw(st.none() | st.dictionaries(st.sampled_from(terms), probs, min_size=1, max_size=2))
        overrides[t] = NoiseSpec(draw(rate), draw(rate), draw(rate), conf)
    ext = draw(st.none() | st.dictionaries(st.sampled_from(terms), probs, min_size=1, max_size=3))
    # one terminal: nothing to mislabel it as, so no mislabel noise (refused since issue 22)
    mislabeled = draw(rate) if len(terms) > 1 else 0.0
    noise = NoiseModel(mislabeled, draw(rate), draw(rate), ext, overrides)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # unreachable symbols, normalised probabilities
        return PlanLibrary(
            tuple(terms),
            tuple(nts),
            tuple(goals),
            tuple(rules),
            priors,
            noise,
            draw(st.sampled_from(["", "lib", "a: b"])),
            draw(st.sampled_from(["", "one line", "two\nlines"])),
        )


@pytest.mark.slow
@settings(max_examples=80, deadline=None)
@given(libraries())
def test_yaml_round_trip_is_exact(lib: PlanLibrary) -> None:
    text = dump_library(lib)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        back = loads_library(text)
    assert back == lib
    assert dump_library(back) == text


# -- frequencies ----------------------------------------------------------------------------------------
def _within(observed: int, n: int, p: float) -> bool:
    # 4.5 binomial standard deviations: for a correct sampler each comparison fails with probability < 7e-6,
    # so the ~8 comparisons below together fail by chance < 1e-4 — and the seed is fixed, so the test is
    # deterministic; a sampler off by 2 points of probability is caught (4.5 sd is about 1 point at n = 6000)
    return abs(observed / n - p) <= 4.5 * math.sqrt(p * (1 - p) / n)


def test_goal_and_or_choice_frequencies_match_the_library() -> None:
    lib = loads_library(
        """
terminals: [x1, x2, x3, y1, y2, a, b]
goals: {G0: 0.5, G1: 0.3, G2: 0.2}
rules:
  G0:
    - {body: "<x1, a>", probability: 0.6}
    - {body: "<x2, a>", probability: 0.3}
    - {body: "x3", probability: 0.1}
  G1: <a, S, b>
  S:
    - {body: y1, probability: 0.25}
    - {body: "y2, b", probability: 0.75}
  G2: b
"""
    )
    n = 6000
    scen = sample_scenarios(lib, n, seed=2024)
    goals = Counter(s.goal for s in scen)
    for g, p in zip(lib.goals, lib.goal_priors or (), strict=True):
        assert _within(goals[g], n, p), (g, goals[g] / n, p)
    g0 = [s for s in scen if s.goal == "G0"]
    first = Counter(next(a for a in s.actions if a != "a") for s in g0)
    for sym, p in (("x1", 0.6), ("x2", 0.3), ("x3", 0.1)):
        assert _within(first[sym], len(g0), p), (sym, first[sym] / len(g0), p)
    g1 = [s for s in scen if s.goal == "G1"]
    chose_y1 = sum("y1" in s.actions for s in g1)
    assert _within(chose_y1, len(g1), 0.25)
    assert all(sorted(s.actions) in (["a", "b", "y1"], ["a", "b", "b", "y2"]) for s in g1)
