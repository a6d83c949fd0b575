"""The noise model's rates per true action, as the bounded recognizer's compact tables read them.

:class:`~parc.recognition.step_tables.StepTables` keeps one row per next *true action* of a state and expands the
noise when a row is read; these are the factors it expands it with, per action ``a`` (index ``T``: the hand-over
of sequential goals, ``T + 1``: the after-end pseudo-step) and observed symbol ``o``: the event to the next state
weighs ``(p·r[0,a,o])·r[1,a,o] + (p·r[2,a,o])·r[3,a,o]`` (:meth:`CompiledModel._templates`' products, in their
order, so that the floats are the event tables'), the held event (an extraneous emission, ``a`` kept pending)
``(p·x[a])·q[o]``, the silent move ``p·miss[a]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from parc.plan.execution import ExecutionModel

__all__ = ["StepRates"]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class StepRates:
    """The rates (see the module docstring); ``next_flag[a]`` / ``held_flag[a]``: whether a step of action ``a``
    can reach its next state loudly / its held state; ``emit_row[a]``: the loud mass of each symbol per unit of
    step probability; ``end[a]``: that of "the stream ends"."""

    r: FloatArray
    x: FloatArray
    q: FloatArray
    miss: FloatArray
    next_flag: BoolArray
    held_flag: BoolArray
    emit_row: FloatArray
    end: FloatArray

    @classmethod
    def of(cls, execution: ExecutionModel, index: dict[str, int]) -> StepRates:
        lib = execution.library
        t = execution.n_terminals
        nm = lib.noise
        extr = tuple((index[b], p) for b, p in nm.extraneous_for(lib.terminals).items())
        r = np.zeros((4, t + 2, t))
        x = np.zeros(t + 2)  # extraneous rate of the step (the held event: (p·x)·q[o])
        q_ = np.zeros(t)  # the extraneous law
        for b, q in extr:
            q_[b] = q
        miss = np.zeros(t + 2)  # the silent move: p·miss
        held_flag = np.zeros(t + 2, dtype=bool)
        next_flag = np.zeros(t + 2, dtype=bool)
        for a, term in enumerate(lib.terminals):
            s = nm.spec(term)
            conf = tuple((index[b], p) for b, p in nm.confusion_for(term, lib.terminals).items())
            qa = dict(conf).get(a, 0.0) if s.mislabeled > 0 else 0.0
            r[:, a, a] = (s.correct, 1.0, s.mislabeled, qa)
            if s.mislabeled > 0:
                for b, q in conf:
                    if b != a:
                        r[:, a, b] = (s.mislabeled, q, 0.0, 0.0)
            if s.extraneous > 0:
                x[a] = s.extraneous
            miss[a] = s.missing
            next_flag[a] = s.correct > 0 or (s.mislabeled > 0 and any(q > 0 for _, q in conf))
            held_flag[a] = s.extraneous > 0 and any(q > 0 for _, q in extr)
        miss[t] = 1.0  # hand-over (sequential goals): silent, probability p
        ae = execution.after_end
        for b, q in extr:
            r[:, t + 1, b] = (ae * q, 1.0, 0.0, 0.0)  # after the end: (1·(ae·q))·1 = ae·q, to the state itself
        emit_row = r[0] * r[1] + r[2] * r[3] + x[:, None] * q_[None, :]
        end = np.zeros(t + 2)
        end[t + 1] = 1.0 - ae
        return cls(r, x, q_, miss, next_flag, held_flag, emit_row, end)

    def emission_bound(self) -> FloatArray:
        """``M[o]`` ≥ ``P(the next observed symbol is o | x)`` for every state (see
        :meth:`CompiledModel.emission_bound`: the same bound, from the same rates)."""
        t = len(self.q)
        out = np.zeros(t)
        for a in range(t):
            if self.miss[a] >= 1.0:
                continue
            np.maximum(out, self.emit_row[a] / (1.0 - self.miss[a]), out=out)
        res: FloatArray = np.minimum(np.maximum(out, self.emit_row[t + 1]), 1.0)
        return res
