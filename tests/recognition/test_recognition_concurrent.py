"""Concurrent goals (issue 20): max_concurrent=1 is today's recognizer; the exact concurrent recognizer equals a
brute-force enumeration of the joint model written here independently (from the model's definition in
docs/time-and-concurrency.md, with ExecutionModel.next_steps and the NoiseModel only); the filter converges."""

from __future__ import annotations

import functools
import math
from collections import defaultdict

import numpy as np
import pytest

from conftest import kitchen, two_goals
from parc.corpus.load import load_library
from parc.corpus.named import SHIPPED
from parc.plan.execution import DONE, ExecutionModel
from parc.plan.library import PlanLibrary, Rule
from parc.plan.noise import NoiseModel
from parc.recognition.concurrent import ConcurrentRecognizer, joint_bound
from parc.recognition.exact import ExactRecognizer

NOISE = NoiseModel(mislabeled=0.1, missing=0.1, extraneous=0.1)


def three_goals(noise: NoiseModel = NOISE) -> PlanLibrary:
    return PlanLibrary(
        terminals=("a", "b", "c", "d"),
        nonterminals=("X", "Y", "Z"),
        goals=("X", "Y", "Z"),
        rules=(
            Rule("X", ("a", "b"), ((0, 1),)),
            Rule("Y", ("c", "b"), ()),
            Rule("Z", ("d",), ()),
            Rule("Z", ("a", "d"), ((0, 1),)),
        ),
        goal_priors=(0.5, 0.3, 0.2),
        noise=noise,
        name="three",
    )


# -- the oracle: the joint model enumerated path by path ------------------------------------------------
def _plan_events(em: ExecutionModel, x: tuple) -> list[tuple[str | None, tuple, float, bool]]:
    """(symbol or None for silent or "END", next plan state, probability, is noise) of one plan's event."""
    lib = em.library
    terms, nm = lib.terminals, lib.noise
    g, node, pend = x
    out: list[tuple[str | None, tuple, float, bool]] = []
    extr = nm.extraneous_for(terms)
    if pend >= 0:
        acts = [(1.0, terms[pend], (g, node, -1))]
    elif node == DONE:
        for b, q in extr.items():
            out.append((b, x, em.after_end * q, True))
        out.append(("END", x, 1 - em.after_end, True))
        acts = []
    else:
        acts = [(st.probability, terms[st.action], (g, st.node, -1)) for st in em.next_steps(x)]
    for p, a, nx in acts:
        sp = nm.spec(a)
        out.append((a, nx, p * sp.correct, False))
        for b, q in nm.confusion_for(a, terms).items():
            out.append((b, nx, p * sp.mislabeled * q, False))
        for b, q in extr.items():
            out.append((b, (nx[0], nx[1], terms.index(a)), p * sp.extraneous * q, True))
        out.append((None, nx, p * sp.missing, False))
    return [e for e in out if e[2] > 0]


def _joint_events(em: ExecutionModel, k: int, s: float, x: tuple) -> list[tuple[str | None, tuple, float, int]]:
    """One event of joint state ``x`` (tuple of plan states sorted by goal): (symbol, next, p, emitter)."""
    lib = em.library
    pri = dict(enumerate(em.goal_priors))
    used = {p[0] for p in x}
    left = {g: q for g, q in pri.items() if g not in used and q > 0}
    sigma = s if len(x) < k and left else 0.0
    out = []
    for g, q in left.items():
        for sym, nx, p, noise in _plan_events(em, (g, 0, -1)):
            new = tuple(sorted((*x, nx), key=lambda t: t[0]))
            out.append((sym, new, sigma * q / sum(left.values()) * p, -1 if noise else g))
    unf = [i for i, p in enumerate(x) if not (p[1] == DONE and p[2] < 0)]
    chosen = unf if unf else [0]
    for i in chosen:
        for sym, nx, p, noise in _plan_events(em, x[i]):
            new = (*x[:i], nx, *x[i + 1 :])
            out.append((sym, new, (1 - sigma) / len(chosen) * p, -1 if noise else x[i][0]))
    del lib
    return out


