"""`kinetrack bench gait`: initial contacts, step count, cadence, stride length and walking speed
per bout on lower-back reference trials (kinetrack reference-trial HDF5, `placement == "lower_back"`), kinetrack's
detector side by side with the Mobilise-D pipeline's gait-sequence + initial-contact stages
(mobgap GsdIluz → IcdIonescu, as in MobilisedPipelineHealthy). Both are scored by the same
code (`kinetrack.evaluation.gait_scoring`). Records `{dataset, trial, method, metric, value,
unit}`; one `trial = "all"` record per method and metric pools all contacts / bouts. Stride
length and walking speed per reference bout, and the leave-subjects-out figures of the step
model's factor, come from `bench.gait_lengths` (records with `trial = "subject:<id>"`)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ..analyse import gait
from ..evaluation import gait_scoring as gait_eval
from ..paths import data_dir
from ..sim import thesis_device
from . import gait_ic_cv, gait_lengths


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", default=None, help="directory of reference trials (default: <data dir>/reference-trials)")
    p.add_argument("--out", required=True, help="JSON file for the records")
    thesis_device.add_argument(p)
    p.add_argument("--no-mobgap", action="store_true", help="skip the mobgap peer")
    p.add_argument(
        "--no-cv", action="store_true", help="skip the leave-subjects-out grid of the contact detector (≈ 1 min)"
    )


def load_trial(path: Path) -> dict | None:
    import h5py

    with h5py.File(path, "r") as h:
        if h.attrs.get("placement") != "lower_back" or "ref_ic_time_s" not in h:
            return None
        out = {
            k: h[k][()]
            for k in (
                "time_s",
                "acc_m_s2",
                "gyr_rad_s",
                "ref_ic_time_s",
                "ref_bout_start_s",
                "ref_bout_end_s",
                "ref_bout_cadence_spm",
            )
        }
        for k in ("ref_bout_stride_length_m", "ref_bout_speed_m_s"):
            if k in h:
                out[k] = h[k][()]
        for k in ("subject_height_m", "sensor_height_m"):
            out[k] = float(h.attrs[k]) if k in h.attrs else None
        out["dataset"] = str(h.attrs["dataset"])
        out["trial"] = str(h.attrs["trial"])
        # The participant: the trial name's first part (mobgap-lab: "ha001_test5_trial1").
        out["subject"] = out["trial"].split("_")[0]
        out["rate_hz"] = float(h.attrs["sampling_rate_hz"])
    return out


def kinetrack_quat(tr: dict) -> np.ndarray:
    """The kinetrack filter's orientation of a trial (what the analyzer gets by default)."""
    from ..estimate.orientation import estimate_orientation

    return np.asarray(estimate_orientation(tr["time_s"], tr["acc_m_s2"], tr["gyr_rad_s"])["quat"])


def kinetrack_ics(tr: dict, quat: np.ndarray | None = None) -> np.ndarray:
    idx = gait.initial_contacts(tr["time_s"], tr["acc_m_s2"], tr["gyr_rad_s"], quat)
    return tr["time_s"][idx]


def kinetrack_turns(tr: dict) -> int:
    """Turns (core `detect_turns`, El-Gohary thresholds) with the kinetrack filter's orientation."""
    from .. import _core
    from ..estimate.orientation import estimate_orientation

    q = estimate_orientation(tr["time_s"], tr["acc_m_s2"], tr["gyr_rad_s"])["quat"]
    return len(_core.detect_turns(tr["time_s"], tr["gyr_rad_s"], q)["start_s"])


def mobgap_turns(tr: dict) -> int:
    """mobgap's TdElGohary on the whole trial (nominal rate, body-frame vertical axis)."""
    import warnings

    _, fs, df = mobgap_frame(tr)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from mobgap.turning import TdElGohary

        return len(TdElGohary().detect(df, sampling_rate_hz=fs).turn_list_)


