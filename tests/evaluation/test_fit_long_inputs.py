"""Fitting on long inputs (issue 22): no terminals² or steps x terminals table, progress, a clear refusal."""

from __future__ import annotations

import numpy as np
import pytest

from parc.errors import ConfigError
from parc.evaluation.fit import fit_library
from parc.evaluation.forward_backward import FitStructure, Params, Stats, make_tables
from parc.evaluation.traces import LabelledTrace
from parc.plan.library import PlanLibrary, Rule
from parc.plan.noise import NoiseModel, NoiseSpec


def _chains(n_goals: int, length: int, noise: NoiseModel) -> PlanLibrary:
    terms = tuple(f"a{i}" for i in range(n_goals * length))
    goals = tuple(f"G{g}" for g in range(n_goals))
    rules = tuple(
        Rule(goals[g], terms[g * length : (g + 1) * length], tuple((i, i + 1) for i in range(length - 1)))
        for g in range(n_goals)
    )
    return PlanLibrary(terms, goals, goals, rules, noise=noise)


def test_the_sparse_confusion_is_the_noise_models_matrix() -> None:
    lib = _chains(3, 3, NoiseModel(0.2, 0.05, 0.05, overrides=(("a1", NoiseSpec(0.3, 0.0, 0.0, (("a4", 1.0), ("a5", 3.0)))),)))
    t = lib.terminals
    want = np.zeros((len(t), len(t)))
    for i, a in enumerate(t):
        for b, p in lib.noise.confusion_for(a, t).items():
            want[i, t.index(b)] = p
    conf = Params.of(lib).confusion
    assert np.allclose(conf.dense(), want, rtol=1e-15, atol=0)
    for o in range(len(t)):
        assert np.allclose(conf.column(o), want[:, o], rtol=1e-15, atol=0)
    assert [(t[j], p) for j, p in conf.row(1)] == [("a4", 0.25), ("a5", 0.75)]


def test_statistics_and_tables_grow_with_the_steps_not_with_the_terminals() -> None:
    # 1,000 terminals (the validator's limit with mislabeled noise), every one confusable with all others
    lib = _chains(100, 10, NoiseModel(0.1, 0.05, 0.05))
    st = FitStructure(lib)
    stats = Stats.empty(st, len(lib.goals))
    sizes = [a.size for a in (stats.m_corr, stats.m_mis, stats.m_ext, stats.m_ec, stats.m_miss, stats.goals)]
    assert max(sizes) <= max(st.n_steps, st.n_terminals) and stats.m_conf is None
    tb = make_tables(st, Params.of(lib), 0.0)
    assert all(v.size <= 4 * max(st.n_steps, st.n_terminals) for v in vars(tb).values() if isinstance(v, np.ndarray))
    traces = [LabelledTrace(f"G{g}", tuple(f"a{10 * g + i}" for i in range(10))) for g in range(0, 100, 7)]
    res = fit_library(lib, traces, max_iter=2)
    assert res.n_traces == len(traces) and res.log_likelihood[1] >= res.log_likelihood[0] - 1e-9


def test_fitting_the_confusion_of_many_terminals_is_refused_with_the_size() -> None:
    lib = _chains(2100, 1, NoiseModel(0.0, 0.05, 0.0))
    with pytest.raises(ConfigError, match=r"2,100 terminals.*without --confusion"):
        fit_library(lib, [LabelledTrace("G0", ("a0",))], confusion=True, max_iter=1)
