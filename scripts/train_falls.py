#!/usr/bin/env python3
"""Train the shipped fall model from SisFall (../shared/data/sisfall) and write
python/kinetrack/models/falls.json. Features come from the Rust detector (one implementation);
training data are every subject's concatenated stream at full fidelity AND reduced to the thesis
device (≈30 Hz irregular, ±1.7 g, ±150 °/s), so one model serves both. Each trial is calibrated
leave-one-trial-out (six-position fit over the static poses of the subject's other trials, on
the samples of that fidelity: `evaluation.falls_training.calibrate_trials`), exactly as the benchmark does.

    .venv/bin/python scripts/train_falls.py [--data DIR] [--out FILE]

The alarm threshold is fixed by principle before looking at any held-out subject: the operating
point on the pooled leave-one-subject-out curve of the training data where sensitivity first
reaches 0.97 (the issue's target), see MODEL_CARD.md. `kinetrack bench falls --cv` re-runs that
evaluation on streams."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))

from kinetrack import models  # noqa: E402
from kinetrack.analyse import falls  # noqa: E402
from kinetrack.evaluation import falls_training as ft  # noqa: E402
from kinetrack.io.import_sisfall import read_subject, subjects  # noqa: E402
from kinetrack.paths import data_dir  # noqa: E402


def build(data: Path) -> dict[tuple[str, bool], ft.SubjectCandidates]:
    out = {}
    for folder in subjects(data):
        stream = read_subject(folder)
        calibrated, cal = ft.self_calibrate(stream)
        print(ft.describe_calibration(cal), file=sys.stderr)
        for key, c in ft.variant_candidates(stream, calibrated).items():
            out[key] = c
            print(f"{key}: {len(c.label)} candidates, {int((c.label == 1).sum())} impacts", file=sys.stderr)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=data_dir() / "sisfall")
    ap.add_argument("--out", type=Path, default=models.model_path(falls.MODEL_NAME))
    args = ap.parse_args()
    cands = build(args.data)
    curve = ft.loso_curve(cands)
    threshold = ft.choose_threshold(curve)
    for th, sens, fa in curve:
        print(f"threshold {th:.3f}: CV sensitivity {sens:.3f}, false-alarm candidates {fa}", file=sys.stderr)
    print(f"chosen alarm_probability {threshold}", file=sys.stderr)
    X, y = ft.stack(cands, lambda k: True)
    rf = ft.fit_forest(X, y)
    meta = {
        "task": "fall detection (impact candidates on a continuous stream)",
        "training_data": "SisFall subjects "
        + ", ".join(sorted({k[0] for k in cands}))
        + " (full fidelity, thesis-device reduction, and the reduction at a random mounting)",
        "n_candidates": int(len(y)),
        "n_impacts": int(y.sum()),
        "alarm_probability": threshold,
        "loso_curve": [{"threshold": t, "sensitivity": s, "adl_false_alarm_candidates": f} for t, s, f in curve],
        "trainer": f"sklearn RandomForestClassifier(n_estimators={ft.N_TREES}, max_depth=10, min_samples_leaf=5, class_weight=balanced_subsample, random_state=0)",
        "preprocessing": "each trial's accelerometer calibrated leave-one-trial-out (evaluation.falls_training.calibrate_trials: six-position fit over the static poses of the subject's other trials, found on the samples of each fidelity after any thesis-device reduction; left as read when those are < 6 or degenerate: SE01, SE02)",
    }
    model = models.export_forest(rf, falls.FEATURE_NAMES, meta)
    models.write(model, args.out)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.2f} MB)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
