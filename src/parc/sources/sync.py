"""Colour/depth pairing by nearest stamp, shared by the bag and ROS 2 sources.

Colour items drive the output: each is paired with the depth item whose stamp is nearest, within a tolerance.
A colour item is released once no better depth can still arrive (a depth item later than its stamp plus the
tolerance has been seen), when too many colour items wait, or on :meth:`NearestStampSync.flush`. Depth items
too old for any waiting colour item are dropped.

>>> s = NearestStampSync(tolerance_ns=10)
>>> s.add_color(100, "c100"); s.add_depth(95, "d95"); s.add_depth(104, "d104")
>>> list(s.ready())
[]
>>> s.add_depth(120, "d120")
>>> list(s.ready())
[(100, 'c100', 'd104')]
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from typing import Generic, TypeVar

__all__ = ["NearestStampSync"]

C = TypeVar("C")
D = TypeVar("D")

_NEVER = -(2**62)


class NearestStampSync(Generic[C, D]):
    """Pairs colour items with the depth item of nearest stamp within ``tolerance_ns`` (see the module docstring).

    ``depth=False``: colour only (items come out with depth None). ``hold_for_next_color``: without depth, a
    colour item waits for the next colour item (a recording whose per-frame side topics follow the image);
    otherwise it comes out at once. ``max_pending``: colour items kept waiting at most.
    """

    def __init__(
        self, tolerance_ns: int, *, depth: bool = True, max_pending: int = 63, hold_for_next_color: bool = True
    ) -> None:
        self.tolerance_ns = int(tolerance_ns)
        self.depth = depth
        self.max_pending = max_pending
        self.hold_for_next_color = hold_for_next_color
        self._colors: deque[tuple[int, C]] = deque()
        self._depths: deque[tuple[int, D]] = deque()
        self._last_color = _NEVER
        self._last_depth = _NEVER

    @property
    def pending(self) -> int:
        """Colour items waiting for their depth."""
        return len(self._colors)

    def add_color(self, stamp: int, item: C) -> None:
        self._colors.append((stamp, item))
        self._last_color = max(self._last_color, stamp)

    def add_depth(self, stamp: int, item: D) -> None:
        if self.depth:
            self._depths.append((stamp, item))
            self._last_depth = max(self._last_depth, stamp)

    def _is_ready(self, stamp: int) -> bool:
        if self.depth:
            return self._last_depth > stamp + self.tolerance_ns
        return self._last_color > stamp or not self.hold_for_next_color

    def ready(self, *, flush: bool = False) -> Iterator[tuple[int, C, D | None]]:
        """Release the colour items whose pairing is settled: ``(stamp, colour, depth or None)``."""
        while self._colors:
            stamp = self._colors[0][0]
            if not (flush or self._is_ready(stamp) or len(self._colors) > self.max_pending):
                return
            _, color = self._colors.popleft()
            yield stamp, color, self._match(stamp)

    def flush(self) -> Iterator[tuple[int, C, D | None]]:
        """Release every waiting colour item."""
        return self.ready(flush=True)

    def _match(self, stamp: int) -> D | None:
        tol = self.tolerance_ns
        while self._depths and self._depths[0][0] < stamp - tol:
            self._depths.popleft()
        best: tuple[int, D] | None = None
        for d in self._depths:
            gap = abs(d[0] - stamp)
            if gap <= tol and (best is None or gap < abs(best[0] - stamp)):
                best = d
        return None if best is None else best[1]
