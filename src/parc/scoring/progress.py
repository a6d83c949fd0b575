"""A simple progress bar on stderr (no dependency), redrawn in place, and drawn only on a terminal.

When the stream is not a terminal (a pipe, a file, a CI log) nothing is written: progress is for people
watching; logs get the results. The estimate of the time left is the mean rate so far applied to what is
left, so it holds when the work items cost about the same on average (the runner interleaves settings).

>>> import io
>>> buf = io.StringIO()
>>> with Progress(4, "fig7", stream=buf) as bar:
...     bar.update(4)
>>> bar.done, buf.getvalue()
(4, '')
"""

from __future__ import annotations

import sys
import time
from types import TracebackType
from typing import TextIO

__all__ = ["Progress"]


def _fmt_s(s: float) -> str:
    if s < 60:
        return f"{s:4.1f}s"
    m, sec = divmod(int(s), 60)
    return f"{m}m{sec:02d}s" if m < 60 else f"{m // 60}h{m % 60:02d}m"


class Progress:
    """Counts finished trials out of ``total`` and shows elapsed time and an estimate of what is left."""

    def __init__(
        self, total: int, label: str, *, stream: TextIO | None = None, enabled: bool = True, width: int = 28
    ) -> None:
        self.total = max(0, total)
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.width = width
        self.done = 0
        self.t0 = time.monotonic()
        self._last_draw = 0.0
        try:
            self._tty = bool(self.stream.isatty())
        except (AttributeError, ValueError):
            self._tty = False

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None) -> None:
        self.close()

    def _line(self) -> str:
        frac = self.done / self.total if self.total else 1.0
        filled = round(frac * self.width)
        elapsed = time.monotonic() - self.t0
        eta = elapsed / self.done * (self.total - self.done) if self.done else float("nan")
        eta_s = _fmt_s(eta) if self.done else "?"
        return (
            f"{self.label} [{'#' * filled}{'.' * (self.width - filled)}] {self.done}/{self.total} "
            f"{frac * 100:3.0f}%  {_fmt_s(elapsed)} elapsed, {eta_s} left"
        )

    def update(self, n: int = 1) -> None:
        self.done = min(self.total, self.done + n)
        if not (self.enabled and self._tty):
            return
        now = time.monotonic()
        if now - self._last_draw >= 0.1 or self.done == self.total:
            self.stream.write("\r" + self._line() + " ")
            self.stream.flush()
            self._last_draw = now

    def close(self) -> None:
        if self.enabled and self._tty:
            self.stream.write("\r" + self._line() + "\n")
            self.stream.flush()
            self._tty = False  # closing twice prints once
