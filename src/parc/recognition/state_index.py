"""The interned states that both compiled tables share: ids by state, per-state arrays grown as states arrive.

:class:`~parc.recognition.compiled.CompiledModel` (the event tables) and
:class:`~parc.recognition.step_tables.StepTables` (the bounded recognizer's compact tables) both number the
execution states they meet, keep a goal, a "finished" flag and a last-use tick per state id, and grow their
per-state arrays by doubling; each grows its own further arrays in :meth:`StateIndex._grow_states`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from parc.plan.execution import DONE, ExecState

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]
#: one step of a walk over states: masses (ids, w) → the masses they move to (aggregated), or empty arrays
Step = Callable[[IntArray, FloatArray], tuple[IntArray, FloatArray]]


def grow(a: npt.NDArray[np.generic], need: int, fill: int | float = 0) -> npt.NDArray[np.generic]:
    """``a`` with room for ``need`` entries (at least doubled, at least 64), the new ones ``fill``."""
    if need <= len(a):
        return a
    new = np.full(max(need, 2 * len(a), 64), fill, dtype=a.dtype)
    new[: len(a)] = a
    return new


class StateIndex:
    """State ids by state, with the per-state arrays every table keeps (a base: the tables set them up)."""

    _index: dict[ExecState, int]
    states: list[ExecState]
    goal: IntArray
    finished: npt.NDArray[np.bool_]
    last_used: IntArray
    _tick: int
    _initial: list[tuple[float, ExecState]]
    max_states: int
    max_chain: int
    symbol_index: dict[str, int]

    def _grow_states(self, n: int) -> None:
        """Grow every per-state array to ``n`` entries (called when a new id reaches their length)."""
        raise NotImplementedError

    @property
    def n_states(self) -> int:
        return len(self.states)

    def intern(self, state: ExecState) -> int:
        sid = self._index.get(state)
        if sid is None:
            sid = len(self.states)
            self._index[state] = sid
            self.states.append(state)
            if sid >= len(self.goal):
                self._grow_states(2 * len(self.goal))
            self.last_used[sid] = self._tick
            self.goal[sid] = state[0]
            self.finished[sid] = state[1] == DONE and state[2] < 0
        return sid

    def initial(self) -> tuple[IntArray, FloatArray]:
        """Ids and priors of the initial states (one per goal with a positive prior)."""
        ids = np.array([self.intern(s) for _, s in self._initial], dtype=np.int64)
        return ids, np.array([p for p, _ in self._initial], dtype=np.float64)

    def over_capacity(self) -> bool:
        return len(self.states) > self.max_states

    def tick(self) -> None:
        """Advance the clock of :attr:`last_used` (the recognizers call it once per observation)."""
        self._tick += 1

    def symbol_id(self, symbol: str) -> int | None:
        """The terminal index of an observed symbol, or None if it is not a terminal of the library."""
        return self.symbol_index.get(symbol)

    def state_of(self, sid: int) -> ExecState:
        return self.states[sid]

    def _silent_layers(
        self, ids: IntArray, w: FloatArray, tol: float, floor: float, silent: Step, aggregate: Step
    ) -> tuple[IntArray, FloatArray, float]:
        """The closure both tables give (:meth:`CompiledModel.closure_exact`, :meth:`StepTables.closure`):
        layers of silent moves (``silent``: one layer, aggregated) added until a layer's mass is at most ``tol``
        times the start mass (or ``max_chain`` layers); with ``floor > 0`` a layer's states (after the first)
        lighter than ``floor`` are dropped with every chain through them. The layers and the start are summed
        by ``aggregate``; the third value is the mass dropped."""
        total = float(w.sum())
        dropped = 0.0
        parts_i, parts_w = [ids], [w]
        cur_i, cur_w = ids, w
        for _ in range(self.max_chain):
            cur_i, cur_w = silent(cur_i, cur_w)
            if len(cur_i) == 0:
                break
            if floor > 0:
                light = cur_w < floor
                if light.any():
                    dropped += float(cur_w[light].sum())
                    cur_i, cur_w = cur_i[~light], cur_w[~light]
            s = float(cur_w.sum())
            if s <= 0:
                break
            parts_i.append(cur_i)
            parts_w.append(cur_w)
            if s <= tol * total:
                break
        if len(parts_i) == 1:
            return ids, w, dropped
        occ_i, occ_w = aggregate(np.concatenate(parts_i), np.concatenate(parts_w))
        return occ_i, occ_w, dropped
