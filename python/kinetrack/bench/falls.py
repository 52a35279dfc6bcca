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
The detector takes calibrated samples: each trial is calibrated with a six-position fit over the
static poses of the subject's OTHER trials (leave-one-trial-out, `evaluation.falls_training.calibrate_trials`),
on the samples of the fidelity under test (at full rate, or after the thesis-device reduction);
each subject's calibration report is a `trials_self_calibrated` record (value: fraction of its
trials calibrated; `calibration`: the report, per trial).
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

from ..errors import KinetrackError
from ..sim import thesis_device


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", default=None, help="SisFall-layout folder (default: <data dir>/sisfall)")
    p.add_argument("--out", required=True, help="JSON file for the records")
    thesis_device.add_argument(p)
    p.add_argument("--cv", action="store_true", help="leave-one-subject-out retraining")
    p.add_argument("--model", default=None, help="model file instead of the shipped one")
    p.add_argument(
        "--both-fidelities",
        action="store_true",
        help="evaluate at full rate and on the thesis device (with --cv: the same retrained models)",
    )
    p.add_argument(
        "--forest-seeds",
        default="0",
        help="with --cv: comma-separated forest seeds, each a full leave-one-subject-out run "
        "(records carry forest_seed; the summary gives min/max over seeds)",
    )


def _ratio(num: int, den: int) -> float | None:
    return num / den if den else None


