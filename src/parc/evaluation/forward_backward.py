"""The exact forward-backward on the execution model, in flat arrays (the E-step of :mod:`parc.evaluation.fit`).

:class:`FitStructure` enumerates the reachable states ``(goal, partial plan tree, pending action)`` of the
exact recognizer with every true step and the *paths* behind it (candidate shares and the OR rules drawn;
see docs/evaluation.md, "Method"); :class:`Params` are the probabilities EM moves; :func:`make_tables`
turns them into step probabilities and emission factors per symbol; :class:`Engine` runs the scaled
forward pass (silent closure, then emission — the exact recognizer's recursion) and the backward pass of
one trace and adds its posterior masses to :class:`Stats`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from parc.errors import StateSpaceTooLarge
from parc.evaluation.traces import LabelledTrace
from parc.plan.execution import DONE, NOT_STARTED, ExecState, ExecutionModel, Node
from parc.plan.library import PlanLibrary

__all__ = ["Engine", "FitStructure", "Likelihood", "Params", "Stats", "Tables", "encode", "make_tables"]

Likelihood = Literal["prefix", "complete"]
IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]
_Path = tuple[float, int, Node, tuple[int, ...]]


class FitStructure:
    """The reachable state space of a library with its steps and their rule paths, as flat arrays.

    The structure depends only on which probabilities are positive, so one structure serves every EM
    iteration (EM never makes a zero probability positive).
    """

    def __init__(self, library: PlanLibrary, *, max_states: int = 200_000) -> None:
        lib = library
        self.library = lib
        self.terminals = lib.terminals
        self.n_terminals = len(lib.terminals)
        self._tindex = {t: i for i, t in enumerate(lib.terminals)}
        self._rid = {id(r): k for k, r in enumerate(lib.rules)}
        self._rules_of = {
            nt: tuple(self._rid[id(r)] for r in lib.rules_for(nt) if (r.probability or 0.0) > 0)
            for nt in lib.nonterminals
        }
        self._children = [r.children for r in lib.rules]
        self._preds = [r.pred_masks for r in lib.rules]
        self._memo: dict[tuple[str, Node], tuple[_Path, ...]] = {}
        ext = [lib.noise.spec(a).extraneous > 0 for a in lib.terminals]
        index: dict[ExecState, int] = {}
        states: list[ExecState] = []

        def intern(s: ExecState) -> int:
            k = index.get(s)
            if k is None:
                if len(states) >= max_states:
                    name = f" {lib.name!r}" if lib.name else ""
                    msg = (
                        f"plan library{name}: more than {max_states} reachable execution states; exact EM needs "
                        "them all (raise max_states)"
                    )
                    raise StateSpaceTooLarge(msg)
                k = index[s] = len(states)
                states.append(s)
            return k

        assert lib.goal_priors is not None
        self.init_goal = np.array([g for g, p in enumerate(lib.goal_priors) if p > 0], dtype=np.int64)
        self.init_ids = np.array([intern((int(g), NOT_STARTED, -1)) for g in self.init_goal], dtype=np.int64)
        src: list[int] = []
        act: list[int] = []
        post: list[int] = []
        pend: list[int] = []
        real: list[bool] = []
        p_step: list[int] = []
        p_share: list[float] = []
        pr_path: list[int] = []
        pr_rule: list[int] = []
        i = 0
        while i < len(states):
            g, node, pending = states[i]
            if pending >= 0:
                src.append(i)
                act.append(pending)
                post.append(intern((g, node, -1)))
                pend.append(i)
                real.append(False)
            elif node != DONE:
                grouped: dict[tuple[int, Node], list[tuple[float, tuple[int, ...]]]] = {}
                for share, a, nn, rules in self._paths(lib.goals[g], node):
                    grouped.setdefault((a, nn), []).append((share, rules))
                for (a, nn), paths in grouped.items():
                    s = len(src)
                    src.append(i)
                    act.append(a)
                    post.append(intern((g, nn, -1)))
                    pend.append(intern((g, nn, a)) if ext[a] else -1)
                    real.append(True)
                    for share, rules in paths:
                        p_step.append(s)
                        p_share.append(share)
                        for r in rules:
                            pr_path.append(len(p_share) - 1)
                            pr_rule.append(r)
            i += 1
        self.states = states
        self.n_states = len(states)
        self.finished = np.array([s[1] == DONE and s[2] < 0 for s in states], dtype=bool)
        self.src = np.array(src, dtype=np.int64)
        self.act = np.array(act, dtype=np.int64)
        self.post = np.array(post, dtype=np.int64)
        self.pend = np.array(pend, dtype=np.int64)
        self.real = np.array(real, dtype=bool)
        self.n_steps = len(src)
        self.p_step = np.array(p_step, dtype=np.int64)
        self.p_logshare = np.log(np.array(p_share, dtype=np.float64))
        self.pr_path = np.array(pr_path, dtype=np.int64)
        self.pr_rule = np.array(pr_rule, dtype=np.int64)
        self.has_pend = np.flatnonzero(self.pend >= 0)
        self._memo.clear()

    # -- paths (the execution model's next-step expansion, keeping the rules drawn) ----------------
    def _paths(self, symbol: str, node: Node) -> tuple[_Path, ...]:
        key = (symbol, node)
        hit = self._memo.get(key)
        if hit is not None:
            return hit
        out: list[_Path] = []
        if symbol in self._tindex:
            out.append((1.0, self._tindex[symbol], DONE, ()))
        elif node == NOT_STARTED:
            for r in self._rules_of[symbol]:
                start: Node = (r, (NOT_STARTED,) * len(self._children[r]))
                out.extend((w, a, nn, (r, *rs)) for w, a, nn, rs in self._started(start))
        elif node != DONE:
            out.extend(self._started(node))
        res = tuple(out)
        self._memo[key] = res
        return res

    def _started(self, node: Node) -> list[_Path]:
        assert isinstance(node, tuple)
        r, kids = node
        cands = ExecutionModel.candidate_children(kids, self._preds[r])
        share = 1.0 / len(cands)  # the authors' execution model: one candidate child, uniformly
        out: list[_Path] = []
        for i in cands:
            for w, a, child, rs in self._paths(self._children[r][i], kids[i]):
                new = kids[:i] + (child,) + kids[i + 1 :]
                nn: Node = DONE if all(k == DONE for k in new) else (r, new)
                out.append((share * w, a, nn, rs))
        return out


@dataclass
class Params:
    """The parameters EM moves (arrays aligned with the library's rules, goals, terminals, noise groups)."""

    q: FloatArray  # per rule
    prior: FloatArray  # per goal
    rates: FloatArray  # per noise group: correct, mislabeled, missing, extraneous
    group: IntArray  # noise group of each terminal (0 = library-wide)
    confusion: FloatArray  # terminals x terminals
    extraneous: FloatArray  # per terminal

    @classmethod
    def of(cls, lib: PlanLibrary) -> Params:
        t = lib.terminals
        nm = lib.noise
        over = [a for a, _ in nm.overrides]
        group = np.array([1 + over.index(a) if a in over else 0 for a in t], dtype=np.int64)
        specs = [nm.default, *(s for _, s in nm.overrides)]
        rates = np.array([[s.correct, s.mislabeled, s.missing, s.extraneous] for s in specs], dtype=np.float64)
        conf = np.zeros((len(t), len(t)))
        for i, a in enumerate(t):
            for b, p in nm.confusion_for(a, t).items():
                conf[i, t.index(b)] = p
        ext = np.zeros(len(t))
        for b, p in nm.extraneous_for(t).items():
            ext[t.index(b)] = p
        assert lib.goal_priors is not None
        return cls(
            np.array([float(r.probability or 0.0) for r in lib.rules]),
            np.array(lib.goal_priors, dtype=np.float64),
            rates,
            group,
            conf,
            ext,
        )


@dataclass
class Tables:
    """Per-iteration derived arrays: step probabilities and emission factors per symbol."""

    path_w: FloatArray
    step_p: FloatArray
    ep: FloatArray  # symbol x step: P(step) * (correct [o == a] + mislabeled * confusion[a, o])
    ex: FloatArray  # symbol x (steps with a pending target): P(step) * extraneous * e[o]
    sp: FloatArray  # silent steps: P(step) * missing
    sil: IntArray  # indices of the steps with a silent move
    after_end: FloatArray  # per symbol: after_end * e[o] (emission of a finished plan)


def make_tables(st: FitStructure, pr: Params, after_end: float) -> Tables:
    with np.errstate(divide="ignore"):
        logq = np.log(pr.q)
    lw = st.p_logshare + np.bincount(st.pr_path, weights=logq[st.pr_rule], minlength=len(st.p_logshare))
    path_w = np.exp(lw)
    step_p = np.ones(st.n_steps)
    step_p[st.real] = 0.0
    step_p += np.bincount(st.p_step, weights=path_w, minlength=st.n_steps)
    r = pr.rates[pr.group[st.act]]
    terms = np.arange(st.n_terminals)
    ep = step_p * (r[:, 0] * (st.act[None, :] == terms[:, None]) + r[:, 1] * pr.confusion[st.act].T)
    hp = st.has_pend
    ex = (step_p[hp] * r[hp, 3])[None, :] * pr.extraneous[:, None]
    sp_all = step_p * r[:, 2]
    sil = np.flatnonzero(sp_all > 0)
    return Tables(path_w, step_p, ep, ex, sp_all[sil], sil, after_end * pr.extraneous)


@dataclass
class Stats:
    """Sufficient statistics of one E-step (summed over traces)."""

    m_post: FloatArray  # symbol x step
    m_pend: FloatArray  # symbol x (steps with a pending target)
    m_miss: FloatArray  # per step
    goals: FloatArray
    log_lik: float = 0.0
    n_traces: int = 0
    n_obs: int = 0
    impossible: int = 0


def _bc(index: IntArray, weights: FloatArray, n: int) -> FloatArray:
    """``np.bincount`` with weights, typed as floats."""
    return np.asarray(np.bincount(index, weights=weights, minlength=n), dtype=np.float64)


class Engine:
    def __init__(self, st: FitStructure, tb: Tables, *, tol: float = 1e-10, max_chain: int = 64) -> None:
        self.st, self.tb, self.tol, self.max_chain = st, tb, tol, max_chain
        self.ssrc = st.src[tb.sil]
        self.spost = st.post[tb.sil]
        self.fin = np.flatnonzero(st.finished)

    def closure(self, x: FloatArray) -> FloatArray:
        """Expected visits before the next emission, from the post-emission distribution ``x``."""
        n, tb = self.st.n_states, self.tb
        acc = x.copy()
        cur = x
        total = float(x.sum())
        for _ in range(self.max_chain):
            cur = _bc(self.spost, cur[self.ssrc] * tb.sp, n)
            s = float(cur.sum())
            if s <= 0:
                break
            acc += cur
            if s <= self.tol * total:
                break
        return acc

    def closure_back(self, y: FloatArray) -> FloatArray:
        """``Σ_k S^k y``: the value of ``y`` after any number of silent moves (backward messages)."""
        n, tb = self.st.n_states, self.tb
        acc = y.copy()
        cur = y
        for _ in range(self.max_chain):
            cur = _bc(self.ssrc, tb.sp * cur[self.spost], n)
            m = float(cur.max(initial=0.0))
            if m <= 0:
                break
            acc += cur
            if m <= self.tol * float(acc.max()):
                break
        return acc

    def run(
        self, obs: IntArray, prior: FloatArray, complete: bool, stats: Stats | None, after_end: bool
    ) -> float | None:
        """Log-likelihood of one trace (None if impossible); adds its expected counts to ``stats``."""
        st, tb = self.st, self.tb
        n = st.n_states
        a = np.zeros(n)
        a[st.init_ids] = prior[st.init_goal]
        a /= a.sum()
        a0 = a
        gam: list[FloatArray] = []
        cs: list[float] = []
        ll = 0.0
        hp = st.has_pend
        for o in obs.tolist():
            g = self.closure(a)
            gam.append(g)
            gs = g[st.src]
            nxt = _bc(st.post, gs * tb.ep[o], n)
            nxt += _bc(st.pend[hp], gs[hp] * tb.ex[o], n)
            if after_end:
                nxt[self.fin] += g[self.fin] * tb.after_end[o]
            c = float(nxt.sum())
            if not c > 0 or not math.isfinite(c):
                return None
            ll += math.log(c)
            cs.append(c)
            a = nxt / c
        if complete:
            g_end = self.closure(a)
            fin = np.zeros(n)
            fin[self.fin] = 1.0
            end = self.closure_back(fin)
            c_end = float(a @ end)
            if not c_end > 0:
                return None
            ll += math.log(c_end)
            beta = end / c_end
        else:
            beta = np.ones(n)
        if stats is None:
            return ll
        if complete:  # silent moves after the last observation, on the way to the end of the plan
            stats.m_miss[tb.sil] += g_end[self.ssrc] * beta[self.spost]
        for t in range(len(obs) - 1, -1, -1):
            o = int(obs[t])
            c = cs[t]
            g = gam[t]
            gs = g[st.src] / c
            bp = beta[st.post]
            bq = beta[st.pend[hp]]
            stats.m_post[o] += gs * bp
            stats.m_pend[o] += gs[hp] * bq
            e = _bc(st.src, tb.ep[o] * bp, n)
            e += _bc(st.src[hp], tb.ex[o] * bq, n)
            if after_end:
                e[self.fin] += tb.after_end[o] * beta[self.fin]
            e /= c
            delta = self.closure_back(e)
            stats.m_miss[tb.sil] += g[self.ssrc] * delta[self.spost]
            beta = delta
        post0 = a0[st.init_ids] * beta[st.init_ids]
        stats.goals[st.init_goal] += post0 / post0.sum()
        stats.log_lik += ll
        stats.n_traces += 1
        stats.n_obs += len(obs)
        return ll


def encode(traces: Sequence[LabelledTrace], library: PlanLibrary) -> tuple[list[IntArray], int]:
    """Observations as terminal indices; symbols that are not terminals are dropped (and counted)."""
    index = {t: i for i, t in enumerate(library.terminals)}
    out, dropped = [], 0
    for tr in traces:
        ids = [index[s] for s in tr.observed if s in index]
        dropped += len(tr.observed) - len(ids)
        out.append(np.array(ids, dtype=np.int64))
    return out, dropped
