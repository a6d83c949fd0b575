"""Shared fixtures: the read-only shared data folder (never copied into the project)."""

from __future__ import annotations

from pathlib import Path

import pytest

from parc.datasets import shared_data_or_none


@pytest.fixture(scope="session")
def shared_data() -> Path:
    root = shared_data_or_none()
    if root is None:
        pytest.fail("../shared/data not found (set PARC_SHARED_DATA)")
    return root
