"""Shared test fixtures: the data directory, skipping dataset tests where it is absent."""

from __future__ import annotations

from pathlib import Path

import pytest

# Real PostgreSQL / NATS servers for the storage and scale-out tests (tests/engines.py).
from engines import nats_server, nats_url, postgres_server, postgres_url  # noqa: F401
from kinetrack.paths import data_dir


@pytest.fixture(scope="session")
def data_root() -> Path:
    root = data_dir()
    if not root.is_dir():
        pytest.skip(f"data directory {root} not found (set KINETRACK_DATA)")
    return root
