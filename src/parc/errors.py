"""PARC's exception tree.

Every error PARC raises on purpose derives from :class:`ParcError`; each child also inherits the
built-in exception it resembles, so ``except ValueError`` keeps working for callers who do not know PARC::

    ParcError(Exception)
    ├── PlanLibraryError(ParcError, ValueError)      a plan library is malformed (file:line / field path)
    ├── TraceError(ParcError, ValueError)            an observation trace file is malformed
    ├── RecognitionError(ParcError, RuntimeError)    a recognizer cannot work on this library or input
    │   └── StateSpaceTooLarge(RecognitionError)     the exact recognizer refuses a library
    ├── PerceptionError(ParcError, ValueError)       a frame, a detector or its model is unusable
    ├── SourceError(ParcError, OSError)              a camera, recording or folder cannot be read
    ├── SinkError(ParcError, OSError)                an output cannot be written
    ├── ConfigError(ParcError, ValueError)           a pipeline / benchmark configuration is wrong
    ├── AssetError(ParcError, OSError)               a model or data asset cannot be found or fetched
    ├── MissingExtraError(ParcError, ImportError)    an optional dependency is not installed
    └── OutputLockedError(ParcError, OSError)        another PARC run writes the same output
    (PlanLibraryError) └── LibraryFieldError         ... about one model field (``field``, ``detail``, ``symbols``)

Besides, :class:`StopRequested` (a ``KeyboardInterrupt``): SIGTERM or SIGHUP arrived, handled like Ctrl-C.

Every warning PARC issues derives from :class:`ParcWarning` (a ``UserWarning``), so
``warnings.simplefilter("ignore", ParcWarning)`` silences PARC and nothing else::

    ParcWarning(UserWarning)
    ├── OutputLockWarning       --force: an output another PARC run holds is written anyway
    ├── PlanLibraryWarning      a plan library problem that is not fatal (``field``, ``detail``, ``symbols``)
    ├── RecognitionWarning      a recognizer met input it can only work around
    ├── TruncatedLogWarning     an event log ends with a partial line (dropped)
    └── VideoCodecWarning       the annotated video falls back to MPEG-4 Part 2

>>> issubclass(LibraryFieldError, PlanLibraryError), issubclass(RecognitionWarning, ParcWarning)
(True, True)
"""

from __future__ import annotations


class ParcError(Exception):
    """Root of every error raised by PARC on purpose."""


class PlanLibraryError(ParcError, ValueError):
    """A plan library is malformed; the message names the file:line or field path."""


class TraceError(ParcError, ValueError):
    """An observation trace (JSON lines or plain symbols) is malformed."""


class RecognitionError(ParcError, RuntimeError):
    """A recognizer cannot work on this library or input."""


class StateSpaceTooLarge(RecognitionError):
    """The exact recognizer's state space exceeds its configured bound.

    ``lower_bound``: the lower bound on the reachable states that was computed from the grammar before refusing
    (:func:`parc.recognition.state_bound.state_lower_bound`), or None where none was (recursion, or no bound);
    ``recursive``: the state space is unbounded (a recursion reachable from a goal), not merely over the bound."""

    def __init__(self, *args: object, lower_bound: int | None = None, recursive: bool = False) -> None:
        super().__init__(*args)
        self.lower_bound = lower_bound
        self.recursive = recursive


class PerceptionError(ParcError, ValueError):
    """A frame, a detector or a model file is unusable."""


class SourceError(ParcError, OSError):
    """A camera, recording, folder or video cannot be read."""


class SinkError(ParcError, OSError):
    """An output (log, viewer, middleware) cannot be written."""


class ConfigError(ParcError, ValueError):
    """A pipeline or benchmark configuration is wrong."""


class AssetError(ParcError, OSError):
    """A model or data asset is unknown, missing offline, or fails its checksum; the message says how to fetch it."""


class MissingExtraError(ParcError, ImportError):
    """An optional dependency is missing; the message names the extra to install."""


class OutputLockedError(ParcError, OSError):
    """Another PARC run is writing into the same output (folder or file)."""


def _message(field: str | None, detail: str) -> str:
    return f"{field}: {detail}" if field else detail


class LibraryFieldError(PlanLibraryError):
    """A library model error about ``field`` (and/or ``symbols``); ``detail`` is the text after the field."""

    def __init__(self, field: str | None, detail: str, *, symbols: tuple[str, ...] = ()) -> None:
        super().__init__(_message(field, detail))
        self.field = field
        self.detail = detail
        self.symbols = symbols


class StopRequested(KeyboardInterrupt):
    """A stop signal (SIGTERM, SIGHUP) arrived; handled like Ctrl-C (:func:`parc.runtime.stop_signals`).
    ``signum``: the signal's number. Not a :class:`ParcError`: it ends a run, it is not bad input."""

    def __init__(self, signum: int) -> None:
        import signal

        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class ParcWarning(UserWarning):
    """Root of every warning PARC issues."""


class OutputLockWarning(ParcWarning):
    """``--force``: another PARC run holds the lock of an output, which is written anyway."""


class PlanLibraryWarning(ParcWarning):
    """A plan library problem that is not fatal (normalised probabilities, unreachable symbols)."""

    def __init__(self, detail: str, *, field: str | None = None, symbols: tuple[str, ...] = ()) -> None:
        super().__init__(_message(field, detail))
        self.field = field
        self.detail = detail
        self.symbols = symbols


class RecognitionWarning(ParcWarning):
    """A recognizer met input it can only work around (an unknown symbol, an impossible observation)."""


class TruncatedLogWarning(ParcWarning):
    """The event log ends with a partial line (the writer was killed mid-write); that line was dropped."""


class VideoCodecWarning(ParcWarning):
    """The annotated video is written as MPEG-4 Part 2 (``mp4v``): no H.264 encoder is available."""


def require(module: str, extra: str) -> object:
    """Import an optional dependency lazily, or raise :class:`MissingExtraError` naming the extra.

    >>> import math
    >>> require("math", "core") is math
    True
    """
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as err:
        msg = (
            f"this feature needs the optional module {module!r}, which is not installed: "
            f"install it with  pip install 'parc-robotics[{extra}]'"
        )
        raise MissingExtraError(msg) from err
