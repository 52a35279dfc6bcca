"""Daily and per-person summaries of an `ActivityResult`, with a data dictionary (every column:
name, unit, definition). Days run from local midnight to local midnight: given the device
times of the local midnights (`midnights_s`, from the patient's clock — a DST day is 23 or
25 h), day k covers [midnights_s[k], midnights_s[k+1]); without them day k covers
[k·86400, (k+1)·86400) s of `time_s` plus `day_offset_s` (seconds after local midnight at
time_s = 0). Aggregation is bookkeeping; every per-sample algorithm ran in the core."""

from __future__ import annotations

import numpy as np

from .. import _core
from ..errors import KinetrackError
from .activity import BAND_NAMES, ENMO_EPOCH_S, POSTURE_EPOCH_S, ActivityResult

DAY_S = 86400.0
VALID_DAY_WEAR_H = 16.0  # GGIR's default valid-day rule

# name -> (unit, definition)
DICTIONARY: dict[str, tuple[str, str]] = {
    "day": ("1", "calendar day index from the start of the recording"),
    "day_length_h": ("h", "length of the local day (23 or 25 h on a daylight-saving change)"),
    "wear_h": (
        "h",
        "hours with samples not flagged non-wear (van Hees: 60-min windows, 2 of 3 axes SD < 13 mg and range < 50 mg)",
    ),
    "nonwear_h": ("h", "hours flagged non-wear"),
    "valid_day": ("bool", f"wear_h ≥ {VALID_DAY_WEAR_H} h (GGIR default)"),
    "enmo_mean_mg": ("mg", "mean ENMO (Euclidean norm minus 1 g, negatives 0) over worn 5-s epochs"),
    **{
        f"{b}_min": (
            "min",
            f"worn time with epoch ENMO in the {b} band (Hildebrand 2014 hip cut-points 47.4 / 69.1 / 258.7 mg)",
        )
        for b in BAND_NAMES
    },
    "mvpa_bouted_min": ("min", "time in MVPA bouts: ≥ 10 min with ≥ 80 % of epochs ≥ 69.1 mg (GGIR bout rule)"),
    "sedentary_bouts_30": ("1", "sedentary bouts: ≥ 30 min with ≥ 90 % of epochs < 47.4 mg"),
    "l5_mg": ("mg", "mean ENMO of the least active 5 h of the day (hourly means, sliding by 5-s epochs)"),
    "l5_start_h": ("h", "start of L5, hours after midnight"),
    "m10_mg": ("mg", "mean ENMO of the most active 10 h"),
    "m10_start_h": ("h", "start of M10, hours after midnight"),
    "night_enmo_mg": ("mg", "mean ENMO between 00:00 and 06:00 (worn epochs)"),
    "lying_h": ("h", "worn time lying (trunk ≥ 60° from upright)"),
    "sitting_h": ("h", "worn time sitting (trunk 12–60° from upright)"),
    "standing_h": ("h", "worn time standing still (upright, |acc| SD < 0.8 m/s² in the 1-s epoch)"),
    "upright_moving_h": ("h", "worn time upright and moving"),
    "transitions": ("1", "postural transitions between lying, sitting and upright held ≥ 3 s"),
    "sit_to_stand": ("1", "sit → upright transitions"),
    "sit_to_stand_duration_s_avg": (
        "s",
        "mean duration of sit → upright transitions (timed on a 0.25-s inclination grid)",
    ),
    "longest_inactive_upright_min": ("min", "longest run of standing still (upright, not moving), minutes"),
    "steps": ("1", "initial contacts detected (trunk sensor), including outside walking bouts"),
    "wb_steps": ("1", "steps in walking bouts (Mobilise-D: each bout's contacts without its terminal one)"),
    "wb_count": ("1", "walking bouts (Mobilise-D: ≥ 4 strides, breaks < 3 s)"),
    "wb_turns": (
        "1",
        "turns inside walking bouts (yaw rate about the vertical, El-Gohary / Mobilise-D: "
        "≥ 45°, 0.5–10 s, peak ≥ 15 °/s)",
    ),
    "turn_duration_avg_s": ("s", "mean duration of the turns inside walking bouts"),
    "turn_angle_avg_deg": ("°", "mean absolute angle of the turns inside walking bouts"),
    "wb_10_sum": ("1", "walking bouts longer than 10 s (Mobilise-D name)"),
    "wb_30_sum": ("1", "walking bouts longer than 30 s"),
    "walking_min": ("min", "total duration of walking bouts"),
    "cadence_all_avg": ("steps/min", "mean cadence over all walking bouts"),
    "cadence_30_avg": ("steps/min", "mean cadence of walking bouts longer than 30 s (Mobilise-D name)"),
    "cadence_30_p90": ("steps/min", "90th percentile of cadence over bouts longer than 30 s"),
    "stride_time_30_avg": ("s", "mean stride time of bouts longer than 30 s"),
    "step_time_cv_avg_pct": ("%", "mean within-bout coefficient of variation of step time"),
    "step_time_asymmetry_avg_pct": ("%", "mean within-bout |odd − even| step time / mean step time"),
    "walking_distance_m": (
        "m",
        "distance walked in walking bouts: sum of their step lengths (step-and-heading: "
        "inverted pendulum on the trunk's vertical excursion, Zijlstra & Hof 2003, factor 1.17; "
        "pendulum length = the sensor height, else 0.593 × body height, else 0.93 m — see the "
        "bouts' pendulum_length_assumed)",
    ),
    "ws_all_avg": ("m/s", "mean walking speed over all walking bouts (bout speed = its distance / its duration)"),
    "ws_1030_avg": ("m/s", "mean walking speed of walking bouts of 10–30 s (Mobilise-D name)"),
    "ws_30_avg": ("m/s", "mean walking speed of walking bouts longer than 30 s (Mobilise-D name)"),
    "ws_30_p90": ("m/s", "90th percentile of walking speed over bouts longer than 30 s (Mobilise-D name)"),
    "stride_length_all_avg": ("m", "mean stride length (twice the bout's mean step length) over all walking bouts"),
    "stride_length_30_avg": ("m", "mean stride length of walking bouts longer than 30 s (Mobilise-D strlen_30_avg)"),
    "steps_clipped": (
        "1",
        "steps in walking bouts whose samples reached the accelerometer's range (their "
        "vertical excursion, so their length, is cut; 0 when the range is not known)",
    ),
}

