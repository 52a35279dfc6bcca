"""`kinetrack bench activity`: activity recognition on HAPT-format CSV (per-sample labels),
in-sample and leave-subjects-out.

Metrics (flat records {dataset, trial, method, metric, value, unit}; trial = user, fold or `all`
pooled over every labelled sample):
- accuracy: per-sample accuracy on the six activities (labels 1–6);
- transition_macro_f1: per-sample F1 of each postural transition (7–12), averaged;
- fold_score: (accuracy + transition_macro_f1) / 2 of a held-out fold, the selection score;
- with --as-thesis-device the data are reduced to the thesis device (labels follow the nearest
  original sample) and clip_fraction_{acc,gyr}_{x,y,z} are reported.

Two measures, both printed: `in-sample` is the shipped model on the subjects it was trained
on; `lso` (leave-subjects-out) is grouped k-fold by subject (--folds, default 7 folds of 3 users;
--folds 21 is leave-one-subject-out): each fold's forest is trained (the shipped recipe, full
rate + thesis-device windows) on the other users only and decoded with the shipped decoder;
per fold and per user, with the worst named. --select also runs every candidate forest and
decoder setting of `evaluation.activity_training` on the same folds and names the one the rule
there chooses (best worst fold). Labels come from the sequence decoder unless --no-viterbi.
Window features are cached in --cache-dir (they only change with the data or the core build)."""

from __future__ import annotations

import argparse
import json
import logging
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

from ..sim import thesis_device

N_FOLDS = 7
log = logging.getLogger(__name__)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--data",
        default=None,
        help="HAPT-format CSV or the folder holding hapt_train_subjects.csv.gz (default: <data dir>/hapt)",
    )
    p.add_argument("--out", required=True, help="JSON file for the records")
    thesis_device.add_argument(p)
    p.add_argument("--folds", type=int, default=N_FOLDS, help=f"subject folds (default {N_FOLDS}; 21 = LOSO)")
    p.add_argument("--no-cv", action="store_true", help="in-sample only (seconds instead of minutes)")
    p.add_argument("--select", action="store_true", help="also compare the candidate settings (minutes per forest)")
    p.add_argument("--model", default=None, help="model file instead of the shipped one (in-sample)")
    p.add_argument(
        "--no-viterbi",
        action="store_true",
        help="label each window by its averaged probabilities, without the transition model",
    )
    p.add_argument(
        "--cache-dir",
        default=str(Path(tempfile.gettempdir()) / "kinetrack-bench-activity"),
        help="where window features are cached (default: %(default)s)",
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
    decoder = {"viterbi": False} if args.no_viterbi else {}
    shipped_name = f"{at.FOREST_NAME}+{'argmax' if args.no_viterbi else 'shipped-decoder'}"
    sessions = read_hapt(data)
    users = sorted({s.user for s in sessions})
    cache = Path(args.cache_dir) if args.cache_dir else None
    ev = at.session_windows(sessions, "thesis-eval" if thesis else "full", cache)
    records = []

    def rec(trial, method, metric, value, unit="1", **extra):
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

    def decode_counts(model, held, decoders: dict) -> dict:
        """{decoder name: {user: counts}} for the held users' sessions."""
        out = {d: {} for d in decoders}
        for w in (w for w in ev if w.user in held):
            prob = model.predict_proba(w.X)
            for d, params in decoders.items():
                lab = ar.decode(w.time_s, w.centre_s, prob, model.classes, **params).label
                c = at.counts(w.true, lab)
                out[d][w.user] = out[d].get(w.user, 0) + c
        return out

    # In-sample: the shipped model on the users it was trained on.
    shipped = ar.load_model(args.model)
    ins = decode_counts(shipped, set(users), {"in-sample": decoder})["in-sample"]
    method = f"kinetrack-har-{shipped_name}-in-sample"
    for u in users:
        sc = at.score_counts(ins[u])
        rec(f"user{u:02d}", method, "accuracy", sc["accuracy"], n=sc["n_activity_samples"])
        rec(f"user{u:02d}", method, "transition_macro_f1", sc["transition_macro_f1"], n=sc["n_transition_samples"])
    pooled = at.score_counts(sum(ins.values()))
    rec("all", method, "accuracy", pooled["accuracy"], n=pooled["n_activity_samples"])
    rec("all", method, "transition_macro_f1", pooled["transition_macro_f1"], n=pooled["n_transition_samples"])
    print(
        f"in-sample (shipped model, trained on these {len(users)} users): accuracy {pooled['accuracy']:.4f}, "
        f"transition F1 {pooled['transition_macro_f1']:.4f}",
        flush=True,
    )

    if not args.no_cv:
        folds = at.folds(users, args.folds)
        train = at.session_windows(sessions, "full", cache) + at.session_windows(sessions, "thesis-train", cache)
        forests = at.FOREST_CANDIDATES if args.select else {at.FOREST_NAME: at.FOREST}
        decoders = {"shipped-decoder": decoder}
        if args.select:
            decoders |= {d: {**decoder, **p} for d, p in at.DECODER_CANDIDATES.items()}
        per_user: dict[str, dict] = {}
        for fname, setting in forests.items():
            for k, held in enumerate(folds):
                t0 = time.perf_counter()
                X, y = at.stack([r for r in train if r.user not in held])
                model = at.to_model(at.fit_forest(X, y, setting=setting))
                for d, cu in decode_counts(model, set(held), decoders).items():
                    per_user.setdefault(f"{fname}+{d}", {}).update(cu)
                print(
                    f"{fname}: fold {k + 1}/{len(folds)} (held out users {held}) {time.perf_counter() - t0:.0f} s",
                    flush=True,
                )
        fold_scores = {}
        for name, cu in per_user.items():
            method = f"kinetrack-har-{name}-lso{len(folds)}"
            fs = []
            for k, held in enumerate(folds):
                sc = at.score_counts(sum(cu[u] for u in held))
                f = at.fold_score(sc["accuracy"], sc["transition_macro_f1"])
                fs.append(f)
                users_s = "+".join(str(u) for u in held)
                rec(f"fold{k + 1}", method, "accuracy", sc["accuracy"], users=users_s)
                rec(f"fold{k + 1}", method, "transition_macro_f1", sc["transition_macro_f1"], users=users_s)
                rec(f"fold{k + 1}", method, "fold_score", f, users=users_s)
            fold_scores[name] = fs
            for u in users:
                sc = at.score_counts(cu[u])
                rec(f"user{u:02d}", method, "accuracy", sc["accuracy"], n=sc["n_activity_samples"])
                rec(
                    f"user{u:02d}",
                    method,
                    "transition_macro_f1",
                    sc["transition_macro_f1"],
                    n=sc["n_transition_samples"],
                )
            sc = at.score_counts(sum(cu.values()))
            rec("all", method, "accuracy", sc["accuracy"], n=sc["n_activity_samples"])
            rec("all", method, "transition_macro_f1", sc["transition_macro_f1"], n=sc["n_transition_samples"])
            rec("all", method, "mean_fold_score", float(np.mean(fs)))
            w = int(np.argmin(fs))
            rec("all", method, "worst_fold_score", fs[w], worst_fold=f"fold{w + 1}", users="+".join(map(str, folds[w])))
        _print_lso(per_user, fold_scores, folds, users, at, shipped_name=f"{at.FOREST_NAME}+shipped-decoder")
        if args.select:
            best = at.choose(fold_scores)
            rec("all", "selection", "chosen", best, unit="")
            print(f"chosen (best worst fold, ties within {at.TIE_S} by mean): {best}")
    if thesis:
        n = sum(w.clipped for w in ev)
        n_samples = sum(len(w.time_s) for w in ev)
        for i, (ch, ax) in enumerate((c, a) for c in ("acc", "gyr") for a in "xyz"):
            rec("all", "thesis-device", f"clip_fraction_{ch}_{ax}", float(n[i] / max(n_samples, 1)))
    rec("all", "run", "wall_s", time.perf_counter() - t_start, "s")
    rec("all", "run", "peak_rss_mb", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, "MB")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(records, indent=1))
    print(f"wrote {len(records)} records to {args.out}")
    return 0