def mobgap_frame(tr: dict):
    """(time_s of the grid, rate_hz, mobgap body-frame DataFrame in m/s² and °/s) of a trial,
    on a uniform grid (`uniform_grid`)."""
    import warnings

    import pandas as pd

    t_grid, fs, acc, gyr = uniform_grid(tr)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from mobgap.utils.conversions import to_body_frame

        df = to_body_frame(
            pd.DataFrame(
                np.hstack([acc, np.rad2deg(gyr)]), columns=["acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z"]
            )
        )
    return t_grid, fs, df


def uniform_grid(tr: dict) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """(time_s, rate_hz, acc, gyr) on a uniform grid at the median sample interval, for peers
    that assume a fixed rate (mobgap). The reference trials already are uniform (returned as
    they are); the thesis device's irregular ≈30 Hz samples are interpolated linearly."""
    t = np.asarray(tr["time_s"], dtype=np.float64)
    dt = np.diff(t)
    med = float(np.median(dt))
    if np.all(np.abs(dt - med) <= 1e-3 * med):
        return t, float(tr["rate_hz"]), tr["acc_m_s2"], tr["gyr_rad_s"]
    tu, med, (acc, gyr) = thesis_device.uniform_grid(t, tr["acc_m_s2"], tr["gyr_rad_s"])
    return tu, 1.0 / med, acc, gyr


def mobgap_ics(tr: dict) -> np.ndarray:
    """mobgap's GSD + ICD on the samples (mobgap needs a fixed rate: irregular samples are
    put on a uniform grid first, `uniform_grid`)."""
    import warnings

    t_grid, fs, df = mobgap_frame(tr)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from mobgap.gait_sequences import GsdIluz
        from mobgap.initial_contacts import IcdIonescu
        from mobgap.pipeline import GsIterator

        gs = GsdIluz().detect(df, sampling_rate_hz=fs).gs_list_
        it = GsIterator()
        for (_, d), r in it.iterate(df, gs):
            r.ic_list = IcdIonescu().detect(d, sampling_rate_hz=fs).ic_list_
        ic = it.results_.ic_list
    if len(ic) == 0:
        return np.zeros(0)
    idx = np.clip(ic["ic"].to_numpy().astype(int), 0, len(t_grid) - 1)
    return np.sort(t_grid[idx])


def as_thesis_device(tr: dict) -> tuple[dict, dict]:
    t, a, g, _ = thesis_device.reduce(tr["time_s"], tr["acc_m_s2"], tr["gyr_rad_s"])
    qc = {
        f"clip_fraction_{ch}_{ax}": float(v) / len(t)
        for ch, n in thesis_device.clipped_counts(a, g).items()
        for ax, v in zip("xyz", n)
    }
    out = dict(tr, time_s=t, gyr_rad_s=g, acc_m_s2=a, rate_hz=thesis_device.NOMINAL_RATE_HZ)
    return out, qc


def score(method: str, dataset: str, trial: str, det: np.ndarray, tr: dict) -> list[dict]:
    ref = tr["ref_ic_time_s"]
    cad = gait_eval.cadence_errors_pct(det, tr["ref_bout_start_s"], tr["ref_bout_end_s"], tr["ref_bout_cadence_spm"])
    rec = lambda m, v, u: {
        "dataset": dataset,
        "trial": trial,
        "method": method,
        "metric": m,
        "value": float(v),
        "unit": u,
    }
    found = cad[np.isfinite(cad)]
    return [
        rec("ic_f1", gait_eval.ic_f1(det, ref), "1"),
        # Steps by the reference's definition (gait_eval: the contacts of the method's own
        # walking bouts without their terminal contact) ...
        rec("step_count_error_pct", gait_eval.step_count_error_pct(gait_eval.bout_steps_s(det), ref), "%"),
        # ... and every detected contact of the trial, for comparison.
        rec("step_count_error_raw_pct", gait_eval.step_count_error_pct(det, ref), "%"),
        rec("cadence_mare_pct", gait_eval.cadence_mare_pct(cad), "%"),
        # The same over the reference bouts in which the method found ≥ 3 contacts (how
        # Mobilise-D reports cadence: on matched bouts), and the fraction of bouts found.
        rec("cadence_mare_found_bouts_pct", float(np.mean(found)) if len(found) else float("nan"), "%"),
        rec("bouts_found_fraction", len(found) / len(cad), "1"),
    ]


