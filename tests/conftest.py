"""Shared test fixtures: the data directory, skipping dataset tests where it is absent."""

from __future__ import annotations

from pathlib import Path

import pytest

from kinetrack.paths import data_dir


@pytest.fixture(scope="session")
def data_root() -> Path:
    root = data_dir()
    if not root.is_dir():
        pytest.skip(f"data directory {root} not found (set KINETRACK_DATA)")
    return root
