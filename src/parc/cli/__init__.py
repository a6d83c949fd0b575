"""The ``parc`` command line: ``parc demo | run | recognize | library … | bench … | sim``.

Each command lives in its own module of this package and exposes ``register(subparsers)``, which adds
its parser and sets ``func`` (called with the parsed arguments, returning an exit code).
Exit codes (docs/cli.md): 0 ok, 1 internal error (a bug), 2 bad input or an input/output the system refused
(any :class:`~parc.errors.ParcError`, an unreadable or unwritable path, a full disk), 130 interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import io
import os
import re
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

from parc import __version__
from parc.errors import ParcError, SinkError

# command modules, in the order `parc --help` lists them
COMMANDS = ("demo", "run", "recognize", "eval", "library", "sim", "bench", "models")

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
        importlib.import_module(f"parc.cli.{name}").register(sub)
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
    argv = list(sys.argv[1:] if argv is None else argv)
    for a in argv[: argv.index("--") if "--" in argv else len(argv)]:
        if re.fullmatch(r"--[\w-]+=--|-[a-zA-Z]--", a):  # argparse 3.11 would pass [] to the option, unchecked
            parser.error(f"argument {a[:-3] if a.endswith('=--') else a[:2]}: expected a value, found '--'")
    try:
        args = parser.parse_args(argv)
    except ParcError as err:  # an argument type that raised PARC's own error
        print(f"parc: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as err:  # an argument type that raised what argparse does not catch: never a traceback
        if os.environ.get("PARC_DEBUG"):
            raise
        print(f"parc: internal error while reading the arguments: {type(err).__name__}: {err}", file=sys.stderr)
        return EXIT_INTERNAL
    if not getattr(args, "command", None) or not hasattr(args, "func"):
        parser.print_help()
        return EXIT_BAD_INPUT
    for stream in (sys.stdout, sys.stderr):  # a symbol the terminal cannot encode is escaped, not a crash
        if isinstance(stream, io.TextIOWrapper):
            stream.reconfigure(errors="backslashreplace")
    with warnings.catch_warnings():  # restores the caller's warning state afterwards
        warnings.simplefilter("default")
        warnings.showwarning = _show_warning  # type: ignore[assignment]
        return _run(args)


class _GuardedStdout:
    """Standard output whose write errors (a full disk, an I/O error) become a :class:`SinkError` naming
    ``<stdout>``; everything else is the wrapped stream's."""

    def __init__(self, inner: TextIO) -> None:
        self.inner = inner
        self.failed = False

    def _refused(self, err: OSError) -> SinkError:
        self.failed = True
        return SinkError(f"<stdout>: cannot write the output ({err.strerror or err}); expected a writable output")

    def write(self, text: str) -> int:
        try:
            return self.inner.write(text)
        except BrokenPipeError:
            raise
        except OSError as err:
            raise self._refused(err) from err

    def flush(self) -> None:
        try:
            self.inner.flush()
        except BrokenPipeError:
            raise
        except OSError as err:
            raise self._refused(err) from err

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


def _run(args: argparse.Namespace) -> int:
    real = sys.stdout
    guarded = _GuardedStdout(real)
    sys.stdout = guarded  # type: ignore[assignment]
    try:
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # a full disk or a closed pipe shows here, not as a lost write at exit
        return code
    except ParcError as err:
        print(f"parc: error: {err}{_context(args, str(err))}", file=sys.stderr)
        if guarded.failed:
            _drop_stdout(real)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as err:  # Ctrl-C, or SIGTERM / SIGHUP (parc.runtime.StopRequested): 128 + n
        from parc.runtime import stop_exit_code

        print(f"parc: interrupted ({err or 'SIGINT'})", file=sys.stderr)
        return stop_exit_code(err)
    except BrokenPipeError:  # `parc … | head`: the reader has gone, which is not an error
        _drop_stdout(real)
        return EXIT_OK
    except OSError as err:  # the system refused a read or a write that no module reported: path and reason
        print(f"parc: error: {_os_problem(err)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as err:  # no raw traceback for users; PARC_DEBUG=1 shows it
        if os.environ.get("PARC_DEBUG"):
            raise
        print(
            f"parc: internal error: {type(err).__name__}: {err}\n"
            "  (this is a bug in PARC; rerun with PARC_DEBUG=1 for the traceback and report it)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL
    finally:
        if sys.stdout is guarded:  # type: ignore[comparison-overlap]
            sys.stdout = real


def _context(args: argparse.Namespace, text: str) -> str:
    """`` (in the configuration FILE)`` when a ``--config FILE`` value failed later, where only the value is
    known (``unknown example library 'x'``): the person learns which file to fix."""
    config = getattr(args, "config", None)
    if isinstance(config, Path) and str(config) not in text:
        return f" (in the configuration {config})"
    return ""


def _os_problem(err: OSError) -> str:
    """``path: reason`` for an OS error that no PARC module turned into a :class:`ParcError`."""
    reason = err.strerror or str(err) or type(err).__name__
    if err.filename is None:
        return f"the operating system refused an operation ({reason})"
    where = os.fsdecode(err.filename) if isinstance(err.filename, bytes | str) else str(err.filename)
    return f"{where}: {reason} (expected a path PARC may read or write)"


def _drop_stdout(stream: TextIO) -> None:
    """Point stdout's descriptor at /dev/null so that what is still buffered cannot fail again at exit."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, stream.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # not a real file (a test's capture): nothing to flush at exit
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