PERSON_DICTIONARY = {
    "n_days": ("1", "days with any samples"),
    "n_valid_days": ("1", "valid days (see valid_day)"),
    **{
        f"{k}_mean": (u, f"mean over valid days of {k}")
        for k, (u, _) in DICTIONARY.items()
        if k not in ("day", "valid_day", "day_length_h")
    },
}


def _hours(mask: np.ndarray, epoch_s: float) -> float:
    return float(np.count_nonzero(mask)) * epoch_s / 3600.0


def day_starts(r: ActivityResult, day_offset_s: float = 0.0, midnights_s=None) -> np.ndarray:
    """Device times of the local midnights covering the recording (the days' bounds)."""
    if midnights_s is not None:
        m = np.asarray(midnights_s, float)
        if len(m) < 2 or np.any(np.diff(m) <= 0):
            raise KinetrackError("midnights_s must be at least two increasing device times")
        return m
    t = np.concatenate([r.enmo["start_s"], r.posture["start_s"], [0.0]])
    k0, k1 = np.floor((t.min() + day_offset_s) / DAY_S), np.floor((t.max() + day_offset_s) / DAY_S)
    return np.arange(k0, k1 + 2) * DAY_S - day_offset_s


def daily_summary(r: ActivityResult, day_offset_s: float = 0.0, midnights_s=None) -> list[dict]:
    e, p, b = r.enmo, r.posture, r.bouts
    mids = day_starts(r, day_offset_s, midnights_s)
    # Day numbers keep the recording-clock numbering (k·86400 − offset) when no clock is given.
    base = 0 if midnights_s is not None else int(round((mids[0] + day_offset_s) / DAY_S))

    def which(t) -> np.ndarray:
        return np.searchsorted(mids, np.asarray(t, float), side="right") - 1 + base

    e_day, p_day, ic_day = which(e["start_s"]), which(p["start_s"]), which(r.ic_time_s)
    b_day, tr_day = which(b["start_s"]), which(r.transitions["start_s"])
    rows = []
    for d in np.unique(np.concatenate([e_day, p_day])):
        if not 0 <= d - base < len(mids) - 1:
            continue  # outside the given midnights
        day0 = mids[d - base]
        day_len = mids[d - base + 1] - day0
        row: dict = {"day": int(d), "day_length_h": float(day_len / 3600.0)}
        m = e_day == d
        worn = m & ~e["nonwear"]
        row["wear_h"] = _hours(worn, ENMO_EPOCH_S)
        row["nonwear_h"] = _hours(m & e["nonwear"], ENMO_EPOCH_S)
        row["valid_day"] = bool(row["wear_h"] >= VALID_DAY_WEAR_H)
        v = e["enmo_mg"][worn]
        row["enmo_mean_mg"] = float(v.mean()) if len(v) else float("nan")
        for k, name in enumerate(BAND_NAMES):
            row[f"{name}_min"] = float(np.count_nonzero(worn & (e["band"] == k))) * ENMO_EPOCH_S / 60.0
        # The day's epochs on a full grid (missing / non-wear = NaN) for bouts and L5/M10.
        n_ep = int(round(day_len / ENMO_EPOCH_S))
        grid = np.full(n_ep, np.nan)
        pos = np.floor((e["start_s"][worn] - day0) / ENMO_EPOCH_S + 1e-9).astype(int)
        ok = (pos >= 0) & (pos < n_ep)
        grid[pos[ok]] = v[ok]
        mv = _core.condition_bouts(np.nan_to_num(grid, nan=0.0) >= 69.1, ENMO_EPOCH_S, 600.0, 0.8)
        row["mvpa_bouted_min"] = float(sum(z - a + 1 for a, z in mv)) * ENMO_EPOCH_S / 60.0
        sed = np.isfinite(grid) & (grid < 47.4)
        row["sedentary_bouts_30"] = int(len(_core.condition_bouts(sed, ENMO_EPOCH_S, 1800.0, 0.9)))
        per_h = int(3600 / ENMO_EPOCH_S)
        lm5 = _core.least_most_active(grid, 5 * per_h)
        lm10 = _core.least_most_active(grid, 10 * per_h)
        row["l5_mg"] = lm5["least_mean"] if lm5 else float("nan")
        row["l5_start_h"] = lm5["least_start"] / per_h if lm5 else float("nan")
        row["m10_mg"] = lm10["most_mean"] if lm10 else float("nan")
        row["m10_start_h"] = lm10["most_start"] / per_h if lm10 else float("nan")
        night = grid[: 6 * per_h]
        row["night_enmo_mg"] = float(np.nanmean(night)) if np.isfinite(night).any() else float("nan")
        pm = (p_day == d) & ~p["nonwear"]
        for k, name in enumerate(("lying", "sitting", "standing", "upright_moving")):
            row[f"{name}_h"] = _hours(pm & (p["posture"] == k), POSTURE_EPOCH_S)
        tm = tr_day == d
        fr, to = r.transitions["from"][tm], r.transitions["to"][tm]
        dur = (r.transitions["end_s"] - r.transitions["start_s"])[tm]
        row["transitions"] = int(tm.sum())
        s2s = (fr == 1) & (to == 2)
        row["sit_to_stand"] = int(s2s.sum())
        row["sit_to_stand_duration_s_avg"] = float(dur[s2s].mean()) if s2s.any() else float("nan")
        row["longest_inactive_upright_min"] = (
            _longest_run(p["index"][pm], p["posture"][pm] == 2) * POSTURE_EPOCH_S / 60.0
        )
        row["steps"] = int(np.count_nonzero(ic_day == d))
        bm = b_day == d
        row["wb_steps"] = int(b["n_steps"][bm].sum())
        _turns(row, b, bm)
        dur_b = b["duration_s"][bm]
        cad = b["cadence_spm"][bm]
        row["wb_count"] = int(bm.sum())
        row["wb_10_sum"] = int(np.count_nonzero(dur_b > 10))
        row["wb_30_sum"] = int(np.count_nonzero(dur_b > 30))
        row["walking_min"] = float(dur_b.sum()) / 60.0
        nanmean = lambda x: float(np.mean(x)) if len(x) else float("nan")  # noqa: E731
        row["cadence_all_avg"] = nanmean(cad)
        row["cadence_30_avg"] = nanmean(cad[dur_b > 30])
        row["cadence_30_p90"] = float(np.percentile(cad[dur_b > 30], 90)) if np.any(dur_b > 30) else float("nan")
        row["stride_time_30_avg"] = nanmean(b["stride_time_mean_s"][bm][dur_b > 30])
        row["step_time_cv_avg_pct"] = nanmean(b["step_time_cv_pct"][bm])
        row["step_time_asymmetry_avg_pct"] = nanmean(b["step_time_asymmetry_pct"][bm])
        _walking_speed(row, b, bm, dur_b)
        rows.append(row)
    return rows