def run(args: argparse.Namespace) -> int:
    folder = Path(args.data) if args.data else data_dir() / "reference-trials"
    trials = [t for t in (load_trial(p) for p in sorted(folder.glob("*.h5"))) if t is not None]
    if not trials:
        from ..errors import KinetrackError

        raise KinetrackError(f"no lower-back reference trials with initial contacts in {folder}")
    methods = {"kinetrack": kinetrack_ics}
    turn_methods = {"kinetrack": kinetrack_turns}
    if not args.no_mobgap:
        methods["mobgap-ionescu"] = mobgap_ics
        turn_methods["mobgap-ionescu"] = mobgap_turns
    suffix = "+thesis-device" if args.as_thesis_device else ""
    records: list[dict] = []
    pooled = {m: {"tp": 0, "n_det": 0, "n_ref": 0, "cad": []} for m in methods}
    dets: dict[str, list[np.ndarray]] = {m: [] for m in methods}
    quats: list[np.ndarray] = []
    run_trials: list[dict] = []
    for tr in trials:
        if args.as_thesis_device:
            tr, qc = as_thesis_device(tr)
            for k, v in qc.items():
                records.append(
                    {
                        "dataset": tr["dataset"],
                        "trial": tr["trial"],
                        "method": "qc",
                        "metric": k,
                        "value": v,
                        "unit": "1",
                    }
                )
        quats.append(kinetrack_quat(tr))
        run_trials.append(tr)
        for name, fn in methods.items():
            det = fn(tr, quats[-1]) if name == "kinetrack" else fn(tr)
            dets[name].append(det)
            m = name + suffix
            records += score(m, tr["dataset"], tr["trial"], det, tr)
            # Turns: no reference in the data; the count beside the peer's (TdElGohary).
            records.append(
                {
                    "dataset": tr["dataset"],
                    "trial": tr["trial"],
                    "method": m,
                    "metric": "n_turns",
                    "value": float(turn_methods[name](tr)),
                    "unit": "1",
                }
            )
            p = pooled[name]
            p["tp"] += gait_eval.match_count(det, tr["ref_ic_time_s"])
            p["n_det"] += len(det)
            p["n_ref"] += len(tr["ref_ic_time_s"])
            p["cad"] += list(
                gait_eval.cadence_errors_pct(
                    det, tr["ref_bout_start_s"], tr["ref_bout_end_s"], tr["ref_bout_cadence_spm"]
                )
            )
    dataset = trials[0]["dataset"] if len({t["dataset"] for t in trials}) == 1 else "mixed"
    for name, p in pooled.items():
        m = name + suffix
        per_trial = lambda k: [r["value"] for r in records if r["method"] == m and r["metric"] == k]
        per_trial_step = per_trial("step_count_error_pct")
        records += [
            {
                "dataset": dataset,
                "trial": "all",
                "method": m,
                "metric": "n_turns",
                "value": float(np.sum(per_trial("n_turns"))),
                "unit": "1",
            },
            {
                "dataset": dataset,
                "trial": "all",
                "method": m,
                "metric": "step_count_error_raw_pct",
                "value": float(np.mean(per_trial("step_count_error_raw_pct"))),
                "unit": "%",
            },
            {
                "dataset": dataset,
                "trial": "all",
                "method": m,
                "metric": "ic_f1",
                "value": 2.0 * p["tp"] / (p["n_det"] + p["n_ref"]),
                "unit": "1",
            },
            {
                "dataset": dataset,
                "trial": "all",
                "method": m,
                "metric": "step_count_error_pct",
                "value": float(np.mean(per_trial_step)),
                "unit": "%",
            },
            {
                "dataset": dataset,
                "trial": "all",
                "method": m,
                "metric": "cadence_mare_pct",
                "value": gait_eval.cadence_mare_pct(p["cad"]),
                "unit": "%",
            },
            {
                "dataset": dataset,
                "trial": "all",
                "method": m,
                "metric": "cadence_mare_found_bouts_pct",
                "value": float(np.mean([c for c in p["cad"] if np.isfinite(c)])),
                "unit": "%",
            },
            {
                "dataset": dataset,
                "trial": "all",
                "method": m,
                "metric": "bouts_found_fraction",
                "value": float(np.mean(np.isfinite(p["cad"]))),
                "unit": "1",
            },
        ]
    # The scoring rule's floor: the reference's own contacts scored as a method's (contact i to
    # i + 2 strides; the INDIP pairs strides by foot and drops some, which this cannot see).
    floor_pct = gait_eval.cadence_mare_pct(
        [
            c
            for tr in trials
            for c in gait_eval.cadence_errors_pct(
                tr["ref_ic_time_s"], tr["ref_bout_start_s"], tr["ref_bout_end_s"], tr["ref_bout_cadence_spm"]
            )
        ]
    )
    records.append(
        {
            "dataset": dataset,
            "trial": "all",
            "method": "reference-contacts",
            "metric": "cadence_mare_pct",
            "value": floor_pct,
            "unit": "%",
        }
    )
    length_recs = gait_lengths.length_records(run_trials, dets, quats, not args.no_mobgap, suffix)
    records += length_recs
    cv_recs = gait_ic_cv.per_subject_records(run_trials, dets, suffix)
    if not args.no_cv:
        # One detector setting for the full-rate sensor and the thesis device alike.
        full_q = [kinetrack_quat(t) for t in trials] if args.as_thesis_device else quats
        thesis = [as_thesis_device(t)[0] for t in trials]
        thesis_q = [kinetrack_quat(t) for t in thesis]
        cv_recs += gait_ic_cv.ic_cv_records({"full": (trials, full_q), "thesis-device": (thesis, thesis_q)})
        full_ics = [kinetrack_ics(t, q) for t, q in zip(trials, full_q)]
        thesis_ics = [kinetrack_ics(t, q) for t, q in zip(thesis, thesis_q)]
        cv_recs += gait_lengths.joint_k_records(
            {"full": (trials, full_ics, full_q), "thesis-device": (thesis, thesis_ics, thesis_q)}
        )
    records += cv_recs
    Path(args.out).write_text(json.dumps(records, indent=1))
    print(
        f"{'method':<30}{'trial':<22}{'ic_f1':>7}{'steps %':>9}{'raw %':>7}{'cad %':>7}{'cad found %':>12}{'bouts':>7}{'turns':>7}"
    )
    keys = sorted(
        {
            (r["method"], r["trial"])
            for r in records
            if r["metric"] == "ic_f1" and not r["trial"].startswith("subject:")
        },
        key=lambda k: (k[0], k[1] == "all", k[1]),
    )
    for m, t in keys:
        v = {r["metric"]: r["value"] for r in records if r["method"] == m and r["trial"] == t}
        print(
            f"{m:<30}{t:<22}{v['ic_f1']:>7.3f}{v['step_count_error_pct']:>9.1f}"
            f"{v['step_count_error_raw_pct']:>7.1f}{v['cadence_mare_pct']:>7.1f}"
            f"{v['cadence_mare_found_bouts_pct']:>12.1f}{v['bouts_found_fraction']:>7.2f}{v['n_turns']:>7.0f}"
        )
    print(f"scoring floor: the reference's own contacts give cadence MARE {floor_pct:.1f} % by this rule")
    gait_lengths.print_lengths(length_recs)
    gait_lengths.print_joint_k(cv_recs)
    gait_ic_cv.print_ic_cv(cv_recs)
    qc = [r for r in records if r["method"] == "qc"]
    if qc:
        # What the thesis hardware cannot capture: the fraction of samples at full scale.
        names = sorted({r["metric"] for r in qc})
        print("QC " + " ".join(f"{n.removeprefix('clip_fraction_'):>8}" for n in names) + "  (clipped fraction)")
        for t in sorted({r["trial"] for r in qc}):
            v = {r["metric"]: r["value"] for r in qc if r["trial"] == t}
            print(f"   {' '.join(f'{v[n]:>8.4f}' for n in names)}  {t}")
    return 0
