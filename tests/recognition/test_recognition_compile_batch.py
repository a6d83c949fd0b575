"""The batched compilation of the event tables (issue 21): the same tables, state ids and floats as the
one-state-at-a-time law (:meth:`CompiledModel._events`), on libraries with every kind of event."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import NOISY, kitchen
from parc.plan.execution import ExecutionModel
from parc.plan.library import PlanLibrary, Rule
from parc.plan.noise import NoiseModel
from parc.recognition.compiled import SILENT, CompiledModel
from parc.synth.generator import generate_library, generate_preset

PAPER = NoiseModel(mislabeled=0.3, missing=0.05, extraneous=0.05)
ODD = NoiseModel(mislabeled=0.0, missing=0.3, extraneous=0.2)  # no mislabeling: the conf loop is skipped


def _cases() -> list[tuple[str, ExecutionModel]]:
    gen = {
        seed: generate_library(
            n_actions=n, n_goals=3, depth=3, and_branching=3, order_probability=0.4, seed=seed, noise=noise
        )
        for seed, n, noise in ((0, 5, PAPER), (1, 6, ODD), (2, 40, PAPER))  # 40 actions: no prediction rows
    }
    right = PlanLibrary(
        ("a", "b"),
        ("G",),
        ("G",),
        (Rule("G", ("a", "G"), ((0, 1),), probability=0.9), Rule("G", ("b",), probability=0.1)),
        noise=NoiseModel(mislabeled=0.1, missing=0.05, extraneous=0.05),
    )
    return [
        ("kitchen", ExecutionModel(kitchen(NOISY))),
        ("kitchen-seq", ExecutionModel(kitchen(NOISY), sequential_goals=True)),
        ("paper", ExecutionModel(gen[0])),
        ("odd", ExecutionModel(gen[1])),
        ("wide", ExecutionModel(gen[2])),
        ("recursive-seq", ExecutionModel(right, sequential_goals=True)),
    ]


CASES = _cases()


@pytest.mark.parametrize(("name", "em"), CASES, ids=[n for n, _ in CASES])
def test_batched_compilation_is_the_one_state_law(name: str, em: ExecutionModel) -> None:
    limit = 3000
    ref = CompiledModel(em)  # states interned in the order _events meets them, one state after the other
    ref.initial()
    law = []
    i = 0
    while i < min(ref.n_states, limit):
        law.append(ref._events(ref.states[i]))
        i += 1
    cm = CompiledModel(em)
    cm.initial()
    i = 0
    while i < min(cm.n_states, limit):
        j = min(cm.n_states, limit)
        cm.ensure(np.arange(i, j, dtype=np.int64))
        i = j
    n = min(cm.n_states, limit)
    assert n > 20 and cm.states[: ref.n_states] == ref.states[: cm.n_states]  # same ids
    t = cm.n_terminals
    for sid in range(n):
        seg = list(cm.segment(sid))
        got = [(int(cm.sym[k]), int(cm.act[k]), int(cm.nxt[k]), float(cm.prob[k])) for k in seg]
        assert got == law[sid]  # same events, same order, same floats
        p = np.array([e[3] for e in law[sid]])
        sym = np.array([e[0] for e in law[sid]], dtype=np.int64)
        assert int(cm.n_silent[sid]) == int(np.count_nonzero(sym == SILENT))
        assert int(cm.rank[sid]) == sid and (cm.owner[seg] == sid).all()
        if cm.sym_off is None:  # (the sorted keys of the events by symbol: only where no offsets are kept)
            assert (cm.skey[seg] == sid * (t + 3) + sym + 2).all()
        else:
            assert len(cm.skey) == 0
        if len(p):
            c = np.cumsum(p)
            c /= c[-1]
            c[-1] = 1.0
            assert np.array_equal(cm.key[seg], sid + c)
        if cm.pred_rows is not None and cm.sym_off is not None:
            loud = sym != SILENT
            acts = np.array([e[1] for e in law[sid]], dtype=np.int64)
            la = loud & (acts >= 0)
            want = np.concatenate(
                (
                    np.bincount(sym[loud] + 1, weights=p[loud], minlength=t + 1),
                    np.bincount(acts[la], weights=p[la], minlength=t),
                )
            )
            assert np.array_equal(cm.pred_rows[cm.crank[sid]], want)
            assert np.array_equal(cm.sym_off[cm.crank[sid], 1:], np.cumsum(np.bincount(sym + 2, minlength=t + 2)))
        else:
            assert name == "wide"


def test_compaction_fills_its_share_with_the_most_recent_tables() -> None:
    """Past max_states the rebuild keeps the states asked for and as many of the most recently used
    compiled ones as fit COMPACT_KEEP of the bound with their next states (no more, and not far fewer)."""
    lib = generate_preset("paper-exp2", seed=0, order_probability=0.8).with_noise(PAPER)  # 863 states
    cm = CompiledModel(ExecutionModel(lib), max_states=400)
    cm.compile_all()
    cm.tick()
    recent = np.arange(300, 340, dtype=np.int64)
    cm.ensure(recent)  # used last
    recent_names = {cm.states[k] for k in recent.tolist()}
    assert cm.over_capacity()
    keep = np.arange(10, 15, dtype=np.int64)
    names = [cm.states[k] for k in keep.tolist()]
    new = cm.compact(keep)
    assert [cm.states[k] for k in new.tolist()] == names
    assert 190 <= cm.n_states <= 200  # filled to its share (with next states), not left half empty
    kept = {cm.states[k] for k in range(cm.n_states) if cm.length[k] >= 0}
    assert recent_names <= kept and len(kept) > len(recent_names) + 5  # the most recent first, then others
