"""The fast JSON lines of :mod:`parc.events` are the text ``json.dumps`` gives for the same records (issue 22:
``parc recognize --json`` writes a belief per observation of a 10^6-observation trace)."""

from __future__ import annotations

import math
import warnings

import pytest

from parc.corpus import load_library
from parc.events import belief_line, belief_record, observation_line, observation_record, record_line
from parc.recognition.belief import GoalBelief, PlanHypothesis
from parc.recognition.factory import create_recognizer
from parc.synth.scenarios import sample_scenarios


def _beliefs(spec: str, lib_name: str = "teadomain") -> list[GoalBelief]:
    lib = load_library(lib_name)
    rec = create_recognizer(lib, spec, seed=1)
    out = [rec.belief]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for sc in sample_scenarios(lib, 2, seed=4):
            rec.reset()
            out += [rec.observe(s) for s in (*sc.observed, "NotAnAction")]
    return out


@pytest.mark.parametrize("spec", ["exact", "auto", "pf:50"])
def test_belief_and_observation_lines_equal_json_dumps(spec: str) -> None:
    for k, b in enumerate(_beliefs(spec)):
        for kw in ({}, {"frame": k, "t_ns": 10**18 + k}, {"scenario": k, "true_goal": "TeaMaking"}, {"true_goal": None}):
            assert belief_line(b, **kw) == record_line(belief_record(b, **kw))  # type: ignore[arg-type]
            d = belief_record(b, **kw)  # type: ignore[arg-type]
            d["explanations"] = []
            assert belief_line(b, explanations=False, **kw) == record_line(d)  # type: ignore[arg-type]
        sym = b.next_actions[0][0] if b.next_actions else "Hold(é\"\\\n)"
        assert observation_line(sym, scenario=k, true_goal="T") == record_line(observation_record(sym, scenario=k, true_goal="T"))
        assert observation_line(sym, frame=k, t_ns=5) == record_line(observation_record(sym, frame=k, t_ns=5))


def test_unusual_values_take_the_encoder_and_non_finite_numbers_are_refused() -> None:
    b = GoalBelief(
        ("A \u2028 \"x\"", "B\x00"),
        (0.5, 0.5),
        (("a", 1e-320),),
        info={"nested": {"k": [1, 2.5, None, True]}, "flag": False, "big": 10**30, "f": -0.0},
        flags=frozenset({"z", "a"}),
        explanations=(PlanHypothesis("A", 1.0, "A(a)", ("a",)),),
    )
    assert belief_line(b) == record_line(belief_record(b))
    # a key of the record itself in the extras: the generic path, the same result as the record
    assert belief_line(b, goals=1) == record_line(belief_record(b, goals=1))
    bad = GoalBelief(("A",), (math.nan,))
    with pytest.raises(ValueError, match="JSON"):
        belief_line(bad)
    with pytest.raises(ValueError, match="JSON"):
        record_line(belief_record(bad))


def test_the_template_path_writes_what_json_dumps_writes() -> None:
    # names with '%' and quotes, info values of every templated type, flags, fewer pairs than usual, ties
    for b in (
        GoalBelief(("G%d", 'H"%s'), (0.5, 0.5), (("a%", 0.25),), 3, (), None, frozenset({"finished", "x%"}),
                   (), {"n": 7, "s": "r%s", "none": None, "f": 1e-300, "g": -0.0}),
        GoalBelief(("A", "B", "C"), (0.1, 0.7, 0.2), (("a", 0.5), ("b", 0.5)), 1, (("c", 1.0),), info={}),
        GoalBelief(("A",), (1.0,), (), 10**20, (), info={"big": 10**40}),
    ):
        for _ in range(2):  # the template is built, then reused
            assert belief_line(b) == record_line(belief_record(b))
            assert belief_line(b, explanations=False) == record_line({**belief_record(b), "explanations": []})
    assert belief_line(GoalBelief(("A",), (1.0,), info={"b": True})) == record_line(belief_record(GoalBelief(("A",), (1.0,), info={"b": True})))
    with pytest.raises(ValueError, match="JSON"):
        belief_line(GoalBelief(("A", "B"), (0.5, 0.5), info={"x": math.inf}))


# -- a block's lines from the compiled step's columns (events.block_lines over a BeliefBlock) --------------------
def _escaping_library() -> object:
    from parc.plan.library import PlanLibrary, Rule

    a, b, c = 'Hold("mug")', "back\\slash 50%", "thé\tnoir"
    return PlanLibrary(
        (a, b, c),
        ('Goal "X"', "Y%s"),
        ('Goal "X"', "Y%s"),
        (Rule('Goal "X"', (a, b), ((0, 1),)), Rule("Y%s", (a, c), ((0, 1),))),
    )


def _reference(symbols: list[str], beliefs: list[GoalBelief], **extra: object) -> str:
    out = []
    for s, b in zip(symbols, beliefs, strict=True):
        out.append(record_line(observation_record(s, **extra)))
        d = belief_record(b, **extra)
        d["explanations"] = []
        out.append(record_line(d))
    return "".join(out)


