"""`kinetrack bench falls`: the fall detector on SisFall-layout folders (one folder per
subject, trials `<code>_<subject>_R<nn>.txt[.gz]`). Per subject the trials are concatenated
into one continuous stream and the detector runs over it, as it would on a patient.

Metrics (flat records {dataset, trial, method, metric, value, unit}; trial = subject, `all`
pooled, `young` (SA) and `older` (SE) pooled):
- sensitivity: fall trials with a fall alarm whose impact lies inside the trial / fall trials;
- false_alarms_per_hour: fall alarms inside ADL trials per hour of ADL (per subject: each
  subject's own; `worst_subject_false_alarms_per_hour` names the worst subject in `trial`);
- specificity: ADL trials without a fall alarm / ADL trials;
- false_alarms_by_activity: the false alarms counted by SisFall activity code (`by_code`);
- with --as-thesis-device, clip_fraction_{acc,gyr}_{x,y,z}: what the ±1.7 g / ±150 °/s parts
  cannot capture.
The detector takes calibrated samples: each trial is calibrated with a six-position fit over the
static poses of the subject's OTHER trials (leave-one-trial-out, `evaluation.falls_training.calibrate_trials`),
on the samples of the fidelity under test (at full rate, or after the thesis-device reduction);
each subject's calibration report is a `trials_self_calibrated` record.

Default: the shipped model (or --model FILE), run over each stream (with --cv only when
--model is given, so a CV run can print a model's in-sample figures next to it). Subjects named in the
model's training data are marked `in_sample` (their figures are a fit, not a test); the others
are pooled as `held_out`. --cv: nested leave-one-subject-out with --recipe (default: the
shipped model's recipe): per subject a forest trained on the other subjects, its threshold
chosen on inner folds of those subjects only (`evaluation.falls_cv`)."""

from __future__ import annotations

import argparse
import collections
import json
import logging
import re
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
    p.add_argument("--cv", action="store_true", help="nested leave-one-subject-out retraining")
    p.add_argument("--recipe", default=None, help="with --cv: training recipe (evaluation.falls_cv.RECIPES)")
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


def records_for(dataset: str, trial: str, method: str, r: dict, **extra) -> list[dict]:
    base = {"dataset": dataset, "trial": trial, "method": method, **extra}
    out = []
    if r["falls"]:
        out.append(
            dict(base, metric="sensitivity", value=_ratio(r["falls_detected"], r["falls"]), unit="1", n=r["falls"])
        )
    if r["adl_trials"]:
        out.append(
            dict(
                base,
                metric="specificity",
                value=_ratio(r["adl_trials_clean"], r["adl_trials"]),
                unit="1",
                n=r["adl_trials"],
            )
        )
        out.append(
            dict(
                base,
                metric="false_alarms_per_hour",
                value=r["false_alarms"] / r["adl_hours"],
                unit="1/h",
                false_alarms=r["false_alarms"],
                adl_hours=r["adl_hours"],
            )
        )
    return out


def pool(results: list[dict]) -> dict:
    keys = ("falls", "falls_detected", "adl_trials", "adl_trials_clean", "false_alarms", "adl_hours")
    return {k: sum(r[k] for r in results) for k in keys}


def calibration_record(dataset: str, method: str, cal: dict) -> dict:
    """A subject's self-calibration in the output: the fraction of its trials calibrated (each
    from the subject's other trials), with the full report."""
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


def training_subjects(model) -> set[str]:
    """Subjects a model was trained on, from its metadata (empty if it does not say)."""
    return set(re.findall(r"\bS[AE]\d\d\b", str((model.metadata or {}).get("training_data", ""))))


