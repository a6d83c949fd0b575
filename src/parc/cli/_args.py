"""Argument types shared by the command modules (argparse ``type=`` callables with clear messages)."""

from __future__ import annotations

import argparse
from collections.abc import Callable

__all__ = ["positive_float", "probability", "whole_number"]


def whole_number(minimum: int) -> Callable[[str], int]:
    """A whole number >= ``minimum`` (``10_000`` accepted)."""

    def parse(text: str) -> int:
        try:
            v = int(text.replace("_", ""))
        except ValueError as err:
            raise argparse.ArgumentTypeError(f"expected a whole number, found {text!r}") from err
        if v < minimum:
            raise argparse.ArgumentTypeError(f"expected a number >= {minimum}, found {v}")
        return v

    return parse


def positive_float(what: str) -> Callable[[str], float]:
    """A number > 0; ``what`` names it in the messages (e.g. "budget in milliseconds")."""

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError as err:
            raise argparse.ArgumentTypeError(f"expected a {what}, found {text!r}") from err
        if not v > 0:
            raise argparse.ArgumentTypeError(f"expected a positive {what}, found {v}")
        return v

    return parse


def probability(text: str) -> float:
    """A probability in [0, 1]."""
    try:
        v = float(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected a probability, found {text!r}") from err
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a probability in [0, 1], found {v}")
    return v
