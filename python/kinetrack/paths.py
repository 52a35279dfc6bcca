"""Where the shared datasets are: `KINETRACK_DATA`, else `../shared/data` beside the project."""

from __future__ import annotations

import os
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parents[2]


def data_dir() -> Path:
    env = os.environ.get("KINETRACK_DATA")
    if env:
        return Path(env)
    return PROJECT_ROOT.parent / "shared" / "data"
