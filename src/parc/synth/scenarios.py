"""Scenario sampler: executions of a plan library with their noisy observation traces and ground truth.

A scenario follows **exactly** the law of :meth:`parc.plan.execution.ExecutionModel.outcomes` (the
model the recognizers invert), one draw at a time:

1. draw the goal from the library's goal priors;
2. repeat until the plan is finished and nothing is pending:

   - the next true action ``a`` is the pending one if there is one, else it is drawn from
     :meth:`ExecutionModel.next_steps` (execution model: authors' process or uniform, decision model for
     the OR choices of nodes started by the step — paper eq. 3, delayed commitment);
   - the noise of ``a`` (library noise model, per-action overrides included) is drawn:
     ``correct`` → ``a`` is observed; ``mislabeled`` → a symbol from ``a``'s confusion distribution is
     observed; ``missing`` → nothing is observed and the next action follows; ``extraneous`` → a symbol
     of the extraneous distribution is observed and ``a`` stays pending (it is observed, again with
     noise drawn afresh, at the next step).

Every step is recorded as a :class:`ScenarioStep`. An ``extraneous`` step has ``action=None`` (the
pending action appears in a later step), a ``missing`` step has ``observed=None``. Hence
``scenario.actions == tuple(s.action for s in scenario.steps if s.action is not None)`` and
``scenario.observed == tuple(s.observed for s in scenario.steps if s.observed is not None)``.

The sampler stops at the end of the plan: the after-end emissions and ``sequential_goals`` of
:class:`ExecutionModel` (which describe what a recognizer may see *after* a plan) are not sampled.

>>> from parc.plan.library import PlanLibrary, Rule
>>> lib = PlanLibrary(("a", "b"), ("G",), ("G",), (Rule("G", ("a", "b"), ((0, 1),)),), name="toy")
>>> s = sample_scenarios(lib, 1, seed=0)[0]
>>> s.goal, s.actions, s.observed
('G', ('a', 'b'), ('a', 'b'))
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, cast

import numpy as np

from parc.errors import PlanLibraryError, SinkError, SourceError, TraceError
from parc.jsonlines import json_lines
from parc.plan.execution import ExecState, ExecutionModel
from parc.plan.library import PlanLibrary
from parc.safeyaml import read_text

__all__ = [
    "NOISE_KINDS",
    "Scenario",
    "ScenarioStep",
    "load_scenarios",
    "loads_scenarios",
    "sample_scenario",
    "sample_scenarios",
    "save_scenarios",
    "scenario_from_dict",
    "scenario_to_dict",
]

NoiseKind = Literal["correct", "mislabeled", "missing", "extraneous"]
NOISE_KINDS: tuple[NoiseKind, ...] = ("correct", "mislabeled", "missing", "extraneous")


@dataclass(frozen=True, slots=True)
class ScenarioStep:
    """One step of a scenario: the true action (None for an extraneous emission), the noise applied,
    and the observed symbol (None when the action was missed)."""

    action: str | None
    noise: NoiseKind
    observed: str | None


@dataclass(frozen=True, slots=True)
class Scenario:
    """A sampled execution with its observation trace and ground truth.

    ``seed`` is the seed given to :func:`sample_scenarios` (None when an explicit generator was used)
    and ``index`` the scenario's position in that batch: ``sample_scenarios(lib, index + 1, seed=seed)[index]``
    reproduces it.
    """

    library: str
    goal: str
    actions: tuple[str, ...]
    observed: tuple[str, ...]
    steps: tuple[ScenarioStep, ...]
    seed: int | None = None
    index: int = 0

    @property
    def noise_counts(self) -> dict[str, int]:
        """How many steps got each kind of noise."""
        out: dict[str, int] = dict.fromkeys(NOISE_KINDS, 0)
        for s in self.steps:
            out[s.noise] += 1
        return out


def _as_rng(rng: int | np.random.Generator | None) -> np.random.Generator:
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


class _Noise:
    """The library's noise model as arrays for sampling (same distributions as ExecutionModel uses)."""

    def __init__(self, library: PlanLibrary) -> None:
        nm, terms = library.noise, library.terminals
        index = {t: i for i, t in enumerate(terms)}
        self.rates: list[np.ndarray] = []
        self.confusion: list[tuple[np.ndarray, np.ndarray]] = []
        for a in terms:
            s = nm.spec(a)
            conf = nm.confusion_for(a, terms)
            # with no symbol to confuse ``a`` with (a one-action library), mislabeling cannot happen: the
            # other kinds keep their relative rates (ExecutionModel.outcomes, renormalised)
            r = np.array([s.correct, s.mislabeled if conf else 0.0, s.missing, s.extraneous], dtype=float)
            self.rates.append(r / r.sum())
            self.confusion.append(
                (np.array([index[b] for b in conf], dtype=int), np.array(list(conf.values()), dtype=float))
            )
        ext = nm.extraneous_for(terms)
        self.extraneous = (np.array([index[b] for b in ext], dtype=int), np.array(list(ext.values()), dtype=float))