def summarise(
    dataset: str, method: str, per_subject: dict[str, dict], extra: dict, in_sample: set | None
) -> list[dict]:
    """Per-subject records, the pooled groups, the worst subject and the false alarms by
    activity; prints one table (subject lines, then the groups)."""
    records = []
    for s, r in per_subject.items():
        flag = {} if in_sample is None else {"in_sample": s in in_sample}
        records += records_for(dataset, s, method, r, **extra, **flag)
    groups = {
        "all": list(per_subject),
        "young": [s for s in per_subject if s.startswith("SA")],
        "older": [s for s in per_subject if s.startswith("SE")],
    }
    if in_sample is not None:
        groups["held_out"] = [s for s in per_subject if s not in in_sample]
        groups["in_sample"] = [s for s in per_subject if s in in_sample]
    for g, subs in groups.items():
        if subs:
            records += records_for(dataset, g, method, pool([per_subject[s] for s in subs]), **extra, subjects=subs)
    worst = max(per_subject, key=lambda s: per_subject[s]["false_alarms"] / max(per_subject[s]["adl_hours"], 1e-9))
    rw = per_subject[worst]
    records.append(
        dict(
            dataset=dataset,
            trial=worst,
            method=method,
            metric="worst_subject_false_alarms_per_hour",
            value=rw["false_alarms"] / rw["adl_hours"],
            unit="1/h",
            false_alarms=rw["false_alarms"],
            adl_hours=rw["adl_hours"],
            **extra,
        )
    )
    by_code = collections.Counter(
        (a["code"] if isinstance(a, dict) else a.split("_")[0])
        for r in per_subject.values()
        for a in r.get("false_alarm_list", r["alarmed_adl"])
    )
    records.append(
        dict(
            dataset=dataset,
            trial="all",
            method=method,
            metric="false_alarms_by_activity",
            value=int(sum(by_code.values())),
            unit="1",
            by_code=dict(by_code.most_common()),
            **extra,
        )
    )
    head = f"[{dataset}{', seed ' + str(extra['forest_seed']) if 'forest_seed' in extra else ''}]"
    print(f"{head} subject  group  in-sample  sensitivity  FA   ADL h  FA/h  threshold  alarmed ADL")
    for s, r in per_subject.items():
        sens = f"{r['falls_detected']}/{r['falls']}" if r["falls"] else "-"
        ins = "-" if in_sample is None else ("yes" if s in in_sample else "no")
        th = f"{r['threshold']:.3f}" if r.get("threshold") is not None else "-"
        print(
            f"{head} {s:7s}  {'young' if s.startswith('SA') else 'older':5s}  {ins:9s}  {sens:11s}  "
            f"{r['false_alarms']:3d}  {r['adl_hours']:.3f}  {r['false_alarms'] / r['adl_hours']:.2f}  {th:9s}  "
            f"{' '.join(r['alarmed_adl'])}",
            flush=True,
        )
    for g, subs in groups.items():
        if not subs:
            continue
        p = pool([per_subject[s] for s in subs])
        sens = f"{p['falls_detected']}/{p['falls']} = {p['falls_detected'] / p['falls']:.3f}" if p["falls"] else "n/a"
        print(
            f"{head} {g:9s} sensitivity {sens:18s} specificity {p['adl_trials_clean']}/{p['adl_trials']} "
            f"FA {p['false_alarms']} in {p['adl_hours']:.2f} h = {p['false_alarms'] / p['adl_hours']:.2f}/h"
        )
    if rw["false_alarms"]:
        print(
            f"{head} worst subject {worst}: {rw['false_alarms']} false alarms = {rw['false_alarms'] / rw['adl_hours']:.2f}/h"
        )
    else:
        print(f"{head} worst subject: none (no subject has a false alarm)")
    print(f"{head} false alarms by activity: {dict(by_code.most_common())}")
    return records


def _clip_records(dataset, subject, method, r):
    out = []
    for ch in ("acc", "gyr"):
        for ax, v in zip("xyz", r["clip_fraction"][ch]):
            out.append(
                {
                    "dataset": dataset,
                    "trial": subject,
                    "method": method,
                    "metric": f"clip_fraction_{ch}_{ax}",
                    "value": v,
                    "unit": "1",
                }
            )
    return out


