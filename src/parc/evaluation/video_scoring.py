"""Scoring observed holds against labelled holds: the metrics of ``parc eval --videos`` (pure functions).

A :class:`Segment` is an interval in seconds with a label and the *keys* under which it matches: a true hold
``cup`` that the pipeline's mapping turns into ``Hold(mug)`` has the keys ``{cup, Hold(mug)}``; an observed
``Hold(cup)`` has ``{Hold(cup), cup}``. Two segments are *the same object* when their keys meet, so a label
matches an observation both by object name and by library symbol (:func:`true_segment`,
:func:`observed_segment`).

- :func:`f1_counts` — event-level true/false positives and misses at IoU ≥ τ, exactly as the segmental F1@τ of
  the action-segmentation literature (Lea et al. 2017, the ``f_score`` of their code): predicted segments in
  order, each compared with every true segment of the same object; the best IoU is a true positive when it is
  at least τ and that true segment is not matched yet, otherwise the prediction is a false positive; true
  segments left unmatched are misses;
- :func:`edit_score` — ``100 · (1 − Levenshtein(true, observed) / max(len))`` of the two label sequences (100
  when both are empty), :func:`parc.scoring.metrics.edit_distance`;
- :func:`score_video` — every figure of one video; :func:`total` sums counts and pools the delays over videos.

Onset and offset delays, the object accuracy and the confusion use the *object-blind* matching at IoU ≥
:data:`MATCH_IOU` (the same rule with every segment the same object), so that a hold found with the wrong
object still counts for timing and appears in the confusion.

>>> t = [Segment(0.0, 2.0, "cup", frozenset({"cup"}))]
>>> p = [Segment(0.5, 2.5, "Hold(cup)", frozenset({"cup", "Hold(cup)"}))]
>>> round(iou(t[0], p[0]), 3), f1_counts(t, p, 0.5)
(0.6, (1, 0, 0))
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from parc.plan.library import parse_action
from parc.recognition.belief import GoalBelief
from parc.scoring.metrics import edit_distance, top1_credit

__all__ = [
    "MATCH_IOU",
    "THRESHOLDS",
    "Segment",
    "VideoScore",
    "edit_score",
    "f1",
    "f1_counts",
    "iou",
    "match",
    "observed_segment",
    "score_video",
    "total",
    "true_segment",
]

#: The IoU thresholds of F1@{10,25,50}.
THRESHOLDS = (0.1, 0.25, 0.5)
#: IoU at which an observed hold is paired with a true one for delays, object accuracy and confusion.
MATCH_IOU = 0.1
MISSED = "(missed)"
NONE = "(none)"


@dataclass(frozen=True)
class Segment:
    """``[start_s, end_s)`` with the label the report shows and the keys it matches under."""

    start_s: float
    end_s: float
    label: str
    keys: frozenset[str] = frozenset()


def _object_of(symbol: str) -> str | None:
    sig = parse_action(symbol)
    return sig.args[0] if len(sig.args) == 1 else None


def true_segment(
    start_s: float, end_s: float, obj: str | None, symbol: str | None, aliases: Mapping[str, str] | None = None
) -> Segment:
    """A labelled hold: its keys are the object, the symbol, the object's symbol under ``aliases`` (the
    pipeline's class → action mapping) and the symbol's object argument."""
    keys = {k for k in (obj, symbol) if k}
    if obj and aliases and obj in aliases:
        keys.add(aliases[obj])
    if symbol:
        o = _object_of(symbol)
        if o:
            keys.add(o)
    return Segment(start_s, end_s, obj or symbol or "", frozenset(keys))


def observed_segment(start_s: float, end_s: float, symbol: str) -> Segment:
    """An observed activity: matches under its symbol and its object argument (``Hold(cup)`` → ``cup``)."""
    o = _object_of(symbol)
    return Segment(start_s, end_s, symbol, frozenset({symbol} | ({o} if o else set())))


def iou(a: Segment, b: Segment) -> float:
    """Intersection over union of two intervals (0 when they do not overlap)."""
    inter = min(a.end_s, b.end_s) - max(a.start_s, b.start_s)
    if inter <= 0:
        return 0.0
    union = (a.end_s - a.start_s) + (b.end_s - b.start_s) - inter
    return inter / union if union > 0 else 0.0


def same_object(a: Segment, b: Segment) -> bool:
    return bool(a.keys & b.keys)


def any_object(a: Segment, b: Segment) -> bool:
    return True


def match(
    truth: Sequence[Segment], observed: Sequence[Segment], tau: float, same: Callable[[Segment, Segment], bool]
) -> tuple[list[tuple[int, int]], list[int], list[int]]:
    """Lea et al.'s greedy matching: (true index, observed index) pairs, unmatched observed, unmatched true."""
    hit = [False] * len(truth)
    pairs: list[tuple[int, int]] = []
    false_pos: list[int] = []
    for j, p in enumerate(observed):
        cands = [(iou(t, p), i) for i, t in enumerate(truth) if same(t, p)]
        if cands:
            best, i = max(cands, key=lambda c: (c[0], -c[1]))  # the best IoU, the first true segment on a tie
            if best >= tau and not hit[i]:
                hit[i] = True
                pairs.append((i, j))
                continue
        false_pos.append(j)
    return pairs, false_pos, [i for i, h in enumerate(hit) if not h]


