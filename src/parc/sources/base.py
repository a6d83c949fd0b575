"""The :class:`Source` protocol: a context manager that yields :class:`~parc.frames.Frame`.

:class:`SourceBase` is the plumbing PARC's own sources share (a with-block opens and closes; ``skipped``).
"""

from __future__ import annotations

from collections.abc import Iterator
from types import TracebackType
from typing import Protocol, Self, runtime_checkable

from parc.frames import Frame

__all__ = ["Source", "SourceBase"]


@runtime_checkable
class Source(Protocol):
    """Frames from a camera, a recording, a folder, a video or the simulator.

    ``length`` is the number of frames when known (recordings), else None (live). ``skipped`` lists
    human-readable notes on what could not be read (the source goes on past bad items).
    """

    name: str

    def __enter__(self) -> Source: ...

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None: ...

    def __iter__(self) -> Iterator[Frame]: ...

    @property
    def length(self) -> int | None: ...

    @property
    def skipped(self) -> list[str]: ...


class SourceBase:
    """``with source:`` calls :meth:`open` then :meth:`close`; :attr:`skipped` is a copy of ``_skipped``."""

    _skipped: list[str]

    def open(self) -> None:
        """Acquire the camera, file or subscription (nothing by default)."""

    def close(self) -> None:
        """Release it; idempotent (nothing by default)."""

    def __enter__(self) -> Self:
        self.open()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    @property
    def skipped(self) -> list[str]:
        return list(self._skipped)