def oracle(lib: PlanLibrary, k: int, s: float, obs: list[str], depth: int = 9):
    """P(goal active), the goal-set law and the smoothed attribution, by enumerating (joint state, emitters)."""
    em = ExecutionModel(lib)
    belief: dict[tuple, float] = defaultdict(float)
    for g, q in enumerate(em.goal_priors):
        if q > 0:
            belief[(((g, 0, -1),), ())] += q

    @functools.cache
    def emit(x: tuple, o: str, d: int) -> list[tuple[tuple, float, int]]:
        res: list[tuple[tuple, float, int]] = []
        for sym, nx, p, e in _joint_events(em, k, s, x):
            if sym == o:
                res.append((nx, p, e))
            elif sym is None and d > 0:
                res.extend((y, p * q, f) for y, q, f in emit(nx, o, d - 1))
        return res

    for o in obs:
        nb: dict[tuple, float] = defaultdict(float)
        for (x, hist), w in belief.items():
            for y, p, e in emit(x, o, depth):
                nb[(y, (*hist, e))] += w * p
        z = sum(nb.values())
        belief = {key: v / z for key, v in nb.items()}
    active = np.zeros(len(lib.goals))
    att = [defaultdict(float) for _ in obs]
    sets: dict[tuple, float] = defaultdict(float)
    for (x, hist), w in belief.items():
        for p in x:
            active[p[0]] += w
        sets[tuple(lib.goals[p[0]] for p in x)] += w
        for t, e in enumerate(hist):
            att[t]["noise" if e < 0 else lib.goals[e]] += w
    return active, dict(sets), [dict(a) for a in att]


# -- tests -------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_one_plan_is_todays_posterior(name: str) -> None:
    lib = load_library(name)
    ex = ExactRecognizer(lib)
    cr = ConcurrentRecognizer(lib, max_concurrent=1, method="exact")
    rng = np.random.default_rng(7)
    for _ in range(3):
        ex.reset()
        cr.reset()
        for _ in range(12):
            o = lib.terminals[int(rng.integers(len(lib.terminals)))]
            a, b = ex.observe(o), cr.observe(o)
            assert max(abs(x - y) for x, y in zip(a.probabilities, b.probabilities, strict=True)) <= 1e-9
        assert cr.log_evidence == pytest.approx(ex.log_evidence, abs=1e-9)


@pytest.mark.parametrize("lib", [three_goals(), two_goals(NOISE)], ids=["three", "two"])
@pytest.mark.parametrize("k", [1, 2, 3])
def test_exact_equals_brute_force(lib: PlanLibrary, k: int) -> None:
    rng = np.random.default_rng(k)
    cr = ConcurrentRecognizer(lib, max_concurrent=k, start_probability=0.3, method="exact", tol=1e-13)
    for _ in range(1):
        obs = [lib.terminals[int(i)] for i in rng.integers(len(lib.terminals), size=4)]
        cr.reset()
        for o in obs:
            bel = cr.observe(o)
        active, sets, att = oracle(lib, k, 0.3, obs)
        np.testing.assert_allclose(bel.probabilities, active, atol=1e-7)
        got = dict(cr.joint_distribution())
        for s_, p in sets.items():
            assert got.get(s_, 0.0) == pytest.approx(p, abs=1e-7)
        for mine, theirs in zip(cr.attribution(), att, strict=True):
            for g in set(mine) | set(theirs):
                assert mine.get(g, 0.0) == pytest.approx(theirs.get(g, 0.0), abs=1e-7)


