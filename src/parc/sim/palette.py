"""Colours of the simulated scene: one saturated marker hue per object class, a reserved hand hue.

Hues are OpenCV's (0–179, i.e. degrees / 2). Objects get hues 15 apart so that a marker detector with a
hue tolerance of ±7 separates them; the hand's band (around 150, magenta) is reserved. Objects whose name
is a colour (``blue``, ``red``, … — the experiment-2 coloured balls) get that colour.
Distractors are unsaturated (grey, beige, brown) so marker detection ignores them.
"""

from __future__ import annotations

import colorsys
import re
from collections.abc import Sequence

__all__ = [
    "DISTRACTOR_COLORS",
    "HAND_HUE",
    "NAMED_HUES",
    "OBJECT_HUES",
    "assign_hues",
    "hsv_to_bgr",
]

BGR = tuple[int, int, int]

HAND_HUE = 150
# hue order chosen so that the first few classes are far apart
OBJECT_HUES: tuple[int, ...] = (0, 60, 120, 30, 90, 15, 105, 45, 135, 75, 165)
NAMED_HUES: dict[str, int] = {
    "red": 0,
    "orange": 15,
    "yellow": 30,
    "lime": 45,
    "green": 60,
    "teal": 75,
    "cyan": 90,
    "azure": 105,
    "blue": 120,
    "violet": 135,
    "purple": 135,
    "pink": 165,
    "rose": 165,
}
DISTRACTOR_COLORS: tuple[BGR, ...] = ((150, 150, 150), (170, 200, 215), (40, 60, 90), (230, 230, 230), (70, 70, 70))


def hsv_to_bgr(h: float, s: float, v: float) -> BGR:
    """OpenCV-style HSV (h in 0..179, s and v in 0..255) to a BGR triple."""
    r, g, b = colorsys.hsv_to_rgb((h % 180) / 180.0, s / 255.0, v / 255.0)
    return round(b * 255), round(g * 255), round(r * 255)


def _colour_word(name: str) -> str | None:
    for word in re.split(r"[^a-z]+", name.lower()):
        if word in NAMED_HUES:
            return word
    return None


def assign_hues(names: Sequence[str]) -> dict[str, int]:
    """A distinct marker hue per object name (colour names keep their colour).

    >>> assign_hues(["blue", "mug", "red"])
    {'blue': 120, 'red': 0, 'mug': 60}
    """
    out: dict[str, int] = {}
    used: set[int] = set()
    for n in names:
        w = _colour_word(n)
        if w is not None and NAMED_HUES[w] not in used:
            out[n] = NAMED_HUES[w]
            used.add(NAMED_HUES[w])
    free = [h for h in OBJECT_HUES if h not in used]
    for n in names:
        if n in out:
            continue
        if free:
            out[n] = free.pop(0)
        else:  # more classes than well-separated hues: fill the gaps (detection gets harder)
            k = len(out)
            out[n] = (7 + 15 * k) % 180
            if abs(out[n] - HAND_HUE) < 10:
                out[n] = (out[n] + 20) % 180
        used.add(out[n])
    return out
