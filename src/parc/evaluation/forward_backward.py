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

__all__ = ["Confusion", "Engine", "FitStructure", "Likelihood", "Params", "Stats", "Tables", "encode", "make_tables"]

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


class Confusion:
    """``conf[a, o]``, the share of symbol ``o`` when action ``a`` is mislabeled, in O(terminals + entries):
    ``uniform[a] · [o ≠ a]`` (the default: any other terminal alike) plus explicit entries (a confusion given
    in the library, or fitted). No terminals² table: a library of 10^4 terminals costs 10^4 numbers, not 10^8."""

    def __init__(self, n: int, uniform: FloatArray, rows: IntArray, cols: IntArray, vals: FloatArray) -> None:
        order = np.lexsort((rows, cols))
        self.n, self.uniform = n, uniform
        self.rows, self.cols, self.vals = rows[order], cols[order], vals[order]
        self._ptr = np.searchsorted(self.cols, np.arange(n + 1))

    def column(self, o: int) -> FloatArray:
        """``conf[:, o]`` (over the actions)."""
        c = self.uniform.copy()
        c[o] = 0.0
        lo, hi = int(self._ptr[o]), int(self._ptr[o + 1])
        np.add.at(c, self.rows[lo:hi], self.vals[lo:hi])
        return c

    def dense(self) -> FloatArray:
        """The terminals x terminals matrix (for fitting the confusion itself: terminals² numbers)."""
        m = np.repeat(self.uniform[:, None], self.n, axis=1)
        np.fill_diagonal(m, 0.0)
        np.add.at(m, (self.rows, self.cols), self.vals)
        return m

    @classmethod
    def from_dense(cls, m: FloatArray) -> Confusion:
        r, c = np.nonzero(m)
        return cls(len(m), np.zeros(len(m)), r.astype(np.int64), c.astype(np.int64), m[r, c].astype(np.float64))

    def row(self, a: int) -> list[tuple[int, float]]:
        """The positive entries of ``conf[a, :]``, by symbol."""
        out = dict.fromkeys((j for j in range(self.n) if j != a), float(self.uniform[a])) if self.uniform[a] > 0 else {}
        for j in np.flatnonzero(self.rows == a).tolist():
            out[int(self.cols[j])] = out.get(int(self.cols[j]), 0.0) + float(self.vals[j])
        return sorted((j, p) for j, p in out.items() if p > 0)


@dataclass
class Params:
    """The parameters EM moves (arrays aligned with the library's rules, goals, terminals, noise groups)."""

    q: FloatArray  # per rule
    prior: FloatArray  # per goal
    rates: FloatArray  # per noise group: correct, mislabeled, missing, extraneous
    group: IntArray  # noise group of each terminal (0 = library-wide)
    confusion: Confusion  # terminals x terminals, sparse
    extraneous: FloatArray  # per terminal

    @classmethod
    def of(cls, lib: PlanLibrary) -> Params:
        t = lib.terminals
        index = {a: i for i, a in enumerate(t)}
        nm = lib.noise
        over = [a for a, _ in nm.overrides]
        pos = {a: k for k, a in enumerate(over)}
        group = np.array([1 + pos[a] if a in pos else 0 for a in t], dtype=np.int64)
        specs = [nm.default, *(s for _, s in nm.overrides)]
        rates = np.array([[s.correct, s.mislabeled, s.missing, s.extraneous] for s in specs], dtype=np.float64)
        uniform = np.zeros(len(t))
        rows: list[int] = []
        cols: list[int] = []
        vals: list[float] = []
        for i, a in enumerate(t):
            sp = nm.spec(a)
            if sp.mislabeled <= 0:
                continue
            if sp.confusion is None:  # any other terminal alike (NoiseModel.confusion_for, without its T entries)
                uniform[i] = 1.0 / (len(t) - 1) if len(t) > 1 else 0.0
                continue
            for b, p in nm.confusion_for(a, t).items():
                rows.append(i)
                cols.append(index[b])
                vals.append(p)
        conf = Confusion(
            len(t), uniform, np.array(rows, dtype=np.int64), np.array(cols, dtype=np.int64), np.array(vals, dtype=np.float64)
        )
        ext = np.zeros(len(t))
        for b, p in nm.extraneous_for(t).items():
            ext[index[b]] = p
        assert lib.goal_priors is not None
        return cls(
            np.array([float(r.probability or 0.0) for r in lib.rules]),
            np.array(lib.goal_priors, dtype=np.float64),
            rates,
            group,
            conf,
            ext,
        )


EP_CACHE_FLOATS = 4_000_000  # emission rows kept per iteration (32 MB), rebuilt on demand past that


