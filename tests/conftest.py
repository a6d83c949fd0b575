"""Shared fixtures: the read-only shared data folder (never copied into the project).

The asset registry (:mod:`parc.assets`) is pointed at the shared data folder as its mirror and at a temporary
cache, so that no test downloads anything or writes to the user's cache.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

from parc.datasets import shared_data_or_none


@pytest.fixture(scope="session")
def shared_data() -> Path:
    root = shared_data_or_none()
    if root is None:
        pytest.fail("../shared/data not found (set PARC_SHARED_DATA)")
    return root


def pytest_configure(config: pytest.Config) -> None:
    root = shared_data_or_none()
    if root is not None:
        os.environ.setdefault("PARC_ASSET_MIRROR", str(root))
    os.environ.setdefault("PARC_CACHE_DIR", tempfile.mkdtemp(prefix="parc-test-cache-"))