def f1_counts(truth: Sequence[Segment], observed: Sequence[Segment], tau: float) -> tuple[int, int, int]:
    """(true positives, false positives, misses) of the observed holds at IoU ≥ ``tau``, same object."""
    pairs, fp, fn = match(truth, observed, tau, same_object)
    return len(pairs), len(fp), len(fn)


def f1(tp: int, fp: int, fn: int) -> tuple[float, float, float]:
    """(precision, recall, F1 = 2·tp / (2·tp + fp + fn)); NaN where a denominator is 0 (precision without
    observations, recall without true holds, F1 with neither)."""
    p = tp / (tp + fp) if tp + fp else math.nan
    r = tp / (tp + fn) if tp + fn else math.nan
    d = 2 * tp + fp + fn
    return p, r, 2 * tp / d if d else math.nan


def edit_score(truth: Sequence[str], observed: Sequence[str]) -> float:
    """Segmental edit score in [0, 100]: 100 · (1 − Levenshtein / the longer length); 100 when both are empty."""
    n = max(len(truth), len(observed))
    return 100.0 if n == 0 else 100.0 * (1.0 - edit_distance(list(truth), list(observed)) / n)


def _median(xs: Sequence[float]) -> float:
    return float(statistics.median(xs)) if xs else math.nan


@dataclass
class VideoScore:
    """Every figure of one video (or of all, :func:`total`). Counts by threshold are ``(tp, fp, fn)``."""

    name: str
    duration_s: float
    n_true: int
    n_observed: int
    counts: dict[float, tuple[int, int, int]]
    counts_any: dict[float, tuple[int, int, int]]
    edit: float
    onset_s: list[float] = field(default_factory=list)
    offset_s: list[float] = field(default_factory=list)
    confusion: list[tuple[str, str]] = field(default_factory=list)
    right_object: int = 0
    hold_free: bool = False
    hold_free_s: float = 0.0
    false_holds: int = 0
    goal: str | None = None
    goal_top1: float | None = None
    recognized_goal: str | None = None
    videos: int = 1

    @property
    def false_holds_per_min(self) -> float:
        """Observed holds per minute on hold-free videos (NaN when this is not a hold-free video)."""
        return 60.0 * self.false_holds / self.hold_free_s if self.hold_free and self.hold_free_s > 0 else math.nan

    @property
    def object_accuracy(self) -> float:
        """Of the observed holds paired with a true hold (object-blind, IoU ≥ 0.1), the share with the right object."""
        found = sum(1 for t, o in self.confusion if t != NONE and o != MISSED)
        return self.right_object / found if found else math.nan

    def prf(self, tau: float, *, any_object: bool = False) -> tuple[float, float, float]:
        return f1(*(self.counts_any if any_object else self.counts)[tau])

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "video": self.name,
            "videos": self.videos,
            "duration_s": round(self.duration_s, 3),
            "true_holds": self.n_true,
            "observed_holds": self.n_observed,
        }
        for tau in THRESHOLDS:
            tag = f"{round(100 * tau)}"
            for kind, counts in (("", self.counts), ("any_", self.counts_any)):
                tp, fp, fn = counts[tau]
                p, r, f = f1(tp, fp, fn)
                out[f"{kind}tp@{tag}"], out[f"{kind}fp@{tag}"], out[f"{kind}fn@{tag}"] = tp, fp, fn
                out[f"{kind}precision@{tag}"], out[f"{kind}recall@{tag}"], out[f"{kind}f1@{tag}"] = (
                    _num(p),
                    _num(r),
                    _num(f),
                )
        out.update(
            {
                "edit": _num(self.edit),
                "object_accuracy": _num(self.object_accuracy),
                "onset_delay_s": _num(_median(self.onset_s)),
                "offset_delay_s": _num(_median(self.offset_s)),
                "hold_free": self.hold_free,
                "hold_free_s": round(self.hold_free_s, 3),
                "false_holds": self.false_holds,
                "false_holds_per_min": _num(self.false_holds_per_min),
                "goal": self.goal,
                "recognized_goal": self.recognized_goal,
                "goal_top1": _num(self.goal_top1) if self.goal_top1 is not None else None,
                "onsets_s": [round(x, 3) for x in self.onset_s],
                "offsets_s": [round(x, 3) for x in self.offset_s],
                "confusion": [list(c) for c in self.confusion],
            }
        )
        return out


