"""The :class:`GoalRecognizer` protocol shared by the particle filter and the exact recognizer."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Protocol, runtime_checkable

from parc.recognition.belief import GoalBelief

__all__ = ["GoalRecognizer", "recognize"]


@runtime_checkable
class GoalRecognizer(Protocol):
    """Online goal recognition: one observed terminal symbol at a time.

    ``belief`` before any observation is the prior (with the predicted first actions).
    """

    def observe(self, symbol: str, *, time_ns: int | None = None) -> GoalBelief: ...

    def reset(self) -> None: ...

    @property
    def belief(self) -> GoalBelief: ...


def recognize(recognizer: GoalRecognizer, trace: Iterable[str]) -> list[GoalBelief]:
    """Batch use: reset, then the belief after each observation of ``trace``."""
    recognizer.reset()
    return [recognizer.observe(s) for s in trace]