def _print_lso(per_user, fold_scores, folds, users, at, shipped_name: str) -> None:
    """The leave-subjects-out table: per fold and per user for the shipped setting, one line per
    setting (pooled, mean and worst fold) when several were run."""
    cu = per_user[shipped_name]
    print(f"leave-subjects-out ({len(folds)} folds by subject), shipped setting {shipped_name}:")
    for k, held in enumerate(folds):
        sc = at.score_counts(sum(cu[u] for u in held))
        print(
            f"  fold {k + 1} users {held}: accuracy {sc['accuracy']:.4f}, transition F1 "
            f"{sc['transition_macro_f1']:.4f}, score {fold_scores[shipped_name][k]:.4f}"
        )
    per = {u: at.score_counts(cu[u]) for u in users}
    for u in users:
        print(f"  user {u:2d}: accuracy {per[u]['accuracy']:.4f}, transition F1 {per[u]['transition_macro_f1']:.4f}")
    w = int(np.argmin(fold_scores[shipped_name]))
    wa = min(users, key=lambda u: per[u]["accuracy"])
    wf = min(users, key=lambda u: per[u]["transition_macro_f1"])
    sc = at.score_counts(sum(cu.values()))
    print(
        f"  pooled: accuracy {sc['accuracy']:.4f}, transition F1 {sc['transition_macro_f1']:.4f}; worst fold "
        f"{w + 1} (users {folds[w]}); worst user accuracy {wa} ({per[wa]['accuracy']:.4f}), transition F1 {wf} "
        f"({per[wf]['transition_macro_f1']:.4f})"
    )
    if len(per_user) > 1:
        print(f"  {'setting':44s} {'acc':>6s} {'trF1':>6s} {'mean':>6s} {'worst':>6s} worst fold (acc, F1)")
        for name in sorted(per_user, key=lambda n: -min(fold_scores[n])):
            c = per_user[name]
            sc = at.score_counts(sum(c.values()))
            fs = fold_scores[name]
            k = int(np.argmin(fs))
            sk = at.score_counts(sum(c[u] for u in folds[k]))
            print(
                f"  {name:44s} {sc['accuracy']:.4f} {sc['transition_macro_f1']:.4f} {np.mean(fs):.4f} {fs[k]:.4f} "
                f"fold {k + 1} ({sk['accuracy']:.4f}, {sk['transition_macro_f1']:.4f})"
            )
