"""What a recognizer that drops light states has dropped, and the error bound it reports (issue 21).

The bounded recognizer (:mod:`parc.recognition.bounded`) and the pruned exact step
(:mod:`parc.recognition.pruned`) both drop states after each emission and report the same three numbers on every
belief; :class:`DropLedger` keeps them, so that the bound both promise (never under-reported: tested against the
exact recognizer on small libraries) is computed in one place.

- ``discarded_mass``: the share of the normalised mass dropped at this step.
- ``discarded_total``: ``1 - Π (1 - dropped share)`` over the stream, chain states dropped in the closure included
  (an *estimate* of the error, not a bound).
- ``error_bound``: an upper bound on the total-variation distance of the belief over execution states to the exact
  one, ``G / (1 + G)``, where the *ghost* ``G`` (the exact mass missing, relative to the mass kept) is multiplied at
  each step by ``M[o]``, the largest probability any state gives to the symbol, and the step's dropped mass added;
  infinite (bound 1) once an observation that the kept states cannot explain arrives after something was dropped.
  A recognizer that gives a dropped mass back to the kept states (the bounded recognizer's ``goal_mass``: each goal's
  dropped mass to that goal's kept states) reports it as ``added`` at that step: the belief then also holds mass the
  exact one lacks, bounded by a second ghost ``G⁺`` (the added share, carried forward the same way), and
  ``error_bound = G / (1 + G) + G⁺`` (the exact mass is ``μ̃ + δ⁻ - δ⁺`` with ``|δ⁻| ≤ G``, ``|δ⁺| ≤ G⁺`` relative to
  the kept mass ``μ̃``: the first term bounds the distance to ``μ̃ + δ⁻`` as above, the second ``|δ⁺| / |μ̃ + δ⁻|``).
"""

from __future__ import annotations

import math

__all__ = ["ROULETTE_SEED", "DropLedger"]

#: the seed of the generator that draws the unbiased cut's offsets (``roulette`` of the bounded recognizer and of
#: the pruned step; seeded again at every ``reset``, so the beliefs are a function of the stream alone)
ROULETTE_SEED = 20261225


class DropLedger:
    """The dropped mass of a stream and its error bound (see the module docstring)."""

    __slots__ = ("dropped", "excess", "ghost", "kept_share")

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.ghost = 0.0  # upper bound on the exact mass missing, relative to the mass kept
        self.excess = 0.0  # upper bound on the mass held that the exact belief lacks (mass given back), relative
        self.dropped = 0.0  # the share dropped at the last step
        self.kept_share = 1.0  # product over the steps of (1 - share of the mass dropped)

    def unexplained(self, pending: float) -> None:
        """An observation of zero evidence: if anything was dropped (``pending``: the chain mass dropped by the
        last closure), it may have explained it, and there is no bound any more."""
        if self.ghost > 0 or pending > 0:
            self.ghost = math.inf

    def step(
        self, z: float, d: float, pending: float, bound: float, added: float = 0.0, pending_added: float = 0.0
    ) -> None:
        """One emission of evidence ``z`` (of the mass kept) that dropped the share ``d`` of its successors, after
        a closure that dropped the chain mass ``pending``; ``bound``: ``M[o]`` of the symbol; ``added``: the share
        given back to the kept states after the drop (at most ``d``), ``pending_added``: the chain mass given back
        to the occupancy (at most ``pending``); both 0: none, the bound as before, bit for bit."""
        self.dropped = d
        self.kept_share *= (1.0 - d) * (1.0 - min(pending, 1.0))
        # the ghost: the exact mass missing (before this step's emission: the ghost itself and the chain states
        # dropped from the occupancy), times at most M[o]; then this step's dropped successors
        lost = (self.ghost + pending) * bound
        kept = 1.0 - d + added  # the mass held after the step, relative to the emission's (normalised) total
        self.ghost = (lost / z + d) / kept
        if added > 0 or pending_added > 0 or self.excess > 0:  # the mass held in excess, carried forward the same
            self.excess = ((self.excess + pending_added) * bound / z + added) / kept  # way, and this step's

    @property
    def error_bound(self) -> float:
        """Upper bound on the total-variation distance of the current belief to the exact one."""
        g = self.ghost
        if math.isinf(g) or math.isinf(self.excess):
            return 1.0
        if self.excess > 0:
            return min(1.0, g / (1.0 + g) + self.excess)
        return g / (1.0 + g)

    def info(self) -> dict[str, float]:
        """The belief's ``info`` entries: ``discarded_mass``, ``discarded_total``, ``error_bound``."""
        return {"discarded_mass": self.dropped, "discarded_total": 1.0 - self.kept_share, "error_bound": self.error_bound}
