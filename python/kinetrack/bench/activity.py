"""`kinetrack bench activity`: activity recognition on HAPT-format CSV (per-sample labels).

Metrics (flat records {dataset, trial, method, metric, value, unit}; trial = user, `all` pooled
over every labelled sample):
- accuracy: per-sample accuracy on the six activities (labels 1–6);
- transition_macro_f1: per-sample F1 of each postural transition (7–12), averaged;
- with --as-thesis-device the data are reduced to the thesis device (labels follow the nearest
  original sample) and clip_fraction_{acc,gyr}_{x,y,z} are reported.
Default: the shipped model (trained on these subjects: an in-sample figure). --cv: subject-wise
cross-validation, 7 folds of 3 users; each fold's model is trained (same recipe as the shipped
one, full rate + thesis-device windows) on the other 18 users only. Labels come from the
sequence decoder (transition physics, `har_sequence.rs`) unless --no-viterbi."""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path

import numpy as np

from ..sim import thesis_device

N_FOLDS = 7


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--data",
        default=None,
        help="HAPT-format CSV or the folder holding hapt_train_subjects.csv.gz (default: <data dir>/hapt)",
    )
    p.add_argument("--out", required=True, help="JSON file for the records")
    thesis_device.add_argument(p)
    p.add_argument("--cv", action="store_true", help=f"subject-wise {N_FOLDS}-fold cross-validation")
    p.add_argument("--model", default=None, help="model file instead of the shipped one")
    p.add_argument(
        "--no-viterbi",
        action="store_true",
        help="label each window by its averaged probabilities, without the transition model",
    )


def run(args: argparse.Namespace) -> int:
    from ..analyse import activity_recognition as ar
    from ..evaluation import activity_training as at
    from ..io.import_hapt import read_hapt
    from ..paths import data_dir

    t_start = time.perf_counter()
    data = Path(args.data) if args.data else data_dir() / "hapt"
    if data.is_dir():  # the dataset folder: its per-sample CSV
        data = data / "hapt_train_subjects.csv.gz"
    thesis = bool(args.as_thesis_device)
    dataset = "hapt-thesis-device" if thesis else "hapt"
    method = "kinetrack-har-rf" + ("-argmax" if args.no_viterbi else "") + ("-subject-cv" if args.cv else "")
    sessions = read_hapt(data)
    users = sorted({s.user for s in sessions})

    model_of = {}
    if args.cv:
        full = at.training_windows(sessions)
        red = at.training_windows(sessions, as_thesis_device=True)
        folds = [users[i::N_FOLDS] for i in range(N_FOLDS)]
        for k, held in enumerate(folds):
            tr = [r for r in full + red if r[0] not in held]
            rf = at.fit_forest(np.vstack([r[1] for r in tr]), np.concatenate([r[2] for r in tr]))
            m = at.to_model(rf)
            for u in held:
                model_of[u] = m
            print(f"fold {k + 1}/{N_FOLDS}: held out users {held}", flush=True)
    else:
        shipped = ar.load_model(args.model)

    records, true_all, pred_all = [], [], []
    clip_n = {"acc": np.zeros(3), "gyr": np.zeros(3)}
    n_samples = 0

    def rec(trial, metric, value, unit, **extra):
        records.append(
            {
                "dataset": dataset,
                "trial": trial,
                "method": method,
                "metric": metric,
                "value": value,
                "unit": unit,
                **extra,
            }
        )

    for u in users:
        tu, pu = [], []
        for s in (s for s in sessions if s.user == u):
            if thesis:
                t, a, g, idx = thesis_device.reduce(s.time_s, s.acc_m_s2, s.gyr_rad_s, seed=s.session)
                true = s.label[idx]
                for ch, n in thesis_device.clipped_counts(a, g).items():
                    clip_n[ch] += n
                n_samples += len(t)
            else:
                t, g, a, true = s.time_s, s.gyr_rad_s, s.acc_m_s2, s.label
            res = ar.recognise_activities(
                t, a, g, model=model_of[u] if args.cv else shipped, viterbi=not args.no_viterbi
            )
            tu.append(true)
            pu.append(res.label)
        tu, pu = np.concatenate(tu), np.concatenate(pu)
        sc = at.score(tu, pu)
        rec(f"user{u:02d}", "accuracy", sc["accuracy"], "1", n=sc["n_activity_samples"])
        rec(f"user{u:02d}", "transition_macro_f1", sc["transition_macro_f1"], "1", n=sc["n_transition_samples"])
        print(
            f"user {u:2d}: accuracy {sc['accuracy']:.4f}, transition macro-F1 {sc['transition_macro_f1']:.4f}",
            flush=True,
        )
        true_all.append(tu)
        pred_all.append(pu)
    sc = at.score(np.concatenate(true_all), np.concatenate(pred_all))
    rec("all", "accuracy", sc["accuracy"], "1", n=sc["n_activity_samples"])
    rec("all", "transition_macro_f1", sc["transition_macro_f1"], "1", n=sc["n_transition_samples"])
    if thesis:
        for ch in ("acc", "gyr"):
            for ax, v in zip("xyz", clip_n[ch] / max(n_samples, 1)):
                rec("all", f"clip_fraction_{ch}_{ax}", float(v), "1")
    rec("all", "wall_s", time.perf_counter() - t_start, "s")
    rec("all", "peak_rss_mb", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, "MB")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(records, indent=1))
    for r in records:
        if r["trial"] == "all":
            print(f"all {r['metric']:22s} {r['value']:.4f} {r['unit']}")
    print(f"wrote {len(records)} records to {args.out}")
    return 0