def run(args: argparse.Namespace) -> int:
    from ..analyse import falls
    from ..evaluation import falls_cv
    from ..evaluation import falls_training as ft
    from ..io.import_sisfall import read_subject, subjects
    from ..paths import data_dir

    t_start = time.perf_counter()
    data = Path(args.data) if args.data else data_dir() / "sisfall"
    fidelities = [False, True] if args.both_fidelities else [bool(args.as_thesis_device)]
    seeds = parse_seeds(args.forest_seeds)
    if not args.cv and (args.forest_seeds != "0" or args.recipe):
        raise KinetrackError("--forest-seeds and --recipe need --cv (they are training choices)")
    rec = falls_cv.recipe(args.recipe or falls_cv.DEFAULT_RECIPE) if args.cv else None
    method = "kinetrack-falls-rf" + (f"-loso-cv-{rec.name}" if rec else "")
    streams, calibrated, records = [], {}, []
    for f in subjects(data):
        st = read_subject(f)  # as read: each fidelity is calibrated on its own samples
        cal_st, cal = ft.self_calibrate(st)
        streams.append(st)
        calibrated[st.subject] = cal_st
        if False in fidelities:
            records.append(calibration_record("sisfall", method, cal))
        print(ft.describe_calibration(cal), flush=True)
    if not streams:
        raise KinetrackError(f"{data}: no SisFall subject folders")

    if args.cv:
        log = logging.getLogger("kinetrack.evaluation.falls_cv")
        if not log.handlers:  # progress of the ~140 forest fits on stdout
            log.addHandler(logging.StreamHandler(sys.stdout))
            log.setLevel(logging.INFO)
        cands = {}
        for st in streams:
            cands.update(ft.variant_candidates(st, calibrated[st.subject]))
        for seed in seeds:
            cv = falls_cv.nested_loso(rec, cands, seed)
            for thesis in fidelities:
                variant = "thesis" if thesis else "full"
                dataset = "sisfall-thesis-device" if thesis else "sisfall"
                per = {
                    st.subject: falls_cv.score(
                        cands[(st.subject, variant)],
                        cv[st.subject]["probabilities"][variant],
                        cv[st.subject]["threshold"],
                    )
                    for st in streams
                }
                records += summarise(dataset, method, per, {"forest_seed": seed}, None)
                for s, r in per.items():
                    records.append(
                        dict(
                            dataset=dataset,
                            trial=s,
                            method=method,
                            metric="alarm_threshold",
                            value=r["threshold"],
                            unit="1",
                            forest_seed=seed,
                            false_alarm_list=r["false_alarm_list"],
                            missed=r["missed"],
                        )
                    )
    if not args.cv or args.model:  # in-sample figures of the shipped (or given) model beside the CV
        shipped = falls.load_model(args.model)
        model_method = "kinetrack-falls-rf"
        in_sample = training_subjects(shipped)
        for thesis in fidelities:
            dataset = "sisfall-thesis-device" if thesis else "sisfall"
            per = {}
            for st in streams:
                r = ft.evaluate_stream(st, shipped, as_thesis_device=thesis, calibrated=calibrated[st.subject])
                r["threshold"] = float(shipped.metadata.get("alarm_probability", 0.5))
                per[st.subject] = r
                if thesis:
                    records.append(calibration_record(dataset, model_method, r["calibration"]))
                if r["clip_fraction"]:
                    records += _clip_records(dataset, st.subject, model_method, r)
                records.append(
                    dict(
                        dataset=dataset,
                        trial=st.subject,
                        method=model_method,
                        metric="alarm_threshold",
                        value=r["threshold"],
                        unit="1",
                        alarmed_adl=r["alarmed_adl"],
                        missed=r["missed"],
                    )
                )
            records += summarise(dataset, model_method, per, {}, in_sample)

    wall = time.perf_counter() - t_start
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    run_dataset = "sisfall-thesis-device" if fidelities == [True] else "sisfall"
    for metric, value, unit in (("wall_s", wall, "s"), ("peak_rss_mb", rss, "MB")):
        records.append(
            {"dataset": run_dataset, "trial": "all", "method": method, "metric": metric, "value": value, "unit": unit}
        )
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(records, indent=1))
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
            "note: no older subject with falls in this data (SisFall's one, SE06, is held back): "
            "older adults' sensitivity cannot be measured here",
            file=sys.stderr,
        )
    print(f"wrote {len(records)} records to {args.out} ({wall:.0f} s)")
    return 0