class Tables:
    """Per-iteration derived arrays: step probabilities and, per symbol on demand, the emission factors.

    ``ep(o)[s] = P(step s) · (correct [o == a_s] + mislabeled · confusion[a_s, o])``; the extraneous factor of
    the steps with a pending target is ``ex_base · e[o]`` (``extraneous``). Rows are computed when a symbol
    is met and kept up to :data:`EP_CACHE_FLOATS` numbers: memory grows with the steps, not steps x terminals.
    """

    def __init__(self, st: FitStructure, pr: Params, after_end: float) -> None:
        with np.errstate(divide="ignore"):
            logq = np.log(pr.q)
        lw = st.p_logshare + np.bincount(st.pr_path, weights=logq[st.pr_rule], minlength=len(st.p_logshare))
        self.path_w = np.exp(lw)
        step_p = np.ones(st.n_steps)
        step_p[st.real] = 0.0
        step_p += np.bincount(st.p_step, weights=self.path_w, minlength=st.n_steps)
        self.step_p = step_p
        self.r = pr.rates[pr.group[st.act]]  # per step: correct, mislabeled, missing, extraneous
        hp = st.has_pend
        self.ex_base = step_p[hp] * self.r[hp, 3]  # ex[o] = ex_base * extraneous[o]
        self.extraneous = pr.extraneous
        sp_all = step_p * self.r[:, 2]
        self.sil = np.flatnonzero(sp_all > 0)
        self.sp = sp_all[self.sil]  # silent steps: P(step) * missing
        self.after_end = after_end * pr.extraneous  # per symbol: emission of a finished plan
        self._act = st.act
        self._conf = pr.confusion
        self._rows: dict[int, tuple[FloatArray, FloatArray]] = {}
        self._room = max(1, EP_CACHE_FLOATS // max(1, 2 * st.n_steps))

    def rows(self, o: int) -> tuple[FloatArray, FloatArray]:
        """``(ep(o), confusion[a_s, o] per step)``."""
        hit = self._rows.get(o)
        if hit is None:
            cact = self._conf.column(o)[self._act]
            ep = self.step_p * (self.r[:, 0] * (self._act == o) + self.r[:, 1] * cact)
            if len(self._rows) >= self._room:
                self._rows.clear()
            hit = self._rows[o] = (ep, cact)
        return hit

    def ep(self, o: int) -> FloatArray:
        return self.rows(o)[0]

    def ex(self, o: int) -> FloatArray:
        out: FloatArray = self.ex_base * self.extraneous[o]
        return out


def make_tables(st: FitStructure, pr: Params, after_end: float) -> Tables:
    return Tables(st, pr, after_end)


@dataclass
class Stats:
    """Sufficient statistics of one E-step (summed over traces), in O(steps + terminals) numbers: the posterior
    mass of each step emitting its own action (``m_corr``), a confusion of it (``m_mis``, weighted by the
    confusion), an extraneous symbol (``m_ext``, weighted by the extraneous law) or nothing (``m_miss``); per
    symbol, the extraneous mass (``m_ec``); and, only when the confusion is fitted, the terminals x terminals
    mislabel counts (``m_conf``)."""

    m_corr: FloatArray  # per step
    m_mis: FloatArray  # per step
    m_ext: FloatArray  # per step with a pending target
    m_ec: FloatArray  # per symbol
    m_miss: FloatArray  # per step
    goals: FloatArray
    m_conf: FloatArray | None = None  # action x symbol (confusion fitting only)
    log_lik: float = 0.0
    n_traces: int = 0
    n_obs: int = 0
    impossible: int = 0

    @classmethod
    def empty(cls, st: FitStructure, n_goals: int, *, confusion: bool = False) -> Stats:
        t = st.n_terminals
        return cls(
            np.zeros(st.n_steps),
            np.zeros(st.n_steps),
            np.zeros(len(st.has_pend)),
            np.zeros(t),
            np.zeros(st.n_steps),
            np.zeros(n_goals),
            np.zeros((t, t)) if confusion else None,
        )

    def add(self, other: Stats) -> None:
        for k in ("m_corr", "m_mis", "m_ext", "m_ec", "m_miss", "goals"):
            getattr(self, k)[...] += getattr(other, k)
        if self.m_conf is not None and other.m_conf is not None:
            self.m_conf += other.m_conf
        self.log_lik += other.log_lik
        self.n_traces += other.n_traces
        self.n_obs += other.n_obs
        self.impossible += other.impossible


def _bc(index: IntArray, weights: FloatArray, n: int) -> FloatArray:
    """``np.bincount`` with weights, typed as floats."""
    return np.asarray(np.bincount(index, weights=weights, minlength=n), dtype=np.float64)


class Engine:
    def __init__(self, st: FitStructure, tb: Tables, *, tol: float = 1e-10, max_chain: int = 64) -> None:
        self.st, self.tb, self.tol, self.max_chain = st, tb, tol, max_chain
        self.ssrc = st.src[tb.sil]
        self.spost = st.post[tb.sil]
        self.fin = np.flatnonzero(st.finished)
        # the steps of each action (CSR): where a step emits its own action
        order = np.argsort(st.act, kind="stable")
        self._by_act = order
        self._act_ptr = np.searchsorted(st.act[order], np.arange(st.n_terminals + 1))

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
            nxt = _bc(st.post, gs * tb.ep(o), n)
            nxt += _bc(st.pend[hp], gs[hp] * tb.ex(o), n)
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
            ep, cact = tb.rows(o)
            post = gs * bp  # the posterior mass of each step emitting o (up to its emission factor)
            own = self._by_act[int(self._act_ptr[o]) : int(self._act_ptr[o + 1])]
            stats.m_corr[own] += post[own]
            stats.m_mis += cact * post
            if stats.m_conf is not None:
                stats.m_conf[:, o] += _bc(st.act, tb.step_p * tb.r[:, 1] * cact * post, st.n_terminals)
            pq = gs[hp] * bq
            eo = float(tb.extraneous[o])
            stats.m_ext += eo * pq
            stats.m_ec[o] += eo * float(tb.ex_base @ pq)
            e = _bc(st.src, ep * bp, n)
            e += _bc(st.src[hp], tb.ex(o) * bq, n)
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