def _pick(rng: np.random.Generator, probs: np.ndarray | Sequence[float]) -> int:
    """Index drawn from a (possibly slightly unnormalised) probability vector."""
    p = np.asarray(probs, dtype=float)
    c = np.cumsum(p)
    return int(min(np.searchsorted(c, rng.random() * c[-1], side="right"), len(p) - 1))


def sample_scenario(
    library: PlanLibrary,
    rng: int | np.random.Generator | None = None,
    *,
    execution: ExecutionModel | None = None,
    max_steps: int = 10_000,
    _noise: _Noise | None = None,
    _seed: int | None = None,
    _index: int = 0,
) -> Scenario:
    """Sample one scenario (goal, true actions, noisy observations) from ``library``.

    ``execution`` chooses the execution model (default ``ExecutionModel(library)``, the authors'
    process); it must be built on ``library``. ``max_steps`` bounds the number of steps (true actions and
    extraneous emissions) of one scenario: a recursive library whose way out is rarely taken raises
    :class:`~parc.errors.PlanLibraryError` saying so, instead of running on.
    """
    gen = _as_rng(rng)
    em = execution if execution is not None else ExecutionModel(library)
    if em.library is not library and em.library != library:
        msg = "sample_scenario: the execution model was built for another library"
        raise ValueError(msg)
    noise = _noise if _noise is not None else _Noise(library)
    terms = library.terminals
    assert library.goal_priors is not None
    goal = _pick(gen, library.goal_priors)
    state: ExecState = em.initial_state(goal)
    steps: list[ScenarioStep] = []
    actions: list[str] = []
    observed: list[str] = []
    while not em.is_finished(state):
        if len(steps) >= max_steps:
            msg = (
                f"sample_scenario: plan library {library.name or '(unnamed)'!r}, goal {library.goals[goal]!r}: "
                f"the plan reached max_steps={max_steps} steps without finishing (a recursion whose way out is "
                "rarely taken?): raise max_steps, or give the recursion's exit a larger probability"
            )
            raise PlanLibraryError(msg)
        g, node, pending = state
        if pending >= 0:
            a, nxt = pending, (g, node, -1)
        else:
            options = em.next_steps(state)
            if not options:
                if em.is_truncated(state):  # a plan tree deeper than the execution model's max_depth
                    msg = (
                        f"sample_scenario: plan library {library.name or '(unnamed)'!r}, goal {library.goals[goal]!r}: "
                        f"the plan tree grew deeper than max_depth={em.max_depth} levels (a recursion repeated "
                        "that often): build the ExecutionModel with a larger max_depth"
                    )
                    raise PlanLibraryError(msg)
                break  # a started goal with nothing left to do cannot happen in a valid library
            step = options[_pick(gen, [o.probability for o in options])]
            a, nxt = step.action, (g, step.node, -1)
            actions.append(terms[a])
        kind = NOISE_KINDS[_pick(gen, noise.rates[a])]
        if kind == "correct":
            steps.append(ScenarioStep(terms[a], kind, terms[a]))
            observed.append(terms[a])
            state = nxt
        elif kind == "mislabeled":
            idx, p = noise.confusion[a]
            b = terms[int(idx[_pick(gen, p)])]
            steps.append(ScenarioStep(terms[a], kind, b))
            observed.append(b)
            state = nxt
        elif kind == "missing":
            steps.append(ScenarioStep(terms[a], kind, None))
            state = nxt
        else:  # extraneous: emit a spurious symbol, the true action stays pending
            idx, p = noise.extraneous
            b = terms[int(idx[_pick(gen, p)])]
            steps.append(ScenarioStep(None, kind, b))
            observed.append(b)
            state = (nxt[0], nxt[1], a)
    return Scenario(
        library=library.name,
        goal=library.goals[goal],
        actions=tuple(actions),
        observed=tuple(observed),
        steps=tuple(steps),
        seed=_seed,
        index=_index,
    )


def sample_scenarios(
    library: PlanLibrary,
    n: int,
    *,
    seed: int | np.random.Generator | None,
    execution: ExecutionModel | None = None,
) -> list[Scenario]:
    """Sample ``n`` independent scenarios.

    With an integer seed, scenario ``i`` uses its own stream ``SeedSequence(seed).spawn(n)[i]``, so a
    batch's first scenarios do not depend on ``n``. With a generator, it is used sequentially.
    """
    if n < 0:
        msg = f"sample_scenarios: expected n >= 0, found {n}"
        raise ValueError(msg)
    em = execution if execution is not None else ExecutionModel(library)
    noise = _Noise(library)
    if isinstance(seed, np.random.Generator):
        return [sample_scenario(library, seed, execution=em, _noise=noise, _index=i) for i in range(n)]
    children = np.random.SeedSequence(seed).spawn(n)
    s = None if seed is None else int(seed)
    return [
        sample_scenario(library, np.random.default_rng(children[i]), execution=em, _noise=noise, _seed=s, _index=i)
        for i in range(n)
    ]


