"""Maximum-likelihood fitting of a plan library's probabilities from labelled traces (``parc library fit``).

Size: one EM implementation (structure, E-step, M-step, library writing) kept together because the three
share the flat arrays of :class:`FitStructure`; split it when a second model family is fitted.

What is fitted
    The OR probabilities of every non-terminal (decision model), the goal prior, the noise rates
    (correct / mislabeled / missing / extraneous; library-wide, and separately for each action that has an
    override), optionally each action's confusion distribution (``confusion=True``) and the extraneous
    emission distribution (``extraneous_distribution=True``). The plan structure, the execution model
    (``mode="authors"``) and ``after_end`` stay fixed.

Method: EM with the exact forward-backward on the execution model
    The hidden process is the one :class:`~parc.plan.execution.ExecutionModel` defines and the exact
    recognizer filters: its states are the reachable ``(goal, partial plan tree, pending action)``. A true
    step of the plan from a state ``x`` goes to a new tree ``n'`` with action ``a``; its probability is a sum
    over *paths* (the candidate choices down the tree, each a share ``1/|candidates|``, and the OR rules
    drawn for the nodes it starts) of ``share · Π q_r``. The paths are enumerated once, with the rules they
    choose (states do not always show them: a rule ``G -> a`` finishes ``G`` at once, so the tree ``DONE``
    does not say which rule was drawn). The noise then emits ``a`` (correct), a confusion of ``a``
    (mislabeled), nothing (missing: a silent move) or an extraneous symbol (``a`` becomes pending).

    The E-step runs, per trace, the scaled forward pass (the exact recognizer's recursion: silent closure,
    then emission) and the matching backward pass, and accumulates for every step and symbol the posterior
    mass ``γ_t(x) β_{t+1}(·) / c_{t+1}``. From these, with the current parameters, come the expected
    numbers of each noise event per action, of each rule choice (a step's posterior mass shared among its
    paths in proportion to their weight), of each goal (posterior of the initial state) and of each
    mislabeled / extraneous symbol. The M-step normalises those counts (closed form: every parameter is a
    multinomial probability and the step probabilities are products of them in the authors' execution
    model). The log-likelihood never decreases from one iteration to the next (checked by the tests).

Likelihood of a trace
    ``likelihood="prefix"`` (the default): ``P(o_1..o_T)``, the recognizer's evidence (what happens after
    the last observation is not modelled; the after-end emissions of a finished plan are, with
    ``after_end``). ``likelihood="complete"``: ``P(o_1..o_T, the plan ends with o_T)`` — each trace is a
    whole execution, as the scenario sampler writes them (it stops when the plan is finished and samples no
    after-end emission, so ``after_end`` is 0 here). A trace impossible under the model (probability 0) is
    left out and counted.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

from parc.errors import ConfigError, StateSpaceTooLarge
from parc.evaluation.traces import LabelledTrace
from parc.plan.execution import DONE, NOT_STARTED, ExecState, Node
from parc.plan.library import PlanLibrary
from parc.plan.noise import NoiseModel, NoiseSpec

__all__ = ["CHUNK", "FitResult", "FitStructure", "Likelihood", "fit_library", "log_likelihood", "uniform_start"]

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
        done = 0
        for i, c in enumerate(kids):
            if c == DONE:
                done |= 1 << i
        preds = self._preds[r]
        cands = [i for i, c in enumerate(kids) if c != DONE and (preds[i] & done) == preds[i]]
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
class _Tables:
    """Per-iteration derived arrays: step probabilities and emission factors per symbol."""

    path_w: FloatArray
    step_p: FloatArray
    ep: FloatArray  # symbol x step: P(step) * (correct [o == a] + mislabeled * confusion[a, o])
    ex: FloatArray  # symbol x (steps with a pending target): P(step) * extraneous * e[o]
    sp: FloatArray  # silent steps: P(step) * missing
    sil: IntArray  # indices of the steps with a silent move
    after_end: FloatArray  # per symbol: after_end * e[o] (emission of a finished plan)


def _tables(st: FitStructure, pr: Params, after_end: float) -> _Tables:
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
    return _Tables(path_w, step_p, ep, ex, sp_all[sil], sil, after_end * pr.extraneous)


@dataclass
class _Stats:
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


class _Engine:
    def __init__(self, st: FitStructure, tb: _Tables, *, tol: float = 1e-10, max_chain: int = 64) -> None:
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
        self, obs: IntArray, prior: FloatArray, complete: bool, stats: _Stats | None, after_end: bool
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


def _encode(traces: Sequence[LabelledTrace], library: PlanLibrary) -> tuple[list[IntArray], int]:
    """Observations as terminal indices; symbols that are not terminals are dropped (and counted)."""
    index = {t: i for i, t in enumerate(library.terminals)}
    out, dropped = [], 0
    for tr in traces:
        ids = [index[s] for s in tr.observed if s in index]
        dropped += len(tr.observed) - len(ids)
        out.append(np.array(ids, dtype=np.int64))
    return out, dropped


def _check_mode(complete: bool, after_end: float) -> float:
    if not 0.0 <= after_end <= 1.0:
        msg = f"after_end: expected a probability in [0, 1], found {after_end}"
        raise ConfigError(msg)
    return 0.0 if complete else after_end


def log_likelihood(
    library: PlanLibrary,
    traces: Sequence[LabelledTrace],
    *,
    likelihood: Likelihood = "prefix",
    after_end: float = 0.01,
    structure: FitStructure | None = None,
) -> tuple[float, int, int]:
    """(total log-likelihood, observations scored, impossible traces left out) of ``traces`` under ``library``."""
    complete = likelihood == "complete"
    ae = _check_mode(complete, after_end)
    st = structure if structure is not None else _structure(library)
    pr = Params.of(library)
    eng = _Engine(st, _tables(st, pr, ae))
    obs, _ = _encode(traces, library)
    total, n_obs, bad = 0.0, 0, 0
    for o in obs:
        ll = eng.run(o, pr.prior, complete, None, ae > 0)
        if ll is None:
            bad += 1
        else:
            total += ll
            n_obs += len(o)
    return total, n_obs, bad


@dataclass
class FitResult:
    """The fitted library and how EM went (log-likelihood per iteration, before the M-step of each)."""

    library: PlanLibrary
    log_likelihood: list[float]
    n_traces: int
    n_observations: int
    impossible: int
    dropped_symbols: int
    iterations: int
    converged: bool
    notes: list[str] = field(default_factory=list)


def uniform_start(library: PlanLibrary, *, noise_floor: float = 0.02) -> PlanLibrary:
    """``library`` with uniform OR probabilities and goal prior, and every zero noise rate raised to
    ``noise_floor`` (EM never moves a probability away from 0)."""
    rules = tuple(dataclasses.replace(r, probability=1.0 / len(library.rules_for(r.lhs))) for r in library.rules)
    nm = library.noise
    raise_ = {k: max(getattr(nm, k), noise_floor) for k in ("mislabeled", "missing", "extraneous")}
    noise = dataclasses.replace(nm, **raise_) if noise_floor > 0 else nm
    return dataclasses.replace(library, rules=rules, goal_priors=None, noise=noise)


def _m_step(
    st: FitStructure,
    pr: Params,
    tb: _Tables,
    stats: _Stats,
    *,
    rules: bool,
    priors: bool,
    noise: bool,
    confusion: bool,
    extraneous: bool,
) -> Params:
    act, hp = st.act, st.has_pend
    t = st.n_terminals
    terms = np.arange(t)
    r = pr.rates[pr.group[act]]
    corr = tb.step_p * r[:, 0] * stats.m_post[act, np.arange(st.n_steps)]
    mis_sym = tb.step_p[None, :] * r[:, 1][None, :] * pr.confusion[act].T * stats.m_post  # symbol x step
    ext_sym = tb.ex * stats.m_pend  # symbol x pending steps
    miss = np.zeros(st.n_steps)
    miss[tb.sil] = tb.sp * stats.m_miss[tb.sil]
    mis = mis_sym.sum(axis=0)
    ext = np.zeros(st.n_steps)
    ext[hp] = ext_sym.sum(axis=0)
    new = dataclasses.replace(pr)
    if noise:
        kinds = np.stack([corr, mis, miss, ext], axis=1)
        n_groups = len(pr.rates)
        rates = np.zeros_like(pr.rates)
        for k in range(4):
            rates[:, k] = np.bincount(pr.group[act], weights=kinds[:, k], minlength=n_groups)
        tot = rates.sum(axis=1, keepdims=True)
        new.rates = np.where(tot > 0, rates / np.where(tot > 0, tot, 1.0), pr.rates)
    if confusion:
        cc = np.zeros((t, t))
        for o in range(t):
            cc[:, o] = np.bincount(act, weights=mis_sym[o], minlength=t)
        tot = cc.sum(axis=1, keepdims=True)
        new.confusion = np.where(tot > 0, cc / np.where(tot > 0, tot, 1.0), pr.confusion)
    if extraneous:
        ec = ext_sym.sum(axis=1)
        if ec.sum() > 0:
            new.extraneous = ec / ec.sum()
    if rules:
        w = tb.step_p * 0.0
        w[st.real] = (corr + mis + miss + ext)[st.real]
        with np.errstate(invalid="ignore", divide="ignore"):
            path_post = np.where(tb.step_p[st.p_step] > 0, w[st.p_step] * tb.path_w / tb.step_p[st.p_step], 0.0)
        counts = np.bincount(st.pr_rule, weights=path_post[st.pr_path], minlength=len(pr.q))
        q = pr.q.copy()
        lib = st.library
        rid = {id(x): k for k, x in enumerate(lib.rules)}
        for nt in lib.nonterminals:
            ks = [rid[id(x)] for x in lib.rules_for(nt)]
            tot = float(counts[ks].sum())
            if tot > 0:
                q[ks] = counts[ks] / tot
        new.q = q
    if priors:
        tot = float(stats.goals.sum())
        if tot > 0:
            new.prior = stats.goals / tot
    del terms
    return new


def _library_of(lib: PlanLibrary, pr: Params, *, confusion: bool, extraneous: bool) -> PlanLibrary:
    rules = tuple(dataclasses.replace(r, probability=float(pr.q[k])) for k, r in enumerate(lib.rules))
    t = lib.terminals
    nm = lib.noise

    def spec(g: int, conf: tuple[tuple[str, float], ...] | None) -> NoiseSpec:
        _, m, s, x = (float(v) for v in pr.rates[g])
        return NoiseSpec(m, s, x, conf)

    overrides: list[tuple[str, NoiseSpec]] = []
    over = dict(nm.overrides)
    for i, a in enumerate(t):
        conf = tuple((t[j], float(pr.confusion[i, j])) for j in range(len(t)) if pr.confusion[i, j] > 0)
        if a in over:
            keep = conf if confusion else over[a].confusion
            overrides.append((a, spec(int(pr.group[i]), keep)))
        elif confusion and conf:
            overrides.append((a, spec(0, conf)))
    d = spec(0, None)
    if extraneous:
        dist: tuple[tuple[str, float], ...] | None = tuple(
            (t[j], float(pr.extraneous[j])) for j in range(len(t)) if pr.extraneous[j] > 0
        )
    else:
        dist = nm.extraneous_distribution
    noise = NoiseModel(d.mislabeled, d.missing, d.extraneous, dist, overrides)
    return dataclasses.replace(lib, rules=rules, goal_priors=tuple(pr.prior.tolist()), noise=noise)


@dataclass(frozen=True)
class _EStepTask:
    """One chunk of traces for the E-step (run in a worker process or in-process)."""

    library: PlanLibrary
    params: Params
    obs: tuple[IntArray, ...]
    complete: bool
    after_end: float


_STRUCTURES: dict[PlanLibrary, FitStructure] = {}


def _structure(library: PlanLibrary) -> FitStructure:
    """The structure of ``library``, built once per process."""
    st = _STRUCTURES.get(library)
    if st is None:
        if len(_STRUCTURES) >= 4:
            _STRUCTURES.clear()
        st = _STRUCTURES[library] = FitStructure(library)
    return st


def _new_stats(st: FitStructure, n_goals: int) -> _Stats:
    return _Stats(
        np.zeros((st.n_terminals, st.n_steps)),
        np.zeros((st.n_terminals, len(st.has_pend))),
        np.zeros(st.n_steps),
        np.zeros(n_goals),
    )


def _e_step(task: _EStepTask) -> list[_Stats]:
    st = _structure(task.library)
    eng = _Engine(st, _tables(st, task.params, task.after_end))
    stats = _new_stats(st, len(task.library.goals))
    for o in task.obs:
        if eng.run(o, task.params.prior, task.complete, stats, task.after_end > 0) is None:
            stats.impossible += 1
    return [stats]


def _sum_stats(parts: Sequence[_Stats], st: FitStructure, n_goals: int) -> _Stats:
    total = _new_stats(st, n_goals)
    for s in parts:
        total.m_post += s.m_post
        total.m_pend += s.m_pend
        total.m_miss += s.m_miss
        total.goals += s.goals
        total.log_lik += s.log_lik
        total.n_traces += s.n_traces
        total.n_obs += s.n_obs
        total.impossible += s.impossible
    return total


CHUNK = 50  # traces per E-step task


def fit_library(
    library: PlanLibrary,
    traces: Sequence[LabelledTrace],
    *,
    likelihood: Likelihood = "prefix",
    after_end: float = 0.01,
    rules: bool = True,
    priors: bool = True,
    noise: bool = True,
    confusion: bool = False,
    extraneous_distribution: bool = False,
    max_iter: int = 100,
    tol: float = 1e-6,
    callback: Callable[[int, float], None] | None = None,
    workers: int | None = 1,
    scheduler: str | None = None,
) -> FitResult:
    """EM from ``library``'s current probabilities (see the module docstring); stops when the log-likelihood
    per observation improves by less than ``tol`` or after ``max_iter`` iterations. The E-step runs on
    ``workers`` processes (1: in this process) or a Dask cluster (``scheduler``), :data:`CHUNK` traces a task."""
    from parc.bench.executor import open_executor, run_tasks

    if max_iter < 1:
        msg = f"max_iter: expected >= 1, found {max_iter}"
        raise ConfigError(msg)
    complete = likelihood == "complete"
    ae = _check_mode(complete, after_end)
    st = _structure(library)
    pr = Params.of(library)
    obs, dropped = _encode(traces, library)
    chunks = [tuple(obs[i : i + CHUNK]) for i in range(0, len(obs), CHUNK)]
    hist: list[float] = []
    converged = False
    stats = None
    it = 0
    with open_executor(workers=workers, scheduler=scheduler) as ex:
        for it in range(1, max_iter + 1):
            tb = _tables(st, pr, ae)
            tasks = [_EStepTask(library, pr, c, complete, ae) for c in chunks]
            stats = _sum_stats(run_tasks(ex, _e_step, tasks), st, len(library.goals))
            if stats.n_traces == 0:
                msg = f"fit: every one of the {len(obs)} traces is impossible under the library" + (
                    " (likelihood 'complete': traces that do not end their plan? try 'prefix')" if complete else ""
                )
                raise ConfigError(msg)
            hist.append(stats.log_lik)
            if callback is not None:
                callback(it, stats.log_lik)
            if len(hist) > 1 and abs(hist[-1] - hist[-2]) <= tol * max(1, stats.n_obs):
                converged = True
                break
            pr = _m_step(
                st,
                pr,
                tb,
                stats,
                rules=rules,
                priors=priors,
                noise=noise,
                confusion=confusion,
                extraneous=extraneous_distribution,
            )
    fitted = _library_of(library, pr, confusion=confusion, extraneous=extraneous_distribution)
    assert stats is not None
    notes = []
    if stats.impossible:
        notes.append(f"{stats.impossible} traces are impossible under the library and were left out")
    if dropped:
        notes.append(f"{dropped} observations are not terminals of the library and were ignored")
    return FitResult(fitted, hist, stats.n_traces, stats.n_obs, stats.impossible, dropped, it, converged, notes)
