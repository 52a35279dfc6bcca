"""Stride length and walking speed per reference walking bout for `kinetrack bench gait`:
kinetrack's step model (core `nav::pdr` step lengths over the detected contacts, core
`bout_lengths` over each reference bout — the product's own per-bout code) beside the
Mobilise-D pipeline's (mobgap GsdIluz → IcdIonescu → CadFromIc → SlZijlstra (`ms_all`) →
WsNaive, per-second values averaged over the bout), and the leave-subjects-out calibration of
the step model's correction factor `K`.

Step lengths are linear in `K` (`K · 2√(2 l h − h²)`) and so are the per-bout distance, speed
and stride length, so each trial's bouts are measured once at `K = 1` and scaled."""

from __future__ import annotations

import numpy as np

from ..analyse import gait
from ..evaluation import gait_scoring as gait_eval

# Candidate correction factors: the pendulum model's published values are 1.25 (Zijlstra & Hof
# 2003) and 1.185 (Mobilise-D, all cohorts); a grid of 0.01 from 0.9 to 1.3 spans both.
K_GRID = np.round(np.arange(0.90, 1.3001, 0.01), 2)
# Pendulum-length sources the bench compares (what the person's metadata gives).
LENGTH_SOURCES = ("sensor_height", "body_height", "population_default")


def unit_k_bouts(tr: dict, ic_time_s: np.ndarray, quat: np.ndarray, source: str) -> dict[str, np.ndarray]:
    """Per reference bout at K = 1: `stride_length_m`, `walking_speed_m_s` (core
    `bout_lengths` over the reference bout's [start − tol, end + tol]; speed = that distance over
    the reference bout's duration) with the pendulum length from
    `source` (one of `LENGTH_SOURCES`, from the trial's metadata)."""
    sensor = tr.get("sensor_height_m") if source == "sensor_height" else None
    height = tr.get("subject_height_m") if source == "body_height" else None
    length_m, _ = gait.pendulum_length_m(sensor, height)
    steps = gait.step_lengths(tr["time_s"], tr["acc_m_s2"], quat, ic_time_s, length_m, k_factor=1.0)
    # The reference bout widened by the contact-matching tolerance, as cadence is scored: a
    # method's first / last contact may lie up to TOLERANCE_S outside the reference's.
    tol = gait_eval.TOLERANCE_S
    b = gait.bout_distance_speed({"start_s": tr["ref_bout_start_s"] - tol, "end_s": tr["ref_bout_end_s"] + tol}, steps)
    # Speed as the product defines it (distance over the bout's duration), over the reference
    # bout's own duration.
    dur = tr["ref_bout_end_s"] - tr["ref_bout_start_s"]
    return {"stride_length_m": np.asarray(b["stride_length_m"]), "walking_speed_m_s": np.asarray(b["distance_m"]) / dur}


def errors(tr: dict, bouts: dict[str, np.ndarray], k: float = 1.0) -> dict[str, float]:
    """Bout MAE of stride length and walking speed (bouts scaled by `k`), and the fraction of
    reference bouts measured."""
    sl, found = gait_eval.bout_mae(k * bouts["stride_length_m"], tr["ref_bout_stride_length_m"])
    ws, _ = gait_eval.bout_mae(k * bouts["walking_speed_m_s"], tr["ref_bout_speed_m_s"])
    return {"stride_length_mae_m": sl, "walking_speed_mae_m_s": ws, "length_bouts_found_fraction": found}


def subject_mae(trials: list[dict], bouts: list[dict], k: float, metric: str = "stride_length_mae_m") -> float:
    """Mean over a subject's bouts (all its trials pooled) of the absolute error at `k`."""
    key, ref = (
        ("stride_length_m", "ref_bout_stride_length_m")
        if metric == "stride_length_mae_m"
        else ("walking_speed_m_s", "ref_bout_speed_m_s")
    )
    est = np.concatenate([k * b[key] for b in bouts])
    r = np.concatenate([t[ref] for t in trials])
    return gait_eval.bout_mae(est, r)[0]


# Issue 16's goals, the scales that make a stride-length and a walking-speed error comparable
# when K is chosen (K moves both).
STRIDE_GOAL_M = 0.07
SPEED_GOAL_M_S = 0.05


def subject_score(trials: list[dict], bouts: list[dict], k: float) -> float:
    """The larger of the subject's stride-length and walking-speed MAE, each over its goal."""
    return max(
        subject_mae(trials, bouts, k) / STRIDE_GOAL_M,
        subject_mae(trials, bouts, k, "walking_speed_mae_m_s") / SPEED_GOAL_M_S,
    )


