#!/usr/bin/env python3
"""Train the shipped fall model from SisFall (../shared/data/sisfall) and write
python/kinetrack/models/falls.json. Features come from the Rust detector (one implementation);
training data are every subject's concatenated stream at full fidelity AND reduced to the thesis
device (≈30 Hz irregular, ±1.7 g, ±150 °/s, and once more at a random mounting), so one model
serves both. Each trial is calibrated leave-one-trial-out (six-position fit over the static
poses of the subject's other trials, on the samples of that fidelity:
`evaluation.falls_training.calibrate_trials`), exactly as the benchmark does.

    .venv/bin/python scripts/train_falls.py [--data DIR] [--out FILE] [--recipe NAME]

The recipe (features, forest, threshold rule) is `evaluation.falls_cv.RECIPES[--recipe]`
(default: DEFAULT_RECIPE). The alarm threshold is chosen on the leave-one-subject-out
probabilities of all training subjects by the recipe's rule (worst fold: pooled sensitivity
≥ 0.97 and every subject with falls ≥ 0.90 on both fidelities, then the highest such threshold,
i.e. the fewest false alarms in every fold). `kinetrack bench falls --cv` re-runs that choice
nested, with each tested subject held out of it."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))

from kinetrack import models  # noqa: E402
from kinetrack.analyse import falls  # noqa: E402
from kinetrack.evaluation import falls_cv  # noqa: E402
from kinetrack.evaluation import falls_training as ft  # noqa: E402
from kinetrack.io.import_sisfall import read_subject, subjects  # noqa: E402
from kinetrack.paths import data_dir  # noqa: E402


def build(data: Path) -> dict:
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
    ap.add_argument("--recipe", default=falls_cv.DEFAULT_RECIPE)
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    rec = falls_cv.recipe(args.recipe)
    cands = build(args.data)
    probs = falls_cv.loso_probabilities(rec, cands)
    threshold = falls_cv.choose_threshold(cands, probs, rec.threshold_rule)
    curve = []
    for th in falls_cv.THRESHOLD_GRID:
        row = {"threshold": th}
        for v in falls_cv.EVAL_VARIANTS:
            rs = [falls_cv.score(c, probs[k], th) for k, c in cands.items() if k[1] == v]
            p = {f: sum(r[f] for r in rs) for f in ("falls", "falls_detected", "false_alarms", "adl_hours")}
            row[v] = {
                "sensitivity": round(p["falls_detected"] / p["falls"], 4),
                "worst_subject_sensitivity": round(min(r["falls_detected"] / r["falls"] for r in rs if r["falls"]), 4),
                "false_alarms_per_hour": round(p["false_alarms"] / p["adl_hours"], 3),
            }
        curve.append(row)
        print(f"threshold {th:.3f}: {row['full']} | thesis {row['thesis']}", file=sys.stderr)
    print(f"chosen alarm_probability {threshold}", file=sys.stderr)
    rf = falls_cv.fit(rec, cands, lambda k: True)
    n_cand = sum(int((c.label >= 0).sum()) for c in cands.values())
    meta = {
        "task": "fall detection (impact candidates on a continuous stream)",
        "training_data": "SisFall subjects "
        + ", ".join(sorted({k[0] for k in cands}))
        + " (full fidelity, thesis-device reduction, and the reduction at a random mounting)",
        "recipe": rec.name,
        "recipe_about": rec.about,
        "n_candidates": n_cand,
        "n_impacts": sum(int((c.label == 1).sum()) for c in cands.values()),
        "alarm_probability": threshold,
        "threshold_rule": rec.threshold_rule,
        "loso_curve": curve,
        "trainer": f"sklearn RandomForestClassifier(n_estimators={rec.n_trees}, max_depth={rec.max_depth}, "
        f"min_samples_leaf={rec.min_samples_leaf}, class_weight=balanced_subsample, random_state=0)",
        "preprocessing": "each trial's accelerometer calibrated leave-one-trial-out (evaluation.falls_training.calibrate_trials: six-position fit over the static poses of the subject's other trials, found on the samples of each fidelity after any thesis-device reduction; left as read when those are < 6 or degenerate)",
    }
    model = models.export_forest(rf, list(rec.features), meta)
    models.write(model, args.out)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.2f} MB)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