@pytest.mark.parametrize("lib_name", ["teadomain", "kitchen-coco", "escaping"])
@pytest.mark.parametrize("spec", ["exact", "auto"])
def test_block_lines_from_columns_equal_the_per_belief_lines(
    lib_name: str, spec: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    from parc.events import block_lines
    from parc.recognition import exact_kernel
    from parc.recognition.belief import BeliefBlock

    if not exact_kernel.enabled():
        pytest.skip(f"compiled exact step off: {exact_kernel.why_not()}")
    monkeypatch.setenv("PARC_KERNELS", "numba")
    lib = _escaping_library() if lib_name == "escaping" else load_library(lib_name)
    if lib_name == "escaping":  # no noise: an observation no state emits is 'unexplained'; unknown symbols too
        t = lib.terminals  # type: ignore[attr-defined]
        stream = [t[0], t[0], t[1], t[2], t[0], "Not\"known", t[0], t[2], t[2], t[0], t[1]] * 30
    else:
        stream = []
        for k, sc in enumerate(sample_scenarios(lib, 12, seed=5)):
            stream += list(sc.observed)
            if k in (3, 7):
                stream.append("NotAnAction")
    blocks_seen, written = 0, []
    for block in (1, 7, 256):
        rec = create_recognizer(lib, spec, top_k=3, explain=False)  # type: ignore[arg-type]
        ref_rec = create_recognizer(lib, spec, top_k=3, explain=False)  # type: ignore[arg-type]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for i in range(0, len(stream), block):
                part = stream[i : i + block]
                extra = {"scenario": i, "true_goal": lib.goals[0]} if i % 2 else {}
                beliefs = rec.observe_block(part)  # type: ignore[attr-defined]
                blocks_seen += isinstance(beliefs, BeliefBlock)
                got = block_lines(part, beliefs, explanations=False, **extra)
                ref = ref_rec.observe_many(part)  # type: ignore[attr-defined]
                assert got == _reference(part, ref, **extra)
                written.append(got)
                assert list(beliefs) == ref  # the beliefs built from the columns are the per-belief ones
    assert blocks_seen > 0  # the column writer ran
    if lib_name == "escaping":
        text = "".join(written)
        assert '"unexplained"' in text and '"unknown_symbol"' in text and '"Goal \\"X\\""' in text


def test_block_lines_of_unusual_records_take_the_per_belief_path(monkeypatch: pytest.MonkeyPatch) -> None:
    from parc.events import block_lines
    from parc.recognition import exact_kernel
    from parc.recognition.belief import BeliefBlock

    if not exact_kernel.enabled():
        pytest.skip(f"compiled exact step off: {exact_kernel.why_not()}")
    monkeypatch.setenv("PARC_KERNELS", "numba")
    lib = load_library("teadomain")
    stream = list(sample_scenarios(lib, 3, seed=2)[0].observed)
    rec = create_recognizer(lib, "exact", explain=False)
    beliefs = rec.observe_block(stream)  # type: ignore[attr-defined]
    assert isinstance(beliefs, BeliefBlock)
    for extra in ({"flags": 1}, {"scenario": [1, 2]}, {"w": 1.5}, {"true_goal": None}):
        assert block_lines(stream, beliefs, explanations=False, **extra) == _reference(stream, list(beliefs), **extra)
    with pytest.raises(ValueError):  # a non-finite extra is refused, as by every writer
        block_lines(stream, beliefs, explanations=False, w=math.inf)


def test_float_text_is_reprs_text_on_doubles_of_every_kind(monkeypatch: pytest.MonkeyPatch) -> None:
    import numpy as np

    from parc.recognition import float_text

    rng = np.random.default_rng(11)
    bits = rng.integers(0, 2**63, size=200_000, dtype=np.uint64) | (
        rng.integers(0, 2, size=200_000, dtype=np.uint64) << np.uint64(63)
    )
    e = np.arange(-1074, 1024)
    x = np.concatenate(
        [
            bits.view(np.float64),
            rng.random(100_000) ** rng.integers(1, 60, 100_000),  # posteriors
            -np.log(rng.random(50_000)) * 1e5,  # log evidences
            np.arange(0.0, 50_000.0),
            np.arange(1, 20_000) / 1000.0,
            np.ldexp(1.0 + rng.integers(0, 2**52, (e.size, 10)) / 2.0**52, e[:, None]).ravel(),
            np.nextafter(10.0 ** np.arange(-300, 300), np.inf),
            np.nextafter(10.0 ** np.arange(-300, 300), -np.inf),
            np.array([0.0, -0.0, 5e-324, 1e16, 9999999999999998.0, 1e-4, 1e-5, 0.1, 1.7976931348623157e308]),
        ]
    )
    x = x[np.isfinite(x)]
    expected = list(map(repr, x.tolist()))
    assert float_text.reprs(x) == expected  # compiled where numba is installed
    monkeypatch.setenv("PARC_KERNELS", "numpy")
    assert not float_text.compiled()
    assert float_text.reprs(x[:1000]) == expected[:1000]
    assert float_text.reprs(np.zeros(0)) == []