def _turns(row: dict, b: dict, bm: np.ndarray) -> None:
    """Turns inside the day's walking bouts (core `turns_per_bout`), means weighted by turn."""
    n = b["n_turns"][bm]
    row["wb_turns"] = int(n.sum())
    w = n > 0
    for col, name in (("turn_duration_avg_s", "turn_duration_mean_s"), ("turn_angle_avg_deg", "turn_angle_mean_deg")):
        row[col] = float(np.sum(b[name][bm][w] * n[w]) / n[w].sum()) if w.any() else float("nan")


def _mean(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(x.mean()) if len(x) else float("nan")


def _walking_speed(row: dict, b: dict, bm: np.ndarray, dur_b: np.ndarray) -> None:
    """Distance, speed and stride length of the day's bouts (`gait.bout_distance_speed`); a bout
    without step lengths (NaN) is left out of the means."""
    ws, sl, dist = b["walking_speed_m_s"][bm], b["stride_length_m"][bm], b["distance_m"][bm]
    long_, mid = dur_b > 30, (dur_b > 10) & (dur_b <= 30)
    # A day whose bouts have no step lengths walked an unknown distance, not 0 m.
    row["walking_distance_m"] = float(np.nansum(dist)) if np.isfinite(dist).any() else float("nan")
    row["steps_clipped"] = int(b["n_clipped_steps"][bm].sum())
    row["ws_all_avg"] = _mean(ws)
    row["ws_1030_avg"] = _mean(ws[mid])
    row["ws_30_avg"] = _mean(ws[long_])
    w30 = ws[long_][np.isfinite(ws[long_])]
    row["ws_30_p90"] = float(np.percentile(w30, 90)) if len(w30) else float("nan")
    row["stride_length_all_avg"] = _mean(sl)
    row["stride_length_30_avg"] = _mean(sl[long_])


def _longest_run(index: np.ndarray, flag: np.ndarray) -> int:
    best = run = 0
    prev = None
    for i, f in zip(index, flag):
        run = run + 1 if f and prev is not None and i == prev + 1 and run > 0 else (1 if f else 0)
        best = max(best, run)
        prev = i
    return best


def person_summary(days: list[dict]) -> dict:
    valid = [d for d in days if d["valid_day"]]
    out: dict = {"n_days": len(days), "n_valid_days": len(valid)}
    for k in DICTIONARY:
        if k in ("day", "valid_day", "day_length_h"):
            continue
        vals = np.array([d[k] for d in valid], dtype=float)
        out[f"{k}_mean"] = float(np.nanmean(vals)) if np.isfinite(vals).any() else float("nan")
    return out


def dictionary_rows() -> list[dict]:
    rows = [{"table": "daily", "name": k, "unit": u, "definition": d} for k, (u, d) in DICTIONARY.items()]
    rows += [{"table": "person", "name": k, "unit": u, "definition": d} for k, (u, d) in PERSON_DICTIONARY.items()]
    return rows


def write_tables(out_dir, days: list[dict], person: dict, extra: dict[str, list[dict]] | None = None) -> list[str]:
    """daily / person / data_dictionary as CSV and Parquet; returns the file names."""
    from pathlib import Path

    import pyarrow as pa
    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tables = {"daily": days, "person": [person], "data_dictionary": dictionary_rows(), **(extra or {})}
    names = []
    for name, rows in tables.items():
        if not rows:
            continue
        t = pa.Table.from_pylist(rows)
        pcsv.write_csv(t, out / f"{name}.csv")
        pq.write_table(t, out / f"{name}.parquet")
        names += [f"{name}.csv", f"{name}.parquet"]
    return names
