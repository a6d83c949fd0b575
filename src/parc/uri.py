"""URI option strings, shared by sources and sinks: ``run.bag?color=/cam/rgb&tolerance_ms=30``.

``parse_options("a=1&b=x")`` gives ``{"a": 1, "b": "x"}``: values that look like an int, a float, a boolean
(``true/false``, ``yes/no``, ``on/off``) or ``none``/``null`` are parsed; everything else stays text. Dashes in
keys become underscores (``max-frames`` → ``max_frames``).
"""

from __future__ import annotations

from typing import Any
from urllib.parse import parse_qsl

__all__ = ["parse_options", "parse_value", "split_options"]


def parse_value(text: str) -> Any:
    """One query value: ``"3"`` → 3, ``"2.5"`` → 2.5, ``"true"`` → True, ``"none"`` → None, else the text."""
    low = text.lower()
    if low in ("true", "yes", "on"):
        return True
    if low in ("false", "no", "off"):
        return False
    if low in ("none", "null"):
        return None
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


def parse_options(query: str) -> dict[str, Any]:
    """``"a=1&b=x"`` → ``{"a": 1, "b": "x"}`` (ints, floats and booleans parsed).

    >>> parse_options("max-frames=3&color=/cam/rgb&keep=true")
    {'max_frames': 3, 'color': '/cam/rgb', 'keep': True}
    """
    return {k.replace("-", "_"): parse_value(v) for k, v in parse_qsl(query, keep_blank_values=True)}


def split_options(uri: str) -> tuple[str, dict[str, Any]]:
    """``"PATH?query"`` → ``("PATH", options)``; no ``?`` gives no options."""
    if "?" in uri:
        base, query = uri.split("?", 1)
        return base, parse_options(query)
    return uri, {}