def choose_k(by_subject: dict[str, tuple[list[dict], list[dict]]], subjects: list[str]) -> float:
    """The K of `K_GRID` whose worst `subject_score` over `subjects` is least (minimax: the
    setting best on the worst subject; ties to the one nearest Mobilise-D's 1.185)."""
    worst = [max(subject_score(*by_subject[s], k) for s in subjects) for k in K_GRID]
    best = min(worst)
    cands = [k for k, w in zip(K_GRID, worst) if w <= best + 1e-12]
    return float(min(cands, key=lambda k: abs(k - 4.739 / 4)))


def leave_subjects_out(by_subject: dict[str, tuple[list[dict], list[dict]]]) -> dict[str, dict]:
    """Per subject: K chosen on the other subjects (`k_held_out`) and the subject's MAE at it,
    and K chosen on every subject including it (`k_in_sample`) with its MAE."""
    subjects = sorted(by_subject)
    k_all = choose_k(by_subject, subjects)
    out = {}
    for s in subjects:
        others = [o for o in subjects if o != s]
        k_out = choose_k(by_subject, others) if others else float("nan")
        out[s] = {
            "k_in_sample": k_all,
            "k_held_out": k_out,
            **{
                f"{m}_{tag}": subject_mae(*by_subject[s], k, m)
                for tag, k in (("in_sample", k_all), ("held_out", k_out))
                for m in ("stride_length_mae_m", "walking_speed_mae_m_s")
            },
        }
    return out


def mobgap_bouts(tr: dict) -> dict[str, np.ndarray]:
    """The Mobilise-D pipeline's stride length and walking speed per reference bout: per
    gait sequence (GsdIluz) IcdIonescu contacts → CadFromIc cadence and SlZijlstra stride length
    per second (Mobilise-D's all-cohort factor, the trial's sensor height) → WsNaive speed; the
    per-second values averaged over each reference bout."""
    import warnings

    from .gait import mobgap_frame

    t_grid, fs, df = mobgap_frame(tr)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from mobgap.cadence import CadFromIc
        from mobgap.gait_sequences import GsdIluz
        from mobgap.initial_contacts import IcdIonescu
        from mobgap.stride_length import SlZijlstra
        from mobgap.walking_speed import WsNaive

        sensor_m = tr.get("sensor_height_m") or gait.DEFAULT_SENSOR_HEIGHT_M
        gs = GsdIluz().detect(df, sampling_rate_hz=fs).gs_list_
        times, sls, wss = [], [], []
        for _, g in gs.iterrows():
            d = df.iloc[int(g["start"]) : int(g["end"])].reset_index(drop=True)
            ic = IcdIonescu().detect(d, sampling_rate_hz=fs).ic_list_
            if len(ic) < 3:
                continue
            try:
                cad = CadFromIc().calculate(d, initial_contacts=ic, sampling_rate_hz=fs).cadence_per_sec_
                sl = (
                    SlZijlstra(**SlZijlstra.PredefinedParameters.step_length_scaling_factor_ms_all)
                    .calculate(d, initial_contacts=ic, sensor_height_m=sensor_m, sampling_rate_hz=fs)
                    .stride_length_per_sec_
                )
                ws = (
                    WsNaive()
                    .calculate(
                        d, initial_contacts=ic, cadence_per_sec=cad, stride_length_per_sec=sl, sampling_rate_hz=fs
                    )
                    .walking_speed_per_sec_
                )
            except Exception:  # noqa: BLE001 - the peer refuses some short sequences; skip them
                continue
            idx = np.clip(int(g["start"]) + sl.index.to_numpy().astype(int), 0, len(t_grid) - 1)
            times.append(t_grid[idx])
            sls.append(sl["stride_length_m"].to_numpy())
            wss.append(ws["walking_speed_mps"].reindex(sl.index).to_numpy())
    cat = lambda xs: np.concatenate(xs) if xs else np.zeros(0)  # noqa: E731
    t, s, w = cat(times), cat(sls), cat(wss)
    return {
        "stride_length_m": gait_eval.per_bout_mean(t, s, tr["ref_bout_start_s"], tr["ref_bout_end_s"]),
        "walking_speed_m_s": gait_eval.per_bout_mean(t, w, tr["ref_bout_start_s"], tr["ref_bout_end_s"]),
    }


