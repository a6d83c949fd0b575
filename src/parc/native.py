"""Native libraries' own output: MediaPipe, TensorFlow Lite and FFmpeg write log lines straight to file
descriptor 2, around Python's ``sys.stderr``. :func:`quiet_native_stderr` silences them where PARC knows they
are noise (a graph starting, an encoder being probed); ``PARC_NATIVE_LOGS=1`` keeps them.

This module is neutral: it imports nothing of PARC, and every part may use it.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator

__all__ = ["quiet_native_stderr"]


@contextlib.contextmanager
def quiet_native_stderr() -> Iterator[None]:
    """Send what native code writes to file descriptor 2 to /dev/null for the duration (Python's own
    ``sys.stderr`` is flushed first and restored after); a no-op with ``PARC_NATIVE_LOGS=1`` or when fd 2
    cannot be duplicated.

    >>> with quiet_native_stderr():
    ...     _ = os.write(2, b"native noise\\n")
    """
    if os.environ.get("PARC_NATIVE_LOGS"):
        yield
        return
    try:
        sys.stderr.flush()
        saved = os.dup(2)
        null = os.open(os.devnull, os.O_WRONLY)
    except OSError:
        yield
        return
    try:
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(null)