def _num(x: float | None) -> float | None:
    return None if x is None or math.isnan(x) else round(float(x), 4)


def score_video(
    name: str,
    truth: Sequence[Segment],
    observed: Sequence[Segment],
    duration_s: float,
    *,
    goal: str | None = None,
    belief: GoalBelief | None = None,
) -> VideoScore:
    """Every figure of one video: ``truth`` and ``observed`` in seconds from the first frame; ``belief`` is the
    final goal belief (scored against ``goal`` when both are given)."""
    truth = sorted(truth, key=lambda s: (s.start_s, s.end_s))
    observed = sorted(observed, key=lambda s: (s.start_s, s.end_s))
    counts = {tau: f1_counts(truth, observed, tau) for tau in THRESHOLDS}
    counts_any = {}
    for tau in THRESHOLDS:
        pr, fp, fn = match(truth, observed, tau, any_object)
        counts_any[tau] = (len(pr), len(fp), len(fn))
    pairs, fp_idx, fn_idx = match(truth, observed, MATCH_IOU, any_object)
    onset = [observed[j].start_s - truth[i].start_s for i, j in pairs]
    offset = [observed[j].end_s - truth[i].end_s for i, j in pairs]
    confusion = [(truth[i].label, observed[j].label) for i, j in pairs]
    confusion += [(truth[i].label, MISSED) for i in fn_idx] + [(NONE, observed[j].label) for j in fp_idx]
    right = sum(1 for i, j in pairs if same_object(truth[i], observed[j]))

    # the edit score compares labels: an observation that is the same object as a true hold takes its label
    def token(p: Segment) -> str:
        return next((t.label for t in truth if same_object(t, p)), p.label)

    edit = edit_score([t.label for t in truth], [token(p) for p in observed])
    top1 = None
    if goal is not None and belief is not None:
        top1 = top1_credit(belief, goal) if goal in belief.goals else 0.0
    return VideoScore(
        name=name,
        duration_s=duration_s,
        n_true=len(truth),
        n_observed=len(observed),
        counts=counts,
        counts_any=counts_any,
        edit=edit,
        onset_s=onset,
        offset_s=offset,
        confusion=confusion,
        right_object=right,
        hold_free=not truth,
        hold_free_s=duration_s if not truth else 0.0,
        false_holds=len(observed) if not truth else 0,
        goal=goal,
        goal_top1=top1,
        recognized_goal=belief.top_goal if belief is not None else None,
    )


def total(scores: Sequence[VideoScore]) -> VideoScore:
    """All videos together: counts summed (micro-averaged F1, as the literature accumulates over videos), the
    edit score averaged over videos, delays and confusion pooled, false holds per minute over the hold-free
    videos' total duration, goal top-1 averaged over the videos with a goal label."""

    def add(get: Callable[[VideoScore], dict[float, tuple[int, int, int]]]) -> dict[float, tuple[int, int, int]]:
        return {
            tau: (
                sum(get(s)[tau][0] for s in scores),
                sum(get(s)[tau][1] for s in scores),
                sum(get(s)[tau][2] for s in scores),
            )
            for tau in THRESHOLDS
        }

    free = [s for s in scores if s.hold_free]
    goals = [s.goal_top1 for s in scores if s.goal_top1 is not None]
    return VideoScore(
        name="total",
        duration_s=sum(s.duration_s for s in scores),
        n_true=sum(s.n_true for s in scores),
        n_observed=sum(s.n_observed for s in scores),
        counts=add(lambda s: s.counts),
        counts_any=add(lambda s: s.counts_any),
        edit=sum(s.edit for s in scores) / len(scores) if scores else math.nan,
        onset_s=[x for s in scores for x in s.onset_s],
        offset_s=[x for s in scores for x in s.offset_s],
        confusion=[c for s in scores for c in s.confusion],
        right_object=sum(s.right_object for s in scores),
        hold_free=bool(free),
        hold_free_s=sum(s.hold_free_s for s in free),
        false_holds=sum(s.false_holds for s in free),
        goal_top1=sum(goals) / len(goals) if goals else None,
        videos=len(scores),
    )