def records_for(dataset: str, trial: str, method: str, r: dict) -> list[dict]:
    out = []

    def rec(metric, value, unit, **extra):
        out.append(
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

    if r["falls"]:
        rec("sensitivity", _ratio(r["falls_detected"], r["falls"]), "1", n=r["falls"])
    if r["adl_trials"]:
        rec("specificity", _ratio(r["adl_trials_clean"], r["adl_trials"]), "1", n=r["adl_trials"])
        rec(
            "false_alarms_per_hour",
            r["false_alarms"] / r["adl_hours"],
            "1/h",
            false_alarms=r["false_alarms"],
            adl_hours=r["adl_hours"],
        )
    return out


def pool(results: list[dict]) -> dict:
    keys = ("falls", "falls_detected", "adl_trials", "adl_trials_clean", "false_alarms", "adl_hours")
    return {k: sum(r[k] for r in results) for k in keys}


def calibration_record(dataset: str, method: str, cal: dict) -> dict:
    """A subject's self-calibration in the output: the fraction of its trials calibrated (each
    from the subject's other trials), with the full report (per trial: poses used, offset,
    scale; which trials were left as read)."""
    return {
        "dataset": dataset,
        "trial": cal["subject"],
        "method": method,
        "metric": "trials_self_calibrated",
        "value": cal["trials_calibrated"] / cal["trials"] if cal["trials"] else None,
        "unit": "1",
        "calibration": cal,
    }


def parse_seeds(text: str) -> list[int]:
    try:
        seeds = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise KinetrackError(f"--forest-seeds: expected comma-separated integers, got {text!r}") from None
    if not seeds:
        raise KinetrackError("--forest-seeds: give at least one seed")
    return seeds


def evaluate(
    streams,
    calibrated,
    models_for,
    thesis: bool,
    dataset: str,
    method: str,
    seed_field: dict,
    log_prefix: str,
    report_calibration: bool,
) -> tuple[list[dict], list[dict]]:
    """Records and per-subject results of one fidelity with the given models."""
    from ..evaluation import falls_training as ft

    records, results, elderly = [], [], []
    for st in streams:
        r = ft.evaluate_stream(st, models_for(st.subject), as_thesis_device=thesis, calibrated=calibrated[st.subject])
        results.append(r)
        if st.elderly:
            elderly.append(r)
        records += [dict(x, **seed_field) for x in records_for(dataset, st.subject, method, r)]
        if thesis and report_calibration:
            records.append(calibration_record(dataset, method, r["calibration"]))
            print(
                log_prefix + "  " + ft.describe_calibration(r["calibration"]) + " (on the thesis-device stream)",
                flush=True,
            )
        if r["clip_fraction"]:
            for ch in ("acc", "gyr"):
                for ax, v in zip("xyz", r["clip_fraction"][ch]):
                    records.append(
                        {
                            "dataset": dataset,
                            "trial": st.subject,
                            "method": method,
                            "metric": f"clip_fraction_{ch}_{ax}",
                            "value": v,
                            "unit": "1",
                            **seed_field,
                        }
                    )
        sens = f"{r['falls_detected']}/{r['falls']}" if r["falls"] else "-"
        print(
            f"{log_prefix}{st.subject}: falls detected {sens}, ADL trials clean {r['adl_trials_clean']}/{r['adl_trials']}, "
            f"false alarms {r['false_alarms']} in {r['adl_hours']:.2f} h"
            + (f"; missed {r['missed']}" if r["missed"] else "")
            + (f"; alarmed ADL {r['alarmed_adl']}" if r["alarmed_adl"] else ""),
            flush=True,
        )
    records += [dict(x, **seed_field) for x in records_for(dataset, "all", method, pool(results))]
    if elderly:
        pe = pool(elderly)
        records += [dict(x, **seed_field) for x in records_for(dataset, "elderly", method, pe)]
        if not pe["falls"]:
            # Stated in the output rather than left out: the target asks for it.
            records.append(
                {
                    "dataset": dataset,
                    "trial": "elderly",
                    "method": method,
                    "metric": "sensitivity",
                    "value": None,
                    "unit": "1",
                    "n": 0,
                    **seed_field,
                    "note": "no elderly subject with falls in this data; cannot be measured",
                }
            )
    return records, results


def run(args: argparse.Namespace) -> int:
    from ..analyse import falls
    from ..evaluation import falls_training as ft
    from ..io.import_sisfall import read_subject, subjects
    from ..paths import data_dir

    t_start = time.perf_counter()
    data = Path(args.data) if args.data else data_dir() / "sisfall"
    fidelities = [False, True] if args.both_fidelities else [bool(args.as_thesis_device)]
    seeds = parse_seeds(args.forest_seeds)
    if not args.cv and args.forest_seeds != "0":
        raise KinetrackError("--forest-seeds needs --cv (the shipped model has one seed)")
    method = "kinetrack-falls-rf" + ("-loso-cv" if args.cv else "")
    streams, calibrated, records = [], {}, []
    for f in subjects(data):
        st = read_subject(f)  # as read: each fidelity is calibrated on its own samples
        cal_st, cal = ft.self_calibrate(st)
        streams.append(st)
        calibrated[st.subject] = cal_st
        if False in fidelities:
            records.append(calibration_record("sisfall", method, cal))
        print(ft.describe_calibration(cal), flush=True)

    cands = {}
    if args.cv:
        for st in streams:
            cands.update(ft.variant_candidates(st, calibrated[st.subject]))
    else:
        shipped = falls.load_model(args.model)

    for seed in seeds:
        models_per_subject = {}
        if args.cv:
            for st in streams:
                train = {k: v for k, v in cands.items() if k[0] != st.subject}
                threshold = ft.choose_threshold(ft.loso_curve(train, seed=seed))
                rf = ft.fit_forest(*ft.stack(train, lambda k: True), seed=seed)
                models_per_subject[st.subject] = ft.to_model(rf, {"alarm_probability": threshold})
                print(
                    f"[forest seed {seed}] {st.subject}: retrained without it, alarm threshold {threshold}", flush=True
                )
        seed_field = {"forest_seed": seed} if args.cv else {}
        for thesis in fidelities:
            dataset = "sisfall-thesis-device" if thesis else "sisfall"
            prefix = f"[forest seed {seed}, {dataset}] " if args.cv else f"[{dataset}] "
            recs, _ = evaluate(
                streams,
                calibrated,
                (lambda s: models_per_subject[s]) if args.cv else (lambda s: shipped),
                thesis,
                dataset,
                method,
                seed_field,
                prefix,
                report_calibration=seed == seeds[0],
            )
            records += recs

    wall = time.perf_counter() - t_start
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    run_dataset = "sisfall-thesis-device" if fidelities == [True] else "sisfall"
    records.append(
        {"dataset": run_dataset, "trial": "all", "method": method, "metric": "wall_s", "value": wall, "unit": "s"}
    )
    records.append(
        {"dataset": run_dataset, "trial": "all", "method": method, "metric": "peak_rss_mb", "value": rss, "unit": "MB"}
    )
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(records, indent=1))
    for rec in records:
        if rec["trial"] in ("all", "elderly"):
            value = "n/a" if rec["value"] is None else f"{rec['value']:.4f}"
            head = f"{rec['dataset']:22s}" + (f" seed {rec['forest_seed']}" if "forest_seed" in rec else "")
            print(
                f"{head} {rec['trial']:8s} {rec['metric']:22s} {value} {rec['unit']}"
                + (f"  ({rec['note']})" if "note" in rec else "")
            )
    if args.cv and len(seeds) > 1:
        for dataset in sorted({r["dataset"] for r in records if "forest_seed" in r}):
            for metric in ("sensitivity", "false_alarms_per_hour"):
                vals = [
                    r["value"]
                    for r in records
                    if r.get("dataset") == dataset
                    and r["trial"] == "all"
                    and r["metric"] == metric
                    and "forest_seed" in r
                ]
                print(
                    f"{dataset:22s} seeds {','.join(map(str, seeds))} all {metric:22s} "
                    f"min {min(vals):.4f} max {max(vals):.4f} mean {sum(vals) / len(vals):.4f}"
                )
    if not any(st.elderly and st.is_fall.any() for st in streams):
        print(
            "note: no elderly subject with falls in this data; elderly sensitivity cannot be measured here",
            file=sys.stderr,
        )
    print(f"wrote {len(records)} records to {args.out}")
    return 0
