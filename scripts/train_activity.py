#!/usr/bin/env python3
"""Train the shipped activity model from the HAPT training subjects
(../shared/data/hapt/hapt_train_subjects.csv.gz) and write python/kinetrack/models/activity.json.
Features come from the Rust core (one implementation). Windows of the full-rate data and of the
same data reduced to the thesis device (≈30 Hz irregular, ±1.7 g, ±150 °/s) are pooled.

    .venv/bin/python scripts/train_activity.py [--data FILE] [--out FILE]

Measured performance (subject-wise CV): `kinetrack bench activity --cv`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))

from kinetrack import models  # noqa: E402
from kinetrack.analyse import activity_recognition as ar  # noqa: E402
from kinetrack.evaluation import activity_training as at  # noqa: E402
from kinetrack.io.import_hapt import read_hapt  # noqa: E402
from kinetrack.paths import data_dir  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=data_dir() / "hapt" / "hapt_train_subjects.csv.gz")
    ap.add_argument("--out", type=Path, default=models.model_path(ar.MODEL_NAME))
    args = ap.parse_args()
    sessions = read_hapt(args.data)
    rows = at.training_windows(sessions) + at.training_windows(sessions, as_thesis_device=True)
    X = np.vstack([r[1] for r in rows])
    y = np.concatenate([r[2] for r in rows])
    rf = at.fit_forest(X, y)
    meta = {
        "task": "activity recognition (HAPT activities 1-6 and postural transitions 7-12)",
        "training_data": f"UCI HAPT training subjects {sorted({s.user for s in sessions})} "
        "(full rate and thesis-device reduction)",
        "n_windows": int(len(y)),
        "trainer": f"sklearn RandomForestClassifier({', '.join(f'{k}={v}' for k, v in at.FOREST.items())}, random_state=0)",
        "n_features": len(ar.FEATURE_NAMES),
    }
    models.write(models.export_forest(rf, ar.FEATURE_NAMES, meta), args.out)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.2f} MB, {len(y)} windows)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