# -- JSON lines -----------------------------------------------------------------------------------
def scenario_to_dict(s: Scenario) -> dict[str, Any]:
    """A JSON-ready dict (the JSON lines record)."""
    return {
        "library": s.library,
        "goal": s.goal,
        "actions": list(s.actions),
        "observed": list(s.observed),
        "steps": [{"action": st.action, "noise": st.noise, "observed": st.observed} for st in s.steps],
        "seed": s.seed,
        "index": s.index,
    }


def _field(d: dict[str, Any], key: str, where: str) -> Any:
    if key not in d:
        msg = f"{where}: missing field {key!r} (expected a scenario record with {key!r})"
        raise TraceError(msg)
    return d[key]


def _str_list(v: Any, where: str) -> tuple[str, ...]:
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        msg = f"{where}: expected a list of symbols (strings), found {v!r}"
        raise TraceError(msg)
    return tuple(v)


def scenario_from_dict(d: Any, where: str = "scenario") -> Scenario:
    """Inverse of :func:`scenario_to_dict`; :class:`TraceError` naming ``where`` on malformed input."""
    if not isinstance(d, dict):
        msg = f"{where}: expected a JSON object, found {type(d).__name__}"
        raise TraceError(msg)
    known = {"library", "goal", "actions", "observed", "steps", "seed", "index"}
    extra = sorted(set(d) - known)
    if extra:
        msg = f"{where}: unknown field(s) {', '.join(map(repr, extra))} (expected {', '.join(sorted(known))})"
        raise TraceError(msg)
    goal = _field(d, "goal", where)
    if not isinstance(goal, str):
        msg = f"{where}.goal: expected a string, found {goal!r}"
        raise TraceError(msg)
    raw_steps = _field(d, "steps", where)
    if not isinstance(raw_steps, list):
        msg = f"{where}.steps: expected a list, found {type(raw_steps).__name__}"
        raise TraceError(msg)
    steps = []
    for k, st in enumerate(raw_steps):
        w = f"{where}.steps[{k}]"
        if not isinstance(st, dict) or set(st) != {"action", "noise", "observed"}:
            msg = f"{w}: expected an object with action, noise and observed, found {st!r}"
            raise TraceError(msg)
        if st["noise"] not in NOISE_KINDS:
            msg = f"{w}.noise: expected one of {', '.join(NOISE_KINDS)}, found {st['noise']!r}"
            raise TraceError(msg)
        for key in ("action", "observed"):
            if st[key] is not None and not isinstance(st[key], str):
                msg = f"{w}.{key}: expected a symbol or null, found {st[key]!r}"
                raise TraceError(msg)
        steps.append(ScenarioStep(st["action"], cast(NoiseKind, st["noise"]), st["observed"]))
    seed = d.get("seed")
    index = d.get("index", 0)
    if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool)):
        msg = f"{where}.seed: expected an integer or null, found {seed!r}"
        raise TraceError(msg)
    if not isinstance(index, int) or isinstance(index, bool):
        msg = f"{where}.index: expected an integer, found {index!r}"
        raise TraceError(msg)
    library = d.get("library", "")
    if not isinstance(library, str):
        msg = f"{where}.library: expected a string, found {library!r}"
        raise TraceError(msg)
    return Scenario(
        library=library,
        goal=goal,
        actions=_str_list(_field(d, "actions", where), f"{where}.actions"),
        observed=_str_list(_field(d, "observed", where), f"{where}.observed"),
        steps=tuple(steps),
        seed=seed,
        index=index,
    )


def save_scenarios(path: str | Path, scenarios: Iterable[Scenario]) -> int:
    """Write scenarios as JSON lines (one object per line); returns how many were written."""
    p = Path(path)
    n = 0
    try:
        with p.open("w", encoding="utf-8") as f:
            for s in scenarios:
                f.write(json.dumps(scenario_to_dict(s), ensure_ascii=False, separators=(", ", ": ")) + "\n")
                n += 1
    except OSError as err:
        msg = f"{p}: cannot write scenarios ({err.strerror or err})"
        raise SinkError(msg) from err
    return n


def load_scenarios(path: str | Path) -> list[Scenario]:
    """Read scenarios written by :func:`save_scenarios`; errors name ``path:line``. Blank lines are skipped."""
    p = Path(path)
    text = read_text(p, error=SourceError, what="scenarios")
    return [sc for _, sc in loads_scenarios(text, str(p))]


def loads_scenarios(text: str, name: str) -> list[tuple[str, Scenario]]:
    """Scenarios from JSON-lines ``text`` (one :func:`scenario_to_dict` object per line, blank lines
    skipped), each with the ``name:line`` it was read from; errors (:class:`TraceError`) name that place."""
    lines = json_lines(text, name, error=TraceError, expected="one scenario object per line")
    return [(where, scenario_from_dict(d, where)) for where, d in lines]