def shipped_k() -> float:
    """The product's correction factor (the core's `PdrParams` default)."""
    from .. import _core

    return float(_core.pdr_default_params()["k_factor"])


def _rec(dataset: str, trial: str, method: str, metric: str, value: float, unit: str) -> dict:
    return {"dataset": dataset, "trial": trial, "method": method, "metric": metric, "value": float(value), "unit": unit}


def length_records(
    trials: list[dict], ics: dict[str, list[np.ndarray]], quats: list[np.ndarray], with_mobgap: bool, suffix: str = ""
) -> list[dict]:
    """Records of stride-length / walking-speed bout MAE per trial, per subject
    (`trial = "subject:<id>"`) and pooled (`"all"`) for kinetrack (detected contacts, with the
    pendulum length from the sensor height, from the body height only, and from nothing:
    `kinetrack[body_height]`, `kinetrack[population_default]`), kinetrack on the reference
    contacts (`kinetrack@ref-ic`, the step model alone) and mobgap; plus the
    leave-subjects-out calibration of K (`k_in_sample`, `k_held_out` and the MAE at each)."""
    trials = [t for t in trials if "ref_bout_stride_length_m" in t and "ref_bout_speed_m_s" in t]
    if not trials:
        return []
    k0 = shipped_k()
    ds = trials[0]["dataset"] if len({t["dataset"] for t in trials}) == 1 else "mixed"
    per_method: dict[str, list[dict]] = {}
    for i, tr in enumerate(trials):
        per_method.setdefault("kinetrack", []).append(unit_k_bouts(tr, ics["kinetrack"][i], quats[i], "sensor_height"))
        per_method.setdefault("kinetrack@ref-ic", []).append(
            unit_k_bouts(tr, tr["ref_ic_time_s"], quats[i], "sensor_height")
        )
        for src in LENGTH_SOURCES[1:]:
            per_method.setdefault(f"kinetrack[{src}]", []).append(unit_k_bouts(tr, ics["kinetrack"][i], quats[i], src))
        if with_mobgap:
            per_method.setdefault("mobgap-ionescu", []).append(mobgap_bouts(tr))
    records: list[dict] = []
    subjects = sorted({t["subject"] for t in trials})
    for name, bouts in per_method.items():
        k = 1.0 if name.startswith("mobgap") else k0
        m = name + suffix
        for tr, b in zip(trials, bouts):
            for metric, v in errors(tr, b, k).items():
                records.append(
                    _rec(
                        tr["dataset"],
                        tr["trial"],
                        m,
                        metric,
                        v,
                        "1" if "fraction" in metric else "m" if "stride" in metric else "m/s",
                    )
                )
        for s in subjects + ["all"]:
            sel = [(t, b) for t, b in zip(trials, bouts) if s in ("all", t["subject"])]
            ts, bs = [t for t, _ in sel], [b for _, b in sel]
            tag = "all" if s == "all" else f"subject:{s}"
            records.append(_rec(ds, tag, m, "stride_length_mae_m", subject_mae(ts, bs, k), "m"))
            records.append(
                _rec(ds, tag, m, "walking_speed_mae_m_s", subject_mae(ts, bs, k, "walking_speed_mae_m_s"), "m/s")
            )
    # Leave-subjects-out: K chosen on the other subjects, scored on this one.
    for name in ("kinetrack", "kinetrack@ref-ic"):
        by_subject = {
            s: (
                [t for t in trials if t["subject"] == s],
                [b for t, b in zip(trials, per_method[name]) if t["subject"] == s],
            )
            for s in subjects
        }
        for s, v in leave_subjects_out(by_subject).items():
            for metric, val in v.items():
                unit = "1" if metric.startswith("k_") else "m/s" if "speed" in metric else "m"
                records.append(_rec(ds, f"subject:{s}", name + suffix, metric, val, unit))
    return records


