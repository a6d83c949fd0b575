"""One benchmark trial: a sampled scenario fed to one recognizer, scored after every observation.

A :class:`TrialTask` is a picklable batch of trials of one (library, recognizer, noise) setting; it is
what the executor ships to a worker (:func:`run_task`). Every trial carries its own seed, derived from
the experiment seed and the trial's identity (:func:`trial_seed`), never from the worker, so results do
not depend on the executor, the number of workers or the order in which tasks finish.

Batches are fixed runs of :data:`BATCH` consecutive scenarios (never sized by the number of workers). The
trials of one batch share one particle filter: built once per batch, re-seeded for each trial (its random
stream restarts from the trial's seed exactly as a new filter's would) and reset, so that its compiled
state tables, which the filter fills lazily, serve the whole batch instead of being rebuilt for every
trial (13-18x faster on the experiment-2 libraries with the paper's noise). The tables it has filled
change which particle a random draw picks, not the law of the draws: a trial's numbers are a pure
function of its seed and of the trials before it in its batch, whatever the executor.

Scoring after observation ``k`` (``k = 0`` is the prior, before any observation):

- ``rank``, ``top1``, ``p_true``: the true goal's expected rank, top-1 credit and probability
  (:mod:`parc.scoring.metrics`, ties split fairly);
- ``next1``, ``next3``: whether the next *true* action (the first action the person performs after the
  step that produced observation ``k`` — it may itself go unobserved) is the recognizer's most probable,
  or among its 3 most probable, next actions; NaN when the plan is over;
- ``completion``: the share of the scenario's true actions performed up to observation ``k``.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from parc.bench.specs import RecognizerSpec
from parc.plan.library import PlanLibrary
from parc.recognition.base import GoalRecognizer
from parc.recognition.belief import FLAG_REBUILT, GoalBelief
from parc.scoring.cache import CACHE
from parc.scoring.trace import observe_trace, score_steps
from parc.synth.scenarios import Scenario

__all__ = [
    "BATCH",
    "TrialResult",
    "TrialTask",
    "align_scenario",
    "run_task",
    "score_beliefs",
    "trial_seed",
]


BATCH = 20  # consecutive scenarios per task (see the module docstring)


def _crc(text: str) -> int:
    return zlib.crc32(text.encode("utf-8"))


def trial_seed(seed: int, *parts: str | int) -> int:
    """A 63-bit seed for one trial, a pure function of the experiment seed and the trial's identity."""
    key = tuple(p if isinstance(p, int) else _crc(p) for p in parts)
    ss = np.random.SeedSequence(entropy=seed, spawn_key=key)
    return int(ss.generate_state(2, dtype=np.uint32).astype(np.uint64) @ np.array([1 << 31, 1], dtype=np.uint64))


@dataclass(frozen=True)
class TrialResult:
    """The scores of one trial after each observation (lists of length ``n_observations + 1``)."""

    index: int
    library: str
    recognizer: str
    noise: str
    scenario: int
    goal: str
    n_actions: int
    rank: tuple[float, ...]
    top1: tuple[float, ...]
    p_true: tuple[float, ...]
    next1: tuple[float, ...]
    next3: tuple[float, ...]
    completion: tuple[float, ...]
    rebuilt: int = 0
    elapsed_ns: int = 0
    posteriors: tuple[tuple[float, ...], ...] | None = None
    goals: tuple[str, ...] = field(default=())

    @property
    def n_observations(self) -> int:
        return len(self.rank) - 1

    @property
    def final_top1(self) -> float:
        return self.top1[-1]

    def ever_first_by(self, k: int) -> float:
        """1 if the true goal was ranked first (strictly, or credit of a tie) after some observation 1..k.

        With ties the best credit seen counts (a shared first place counts ``1/t``).
        """
        upto = self.top1[1 : k + 1] if k >= 1 else ()
        return max(upto, default=0.0)


