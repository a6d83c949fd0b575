"""The :class:`Sink` protocol: where the pipeline's results go (several at once)."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from parc.events import FrameResult

__all__ = ["Sink"]


@runtime_checkable
class Sink(Protocol):
    """Receives every :class:`FrameResult`; ``close`` flushes and releases resources (idempotent)."""

    def write(self, result: FrameResult) -> None: ...

    def close(self) -> None: ...