def print_lengths(records: list[dict]) -> None:
    """Per subject and pooled: bout MAE at the shipped K, and the leave-subjects-out K and MAE."""
    rows = [r for r in records if r["trial"].startswith("subject:") or r["trial"] == "all"]
    if not rows:
        return
    print(
        f"\n{'stride length / walking speed per bout':<38}{'subject':<16}{'SL mae m':>9}{'WS mae m/s':>11}"
        f"{'K in':>7}{'SL in':>7}{'WS in':>7}{'K out':>7}{'SL out':>7}{'WS out':>7}"
    )
    keys = sorted({(r["method"], r["trial"]) for r in rows}, key=lambda k: (k[0], k[1] == "all", k[1]))
    for m, t in keys:
        v = {r["metric"]: r["value"] for r in rows if r["method"] == m and r["trial"] == t}
        cv = ""
        if "k_held_out" in v:
            cv = (
                f"{v['k_in_sample']:>7.2f}{v['stride_length_mae_m_in_sample']:>7.3f}{v['walking_speed_mae_m_s_in_sample']:>7.3f}"
                f"{v['k_held_out']:>7.2f}{v['stride_length_mae_m_held_out']:>7.3f}{v['walking_speed_mae_m_s_held_out']:>7.3f}"
            )
        print(
            f"{m:<38}{t.removeprefix('subject:'):<16}{v['stride_length_mae_m']:>9.3f}{v['walking_speed_mae_m_s']:>11.3f}{cv}"
        )
    print(
        "SL/WS mae: mean |error| over the reference bouts a method measured, at the shipped K; "
        "K in / out: K chosen on all subjects / on the other subjects (minimax) on this run's device alone, and the "
        "subject's MAE at it (the shipped K is the choice over both devices, below)"
    )


def joint_k_records(conditions: dict[str, tuple[list[dict], list[np.ndarray], list[np.ndarray]]]) -> list[dict]:
    """Leave-subjects-out choice of K over every device condition at once (`conditions`: name →
    (trials, kinetrack contacts per trial, orientations)): one K must serve the full-rate
    sensor and the thesis device alike, so the folds are subject × condition and a subject is
    held out on all conditions. Records `k_joint_in_sample` (chosen on every subject) and, per
    subject, `k_joint_held_out` with the subject's MAE per condition at it."""
    by: dict[tuple[str, str], tuple[list[dict], list[dict]]] = {}
    for c, (trials, ics, quats) in conditions.items():
        trials_ok = [i for i, t in enumerate(trials) if "ref_bout_stride_length_m" in t]
        for i in trials_ok:
            tr = trials[i]
            ts, bs = by.setdefault((c, tr["subject"]), ([], []))
            ts.append(tr)
            bs.append(unit_k_bouts(tr, ics[i], quats[i], "sensor_height"))
    if not by:
        return []
    keys = sorted(by)
    subjects = sorted({s for _, s in keys})
    ds = next(iter(by.values()))[0][0]["dataset"]
    out = [_rec(ds, "all", "kinetrack", "k_joint_in_sample", choose_k(by, keys), "1")]
    for s in subjects:
        train = [k for k in keys if k[1] != s]
        if not train:
            continue
        k = choose_k(by, train)
        out.append(_rec(ds, f"subject:{s}", "kinetrack", "k_joint_held_out", k, "1"))
        for c, s2 in keys:
            if s2 == s:
                m = "kinetrack" + ("" if c == "full" else f"+{c}")
                out.append(
                    _rec(ds, f"subject:{s}", m, "stride_length_mae_m_joint_held_out", subject_mae(*by[(c, s)], k), "m")
                )
                out.append(
                    _rec(
                        ds,
                        f"subject:{s}",
                        m,
                        "walking_speed_mae_m_s_joint_held_out",
                        subject_mae(*by[(c, s)], k, "walking_speed_mae_m_s"),
                        "m/s",
                    )
                )
    return out


def print_joint_k(records: list[dict]) -> None:
    rows = [r for r in records if "joint" in r["metric"]]
    if not rows:
        return
    k_all = next((r["value"] for r in rows if r["metric"] == "k_joint_in_sample"), float("nan"))
    print(f"\nK over full rate and thesis device together: chosen on all subjects {k_all:.2f}")
    for r in rows:
        if r["metric"] == "k_joint_held_out":
            print(f"  {r['trial'].removeprefix('subject:')}: K chosen on the other subjects {r['value']:.2f}")
    for m, t in sorted(
        {(r["method"], r["trial"]) for r in rows if r["metric"].endswith("_joint_held_out") and "mae" in r["metric"]}
    ):
        v = {r["metric"]: r["value"] for r in rows if r["method"] == m and r["trial"] == t}
        print(
            f"  {m:<36}{t.removeprefix('subject:'):<10} held out: SL {v['stride_length_mae_m_joint_held_out']:.3f} m"
            f"  WS {v['walking_speed_mae_m_s_joint_held_out']:.3f} m/s"
        )