@dataclass(frozen=True)
class TrialTask:
    """A batch of trials of one setting: ``trials`` holds (index, scenario, seed) triples."""

    library: PlanLibrary
    library_label: str
    spec: RecognizerSpec
    noise: str
    trials: tuple[tuple[int, Scenario, int], ...]
    record_posteriors: bool = False


def align_scenario(scenario: Scenario) -> tuple[list[float], list[str | None]]:
    """For observation ``k = 0..n``: the completion share and the next true action (None at the end)."""
    steps = scenario.steps
    total = max(1, len(scenario.actions))
    done = 0
    positions = [-1]
    completion = [0.0]
    for j, st in enumerate(steps):
        if st.action is not None:
            done += 1
        if st.observed is not None:
            positions.append(j)
            completion.append(done / total)
    nxt: list[str | None] = []
    for pos in positions:
        action = next((s.action for s in steps[pos + 1 :] if s.action is not None), None)
        nxt.append(action)
    return completion, nxt


def score_beliefs(
    beliefs: Sequence[GoalBelief], scenario: Scenario
) -> tuple[list[float], list[float], list[float], list[float], list[float], list[float]]:
    """(rank, top1, p_true, next1, next3, completion) for the beliefs after observations 0..n
    (:func:`parc.scoring.trace.score_steps` against the next true actions)."""
    completion, nxt = align_scenario(scenario)
    if len(beliefs) != len(completion):
        msg = f"score_beliefs: expected {len(completion)} beliefs (prior + one per observation), found {len(beliefs)}"
        raise ValueError(msg)
    s = score_steps(beliefs, scenario.goal, nxt, predicted="actions")
    return list(s.rank), list(s.top1), list(s.p_true), list(s.next1), list(s.next3), completion


def clear_cache() -> None:
    """Forget the recognizers kept for reuse in this process (:data:`parc.scoring.cache.CACHE`)."""
    CACHE.clear()


def _batch_recognizer(task: TrialTask) -> Callable[[int], GoalRecognizer]:
    """``prepare(seed)`` → the recognizer for a trial of ``task``, reset and seeded with ``seed``."""
    spec, library = task.spec, task.library
    if spec.kind != "pf":
        return lambda seed: CACHE.get(
            (library, spec), lambda: spec.create(library, seed), deterministic=spec.deterministic, seed=seed
        )
    stream = np.random.default_rng(0)  # the filter draws from this object; its state is set per trial
    rec = spec.create(library, stream)

    def prepare(seed: int) -> GoalRecognizer:
        stream.bit_generator.state = np.random.default_rng(seed).bit_generator.state
        rec.reset()
        return rec

    return prepare


def run_task(task: TrialTask) -> list[TrialResult]:
    """Run every trial of ``task`` (in a worker or in-process)."""
    out = []
    prepare = _batch_recognizer(task)
    for index, scenario, seed in task.trials:
        beliefs, elapsed = observe_trace(prepare(seed), scenario.observed)
        rank, top1, p_true, next1, next3, completion = score_beliefs(beliefs, scenario)
        rebuilt = sum(1 for b in beliefs if FLAG_REBUILT in b.flags)
        post = tuple(tuple(float(p) for p in b.probabilities) for b in beliefs) if task.record_posteriors else None
        out.append(
            TrialResult(
                index=index,
                library=task.library_label,
                recognizer=task.spec.label,
                noise=task.noise,
                scenario=scenario.index,
                goal=scenario.goal,
                n_actions=len(scenario.actions),
                rank=tuple(rank),
                top1=tuple(top1),
                p_true=tuple(p_true),
                next1=tuple(next1),
                next3=tuple(next3),
                completion=tuple(completion),
                rebuilt=rebuilt,
                elapsed_ns=elapsed,
                posteriors=post,
                goals=tuple(beliefs[0].goals) if task.record_posteriors else (),
            )
        )
    return out
