"""`kinetrack bench falls`: the fall detector on SisFall-layout folders (one folder per
subject, trials `<code>_<subject>_R<nn>.txt[.gz]`). Per subject the trials are concatenated
into one continuous stream and the detector runs over it, as it would on a patient.

Metrics (flat records {dataset, trial, method, metric, value, unit}; trial = subject, `all`
pooled, `elderly` pooled over SE subjects):
- sensitivity: fall trials with a fall alarm whose impact lies inside the trial / fall trials;
- false_alarms_per_hour: fall alarms inside ADL trials per hour of ADL;
- specificity: ADL trials without a fall alarm / ADL trials;
- with --as-thesis-device, clip_fraction_{acc,gyr}_{x,y,z}: what the ±1.7 g / ±150 °/s parts
  cannot capture.
Each subject's stream is first self-calibrated (six-position fit over its own static poses,
`analyse.falls.self_calibrate`): the detector takes calibrated samples.
Default: the shipped model. --cv: leave-one-subject-out — for each subject the model is
retrained on the other subjects, with its alarm threshold chosen by an inner leave-one-subject-
out on those subjects only (nothing of the tested subject is seen)."""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", default=None, help="SisFall-layout folder (default: <data dir>/sisfall)")
    p.add_argument("--out", required=True, help="JSON file for the records")
    p.add_argument("--as-thesis-device", action="store_true",
                   help="reduce the data to the thesis device (irregular ≈30 Hz, ±1.7 g, ±150 °/s)")
    p.add_argument("--cv", action="store_true", help="leave-one-subject-out retraining")
    p.add_argument("--model", default=None, help="model file instead of the shipped one")


def _ratio(num: int, den: int) -> float | None:
    return num / den if den else None


def records_for(dataset: str, trial: str, method: str, r: dict) -> list[dict]:
    out = []

    def rec(metric, value, unit, **extra):
        out.append({"dataset": dataset, "trial": trial, "method": method, "metric": metric,
                    "value": value, "unit": unit, **extra})

    if r["falls"]:
        rec("sensitivity", _ratio(r["falls_detected"], r["falls"]), "1", n=r["falls"])
    if r["adl_trials"]:
        rec("specificity", _ratio(r["adl_trials_clean"], r["adl_trials"]), "1", n=r["adl_trials"])
        rec("false_alarms_per_hour", r["false_alarms"] / r["adl_hours"], "1/h",
            false_alarms=r["false_alarms"], adl_hours=r["adl_hours"])
    return out


def pool(results: list[dict]) -> dict:
    keys = ("falls", "falls_detected", "adl_trials", "adl_trials_clean", "false_alarms", "adl_hours")
    return {k: sum(r[k] for r in results) for k in keys}


def run(args: argparse.Namespace) -> int:
    from ..analyse import falls
    from ..io.import_sisfall import read_subject, subjects
    from ..paths import data_dir

    t_start = time.perf_counter()
    data = Path(args.data) if args.data else data_dir() / "sisfall"
    thesis = bool(args.as_thesis_device)
    dataset = "sisfall-thesis-device" if thesis else "sisfall"
    method = "kinetrack-falls-rf" + ("-loso-cv" if args.cv else "")
    streams = []
    for f in subjects(data):
        st, cal = falls.self_calibrate(read_subject(f))
        streams.append(st)
        print(f"{st.subject}: " + (f"accelerometer self-calibrated from {cal['n_poses']} static poses "
                                   f"(|a| rms error {cal['initial_rms_m_s2']:.3f} -> {cal['residual_rms_m_s2']:.3f} m/s²)"
                                   if cal["calibrated"] else
                                   f"not self-calibrated (only {cal['n_poses']} static poses; used as read)"), flush=True)

    models_per_subject = {}
    if args.cv:
        cands = {}
        for st in streams:
            cands.update(falls.variant_candidates(st))
        for st in streams:
            train = {k: v for k, v in cands.items() if k[0] != st.subject}
            threshold = falls.choose_threshold(falls.loso_curve(train))
            rf = falls.fit_forest(*falls.stack(train, lambda k: True))
            models_per_subject[st.subject] = (falls.to_model(rf, {"alarm_probability": threshold}), threshold)
            print(f"{st.subject}: retrained without it, alarm threshold {threshold}", flush=True)
    else:
        shipped = falls.load_model(args.model)

    records, results, elderly = [], [], []
    for st in streams:
        model = models_per_subject[st.subject][0] if args.cv else shipped
        r = falls.evaluate_stream(st, model, as_thesis_device=thesis)
        results.append(r)
        if st.elderly:
            elderly.append(r)
        records += records_for(dataset, st.subject, method, r)
        if r["clip_fraction"]:
            for ch in ("acc", "gyr"):
                for ax, v in zip("xyz", r["clip_fraction"][ch]):
                    records.append({"dataset": dataset, "trial": st.subject, "method": method,
                                    "metric": f"clip_fraction_{ch}_{ax}", "value": v, "unit": "1"})
        sens = f"{r['falls_detected']}/{r['falls']}" if r["falls"] else "-"
        print(f"{st.subject}: falls detected {sens}, ADL trials clean {r['adl_trials_clean']}/{r['adl_trials']}, "
              f"false alarms {r['false_alarms']} in {r['adl_hours']:.2f} h"
              + (f"; missed {r['missed']}" if r["missed"] else "")
              + (f"; alarmed ADL {r['alarmed_adl']}" if r["alarmed_adl"] else ""), flush=True)
    records += records_for(dataset, "all", method, pool(results))
    if elderly:
        pe = pool(elderly)
        records += records_for(dataset, "elderly", method, pe)
        if not pe["falls"]:
            # Stated in the output rather than left out: the target asks for it.
            records.append({"dataset": dataset, "trial": "elderly", "method": method, "metric": "sensitivity",
                            "value": None, "unit": "1", "n": 0,
                            "note": "no elderly subject with falls in this data; cannot be measured"})
    wall = time.perf_counter() - t_start
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    records.append({"dataset": dataset, "trial": "all", "method": method, "metric": "wall_s", "value": wall, "unit": "s"})
    records.append({"dataset": dataset, "trial": "all", "method": method, "metric": "peak_rss_mb", "value": rss, "unit": "MB"})
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(records, indent=1))
    for rec in records:
        if rec["trial"] in ("all", "elderly"):
            value = "n/a" if rec["value"] is None else f"{rec['value']:.4f}"
            print(f"{rec['trial']:8s} {rec['metric']:22s} {value} {rec['unit']}" + (f"  ({rec['note']})" if "note" in rec else ""))
    if not any(st.elderly and st.is_fall.any() for st in streams):
        print("note: no elderly subject with falls in this data; elderly sensitivity cannot be measured here",
              file=sys.stderr)
    print(f"wrote {len(records)} records to {args.out}")
    return 0
