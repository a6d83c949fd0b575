"""What the command modules share: argument types with clear messages, and the options and output helpers
of the one CLI convention (docs/cli.md): ``-o/--out``, ``--overwrite``, ``--json``, messages on stderr."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from parc.errors import ConfigError, SinkError

__all__ = [
    "add_json",
    "add_out",
    "add_overwrite",
    "message",
    "positive_float",
    "print_json",
    "probability",
    "refuse_existing",
    "seed_number",
    "shown",
    "text_encoding",
    "whole_number",
    "with_folder_lock",
]

#: Largest seed accepted (numpy's generators take any non-negative integer; 2**64 - 1 keeps seeds printable
#: and storable as unsigned 64-bit numbers in logs and bags).
MAX_SEED = 2**64 - 1


def shown(text: str, limit: int = 40) -> str:
    """``text`` quoted for a message, cut to ``limit`` characters (a 5,000-digit number is not echoed whole)."""
    return repr(text) if len(text) <= limit else repr(text[:limit]) + f"… ({len(text):,} characters)"


def _to_int(text: str, what: str) -> int:
    cleaned = text.strip().replace("_", "")
    if len(cleaned.lstrip("+-")) > 30:  # far beyond any count or seed, and below int()'s 4,300-digit limit
        raise argparse.ArgumentTypeError(f"expected {what}, found a {len(cleaned):,}-character number {shown(text)}")
    try:
        return int(cleaned)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected {what}, found {shown(text)}") from err


def _to_float(text: str, what: str) -> float:
    if len(text) > 60:
        raise argparse.ArgumentTypeError(f"expected {what}, found {shown(text)}")
    try:
        v = float(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected {what}, found {shown(text)}") from err
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected {what} (a finite number), found {text.strip()!r}")
    return v


#: Largest count an option takes unless it says otherwise (beyond it, sizes no longer fit memory or C integers).
MAX_COUNT = 10**9


def whole_number(minimum: int, maximum: int = MAX_COUNT) -> Callable[[str], int]:
    """A whole number in [``minimum``, ``maximum``] (``10_000`` accepted)."""

    def parse(text: str) -> int:
        v = _to_int(text, "a whole number")
        if v < minimum:
            raise argparse.ArgumentTypeError(f"expected a number >= {minimum}, found {v}")
        if v > maximum:
            raise argparse.ArgumentTypeError(f"expected a number <= {maximum:,}, found {v:,}")
        return v

    return parse


def seed_number(text: str) -> int:
    """A random seed: a whole number in [0, 2**64 - 1] (numpy's generators refuse negative seeds)."""
    v = _to_int(text, "a seed (a whole number >= 0)")
    if not 0 <= v <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"expected a seed in [0, 2**64 - 1], found {v}")
    return v


def positive_float(what: str) -> Callable[[str], float]:
    """A finite number > 0; ``what`` names it in the messages (e.g. "budget in milliseconds")."""

    def parse(text: str) -> float:
        v = _to_float(text, f"a {what}")
        if not v > 0:
            raise argparse.ArgumentTypeError(f"expected a positive {what}, found {v}")
        return v

    return parse


def probability(text: str) -> float:
    """A probability in [0, 1] (NaN refused)."""
    v = _to_float(text, "a probability")
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a probability in [0, 1], found {v}")
    return v


def text_encoding(text: str) -> str:
    """The name of a text encoding Python knows (``utf-8``, ``latin-1``, ``cp1252``, ``utf-16``…)."""
    import codecs

    try:
        info = codecs.lookup(text)
    except LookupError as err:
        raise argparse.ArgumentTypeError(
            f"expected a text encoding (utf-8, latin-1, cp1252, utf-16, …), found {shown(text)}"
        ) from err
    try:
        "a".encode(info.name)
    except (UnicodeError, TypeError, LookupError) as err:  # binary codecs such as "hex" or "zlib"
        raise argparse.ArgumentTypeError(f"expected a text encoding, found the codec {info.name!r}") from err
    return info.name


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


def with_folder_lock(
    func: Callable[[argparse.Namespace], int], folder: Callable[[argparse.Namespace], Path]
) -> Callable[[argparse.Namespace], int]:
    """``func`` holding the output lock of the folder it owns (``folder(args)``), so that two runs never write
    one report (``parc eval -o D``, ``parc bench … -o D``); a folder the lock created is removed when the run
    leaves it empty (a refused run)."""

    def run(args: argparse.Namespace) -> int:
        from parc.runtime import lock_outputs

        with lock_outputs(folders=[folder(args)], force=bool(getattr(args, "force", False))):
            return func(args)

    return run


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


def setting_items(items: Sequence[str], option: str) -> dict[str, Any]:
    """``KEY=VALUE`` items of a repeatable option (values read as YAML: :func:`parc.config.parse_setting`)."""
    from parc.config import parse_setting

    out: dict[str, Any] = {}
    for it in items:
        key, sep, value = it.partition("=")
        if not sep or not key:
            msg = f"{option}: expected KEY=VALUE, found {it!r}"
            raise ConfigError(msg)
        out[key.strip()] = parse_setting(value, where=f"{option} {key.strip()}")
    return out
