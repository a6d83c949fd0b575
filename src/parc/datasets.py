"""Locate the read-only shared data folder (``../shared/data`` beside the project).

The data is never copied into the project; tests, benchmarks and examples find it here. Set
``PARC_SHARED_DATA`` to point elsewhere.
"""

from __future__ import annotations

import os
from pathlib import Path

from parc.errors import SourceError

__all__ = ["shared_data", "shared_data_or_none"]


def shared_data_or_none() -> Path | None:
    """The shared data folder, or None when it cannot be found."""
    env = os.environ.get("PARC_SHARED_DATA")
    candidates = [Path(env)] if env else []
    here = Path(__file__).resolve()
    for parent in [Path.cwd(), *Path.cwd().parents, *here.parents]:
        candidates.append(parent / "shared" / "data")
        candidates.append(parent.parent / "shared" / "data")
    for c in candidates:
        if (c / "README.md").is_file():
            return c
    return None


def shared_data(*parts: str) -> Path:
    """Path of a file in the shared data folder; :class:`SourceError` if it is not there."""
    root = shared_data_or_none()
    if root is None:
        msg = "shared data folder not found: expected ../shared/data beside the project (or set PARC_SHARED_DATA)"
        raise SourceError(msg)
    path = root.joinpath(*parts)
    if not path.exists():
        msg = f"{path}: not found in the shared data folder"
        raise SourceError(msg)
    return path