def test_filter_converges_to_exact() -> None:
    lib = kitchen(NOISE)
    rng = np.random.default_rng(3)
    obs = [lib.terminals[int(i)] for i in rng.integers(len(lib.terminals), size=12)]
    ex = ConcurrentRecognizer(lib, max_concurrent=2, method="exact")
    for o in obs:
        ref = np.array(ex.observe(o).probabilities)
    # every joint state kept, no silent layer dropped: the filter is the exact recognizer
    big = ConcurrentRecognizer(lib, max_concurrent=2, method="filter", n_particles=10**6, filter_tol=1e-10, seed=0)
    for o in obs:
        got = np.array(big.observe(o).probabilities)
    np.testing.assert_allclose(got, ref, atol=1e-9)
    errs = []
    for n in (20, 200, 2000):
        e = []
        for seed in range(4):
            f = ConcurrentRecognizer(lib, max_concurrent=2, method="filter", n_particles=n, seed=seed)
            for o in obs:
                got = np.array(f.observe(o).probabilities)
            e.append(float(np.abs(got - ref).max()))
        errs.append(float(np.mean(e)))
    assert errs[-1] <= 0.01
    assert errs[-1] <= errs[0] + 1e-12


def test_interleaved_plans_are_found_and_attributed() -> None:
    lib = three_goals(NoiseModel(missing=0.01, extraneous=0.01, mislabeled=0.01))
    cr = ConcurrentRecognizer(lib, max_concurrent=2, start_probability=0.2, method="exact")
    for o in ["c", "a", "d", "b"]:  # Y = {c, b}, Z = a then d
        bel = cr.observe(o)
    assert set(bel.info["goal_set"]["goals"]) == {"Y", "Z"}
    att = [max(a, key=a.get) for a in cr.attribution()]
    assert att == ["Y", "Z", "Z", "Y"]
    assert "Y" in bel.info["next_by_goal"] or "Z" in bel.info["next_by_goal"]


def test_bound_and_auto_choice() -> None:
    assert joint_bound([2, 3], 1) == 5
    assert joint_bound([2, 3], 2) == 5 + 6
    lib = three_goals()
    cr = ConcurrentRecognizer(lib, max_concurrent=2)
    assert cr.method == "exact" and "auto" in cr.choice
    f = ConcurrentRecognizer(lib, max_concurrent=2, auto_bound=1)
    assert f.method == "filter"
    with pytest.raises(ValueError, match="max_concurrent"):
        ConcurrentRecognizer(lib, max_concurrent=0)
    assert math.isfinite(f.observe("a").info["log_evidence"])


def test_sampled_interleaved_scenarios_are_recognised() -> None:
    from parc.synth.interleave import interleaved_records, sample_interleaved

    lib = three_goals(NoiseModel(missing=0.01, extraneous=0.01, mislabeled=0.01))
    scs = sample_interleaved(lib, 20, k=2, seed=0)
    assert all(len(set(s.goals)) == 2 for s in scs)
    recs = list(interleaved_records(scs[:1]))
    assert len(recs) == len(scs[0].observed) and {r.get("goal") for r in recs} <= {*scs[0].goals, None}
    cr = ConcurrentRecognizer(lib, max_concurrent=2, start_probability=0.2, method="exact")
    hits = att = n = 0
    for s in scs:
        cr.reset()
        for o in s.observed:
            bel = cr.observe(o)
        hits += {g for g, _ in bel.ranking()[:2]} == set(s.goals)
        for a, g in zip(cr.attribution(), s.goal_of, strict=True):
            if g is not None:
                n += 1
                att += max(a, key=lambda k_: a[k_]) == g
    assert hits >= 12 and att / n >= 0.7


def test_fearnhead_clifford_reduction_is_unbiased() -> None:
    from parc.recognition.concurrent import _fearnhead_clifford

    w = np.array([0.5, 0.2, 0.1, 0.1, 0.05, 0.05])
    acc = np.zeros(len(w))
    for s in range(4000):
        idx, nw = _fearnhead_clifford(w, 3, np.random.default_rng(s))
        assert len(idx) <= 3 and len(set(idx.tolist())) == len(idx) and nw.sum() == pytest.approx(1.0)
        acc[idx] += nw
    np.testing.assert_allclose(acc / 4000, w, atol=0.01)
    idx, nw = _fearnhead_clifford(w, 10, np.random.default_rng(0))
    assert idx.tolist() == list(range(6)) and nw.tolist() == w.tolist()
