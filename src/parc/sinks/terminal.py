"""The live terminal view of ``parc run`` and ``parc demo``: :class:`LiveView`.

On a terminal it redraws a compact panel in place (frame and fps, current activity, goal probability bars, next
actions); every line is cut to the terminal's width (read at each redraw, so resizing works) and the bars
shrink with it, so nothing wraps and the in-place redraw never leaves garbage, down to ~20 columns. Elsewhere
(a pipe, a log file) it prints one progress line every 2 s when the number of frames is known.
"""

from __future__ import annotations

import re
import shutil
import sys
import time
from typing import Any, TextIO

__all__ = ["LiveView", "fit"]

_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")


def fit(line: str, width: int) -> str:
    """``line`` cut to ``width`` visible characters (ANSI colour codes kept, not counted), ``…`` where cut.

    >>> fit("activity: Hold(teabag)", 12)
    'activity: H…'
    """
    if width <= 0:
        return ""
    out: list[str] = []
    n = 0
    pos = 0
    plain = _ANSI.sub("", line)
    if len(plain) <= width:
        return line
    while pos < len(line) and n < width - 1:
        m = _ANSI.match(line, pos)
        if m:
            out.append(m.group())
            pos = m.end()
            continue
        out.append(line[pos])
        n += 1
        pos += 1
    text = "".join(out) + "…"
    return text + ("\x1b[0m" if "\x1b[" in text else "")


class LiveView:
    """A compact live view redrawn in place on a terminal (or a progress line on a non-terminal); a sink
    (:meth:`write` each result, :meth:`close` redraws the last one), so ``parc run`` hands it to the pipeline.

    ``live``: redraw the panel (a TTY); otherwise ``progress`` prints one line every ``every_s`` seconds
    to ``stream`` when the number of frames is known (recordings). ``width``: fixed width in columns
    (default: the terminal's, at each redraw).
    """

    def __init__(
        self,
        *,
        stream: TextIO | None = None,
        live: bool | None = None,
        progress: bool = True,
        total: int | None = None,
        every_s: float = 0.1,
        title: str = "PARC",
        width: int | None = None,
    ) -> None:
        self.stream = stream or sys.stdout
        self.live = self.stream.isatty() if live is None else live
        self.progress = progress
        self.total = total
        self.every_s = every_s if self.live else 2.0
        self.title = title
        self.width = width
        self._lines = 0
        self._last = 0.0
        self._activity: str | None = None
        self._t0 = time.perf_counter()
        self._n = 0
        self._latest: Any | None = None
        self.sequence_label = ""

    def write(self, result: Any) -> None:
        """The sink's call: :meth:`update` with ``result``."""
        self._latest = result
        self.update(result)

    def close(self) -> None:
        """The sink's end: :meth:`finish` with the last result written."""
        self.finish(self._latest)

    def columns(self) -> int:
        """The width the panel is drawn to (one column is kept free so the cursor never wraps)."""
        if self.width is not None:
            return max(10, self.width)
        return max(10, shutil.get_terminal_size((80, 24)).columns)

    def update(self, result: Any, *, force: bool = False) -> None:
        self._n += 1
        if result.activity is not None:
            self._activity = result.activity.symbol
        if result.frame.meta.get("sequence_start"):
            self._activity = None
        now = time.perf_counter()
        if not force and now - self._last < self.every_s:
            return
        self._last = now
        fps = self._n / max(now - self._t0, 1e-9)
        if self.live:
            self._draw(result, fps)
        elif self.progress and self.total:
            pct = 100.0 * self._n / self.total
            print(f"parc: {self._n}/{self.total} frames ({pct:.0f} %), {fps:.1f} fps", file=self.stream, flush=True)

    def lines(self, result: Any, fps: float) -> list[str]:
        """The panel's lines for ``result``, each at most :meth:`columns` − 1 visible characters."""
        width = self.columns() - 1
        out: list[str] = []
        frame = result.frame
        total = f"/{self.total}" if self.total else ""
        out.append(f"\x1b[1m{self.title}\x1b[0m  frame {frame.index + 1}{total}  {fps:5.1f} fps  {self.sequence_label}")
        gt = result.ground_truth or {}
        truth = gt.get("performed") or "-"
        act = self._activity or "-"
        out.append(f"activity: {act}" + (f"  (video shows: {truth}, true goal: {gt.get('goal')})" if gt else ""))
        b = result.belief
        if b is not None:
            ranking = b.ranking()[:6]
            name_w = min(16, max(len(g) for g, _ in ranking) if ranking else 8, max(4, width // 4))
            bar_w = max(0, min(30, width - name_w - 10))
            for g, p in ranking:
                n = round(bar_w * p)
                bar = "█" * n + "·" * (bar_w - n)
                out.append(f"  {g[:name_w]:<{name_w}} {bar} {p:5.2f}")
            nxt = ", ".join(f"{s} {p:.2f}" for s, p in b.next_actions[:3]) or "-"
            out.append(f"next: {nxt}")
        return [fit(line, width) for line in out]

    def _draw(self, result: Any, fps: float) -> None:
        out = self.lines(result, fps)
        text = ""
        if self._lines:
            text += f"\x1b[{self._lines}F"
        text += "".join(f"\x1b[2K{line}\n" for line in out)
        if self._lines > len(out):  # a shorter panel than last time: clear what is left below
            text += "\x1b[2K\n" * (self._lines - len(out)) + f"\x1b[{self._lines - len(out)}F"
        self.stream.write(text)
        self.stream.flush()
        self._lines = len(out)

    def finish(self, result: Any | None) -> None:
        if result is not None and self.live:
            self.update(result, force=True)
        self._lines = 0
