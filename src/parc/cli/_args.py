"""What the command modules share: argument types with clear messages, and the options and output helpers
of the one CLI convention (docs/cli.md): ``-o/--out``, ``--overwrite``, ``--json``, messages on stderr."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from parc.errors import SinkError

__all__ = [
    "add_json",
    "add_out",
    "add_overwrite",
    "message",
    "positive_float",
    "print_json",
    "probability",
    "refuse_existing",
    "whole_number",
]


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


# -- the shared options of the convention (docs/cli.md) ------------------------------------------------
def add_out(
    p: argparse.ArgumentParser,
    help: str,
    *,
    required: bool = False,
    metavar: str = "PATH",
    aliases: tuple[str, ...] = (),
    **kw: Any,
) -> None:
    """``-o/--out PATH``: where the command writes (``aliases``: older spellings, e.g. ``--output``)."""
    p.add_argument("-o", "--out", *aliases, dest="out", type=Path, metavar=metavar, required=required, help=help, **kw)


def add_overwrite(p: argparse.ArgumentParser) -> None:
    """``--overwrite``: replace an output that already exists (refused otherwise)."""
    p.add_argument("--overwrite", action="store_true", help="replace the output if it already exists")


def add_json(p: argparse.ArgumentParser, help: str = "print the results as JSON on standard output") -> None:
    """``--json``: machine-readable results on stdout."""
    p.add_argument("--json", action="store_true", help=help)


def refuse_existing(path: Path, overwrite: bool, *, what: str = "output") -> None:
    """Exit 2 (a :class:`~parc.errors.SinkError`) when ``path`` exists — a file, or a folder that is not
    empty (PARC's own lock file aside, :mod:`parc.runtime`) — and ``--overwrite`` was not given."""
    if overwrite or not path.exists():
        return
    if path.is_dir() and not any(p.name != ".parc-lock" for p in path.iterdir()):
        return
    kind = "folder" if path.is_dir() else "file"
    msg = f"{path}: the {what} {kind} already exists (pass --overwrite to replace it)"
    raise SinkError(msg)


def message(text: str) -> None:
    """A message for the person at the terminal (``parc: …`` on stderr), never mixed with the data."""
    print(f"parc: {text}", file=sys.stderr)


def _plain(data: Any) -> Any:
    if isinstance(data, float) and not math.isfinite(data):
        return None  # NaN (e.g. a rate with nothing to count) is null in JSON
    if isinstance(data, dict):
        return {str(k): _plain(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [_plain(v) for v in data]
    return data


def print_json(data: Any) -> None:
    """``data`` as one line of strict JSON on stdout (NaN as null; paths and other objects as text)."""
    sys.stdout.write(json.dumps(_plain(data), ensure_ascii=False, default=str, allow_nan=False) + "\n")
