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
    └── MissingExtraError(ParcError, ImportError)    an optional dependency is not installed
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
    """The exact recognizer's state space exceeds its configured bound."""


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
