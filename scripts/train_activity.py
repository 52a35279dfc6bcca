#!/usr/bin/env python3
"""Train the shipped activity model from the HAPT training subjects
(../shared/data/hapt/hapt_train_subjects.csv.gz) and write python/kinetrack/models/activity.json.
Features come from the Rust core (one implementation). Windows of the full-rate data and of the
same data reduced to the thesis device (≈30 Hz irregular, ±1.7 g, ±150 °/s) are pooled.

    .venv/bin/python scripts/train_activity.py [--data FILE] [--out FILE]

The forest setting is `activity_training.FOREST` and the decoder's are the core's defaults, both
chosen by `kinetrack bench activity --select` (leave-subjects-out, best worst fold)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))

from kinetrack import _core, models  # noqa: E402
from kinetrack.analyse import activity_recognition as ar  # noqa: E402
from kinetrack.evaluation import activity_training as at  # noqa: E402
from kinetrack.io.import_hapt import read_hapt  # noqa: E402
from kinetrack.paths import data_dir  # noqa: E402

DECODER_KEYS = (
    "smooth_windows",
    "viterbi",
    "activity_mean_s",
    "transition_min_s",
    "transition_mean_s",
    "emission_floor",
)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=data_dir() / "hapt" / "hapt_train_subjects.csv.gz")
    ap.add_argument("--out", type=Path, default=models.model_path(ar.MODEL_NAME))
    ap.add_argument("--cache-dir", type=Path, default=None, help="window-feature cache (as bench activity's)")
    args = ap.parse_args()
    sessions = read_hapt(args.data)
    rows = at.session_windows(sessions, "full", args.cache_dir) + at.session_windows(
        sessions, "thesis-train", args.cache_dir
    )
    X, y = at.stack(rows)
    rf = at.fit_forest(X, y)
    decoder = {k: v for k, v in _core.activity_default_params().items() if k in DECODER_KEYS}
    meta = {
        "task": "activity recognition (HAPT activities 1-6 and postural transitions 7-12)",
        "training_data": f"UCI HAPT training subjects {sorted({s.user for s in sessions})} "
        "(full rate and thesis-device reduction)",
        "n_windows": int(len(y)),
        "setting": at.FOREST_NAME,
        "trainer": f"sklearn RandomForestClassifier({', '.join(f'{k}={v!r}' for k, v in at.FOREST.items())}, random_state=0)",
        "chosen_by": "kinetrack bench activity --select: best worst fold of 7 subject folds (docs/activity-recognition.md)",
        "decoder_defaults": decoder,
        "n_features": len(ar.FEATURE_NAMES),
    }
    models.write(models.export_forest(rf, ar.FEATURE_NAMES, meta), args.out)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.2f} MB, {len(y)} windows)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
