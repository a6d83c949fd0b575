"""The ``parc`` command line: ``parc demo | run | recognize | library … | bench … | sim``.

Each command lives in its own module of this package and exposes ``register(subparsers)``, which adds
its parser and sets ``func`` (called with the parsed arguments, returning an exit code).
Exit codes: 0 ok, 1 internal error, 2 bad input (any :class:`~parc.errors.ParcError`), 130 interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings
from collections.abc import Sequence

from parc import __version__
from parc.errors import ParcError

# command modules, in the order `parc --help` lists them
COMMANDS = ("demo", "run", "recognize", "library", "sim", "bench", "models")

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="parc",
        description="PARC: plan and activity recognition for assistive robots "
        "(RGB-D frames in; activities, goal probabilities and next actions out).",
    )
    parser.add_argument("--version", action="version", version=f"parc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            mod = importlib.import_module(f"parc.cli.{name}")
        except ModuleNotFoundError as err:
            if err.name == f"parc.cli.{name}":
                continue  # command not built into this installation
            raise
        mod.register(sub)
    return parser


def _show_warning(
    message: warnings.WarningMessage | Warning | str,
    category: type[Warning],
    *_: object,
    **__: object,
) -> None:
    print(f"parc: warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``parc`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None) or not hasattr(args, "func"):
        parser.print_help()
        return EXIT_BAD_INPUT
    with warnings.catch_warnings():  # restores the caller's warning state afterwards
        warnings.simplefilter("default")
        warnings.showwarning = _show_warning  # type: ignore[assignment]
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    try:
        return int(args.func(args) or 0)
    except ParcError as err:
        print(f"parc: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("parc: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return EXIT_OK
    except Exception as err:  # no raw traceback for users; PARC_DEBUG=1 shows it
        if os.environ.get("PARC_DEBUG"):
            raise
        print(
            f"parc: internal error: {type(err).__name__}: {err}\n"
            "  (this is a bug in PARC; rerun with PARC_DEBUG=1 for the traceback and report it)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
