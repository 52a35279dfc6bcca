"""What the report shows, computed from the analysis outputs: the headline figures with their
change against the patient's own baseline (the core's `ChangeDetector`), the day × hour
matrices, per-day timeline series on local hours, the nights and the rest-activity rhythm,
the tables with their precision. Plain data (dicts, lists, numbers); the templates and
`plots` draw it. Every string stays raw here: escaping is the template's job (autoescape)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ... import _core
from ...analyse import sleep as sleep_mod
from ...analyse.activity import ActivityResult
from ...analyse.summary import DICTIONARY, VALID_DAY_WEAR_H
from .localtime import Clock

# Headline figures: column, label, unit, decimals, direction of concern (-1 a fall, +1 a rise).
HEADLINE = (
    ("wear_h", "Wear time", "h/day", 1, -1),
    ("steps", "Steps", "steps/day", 0, -1),
    ("upright_h", "Time upright", "h/day", 1, -1),
    ("lying_h", "Time lying", "h/day", 1, +1),
    ("ws_all_avg", "Walking speed", "m/s", 2, -1),
    ("sleep_h", "Sleep", "h/night", 1, -1),
)
BEYOND_Z = 2.0  # |mean z| of the current days beyond which a change is outside normal variation
MIN_BASELINE_DAYS = 3
MAX_BASELINE_DAYS = 28
# The compact daily table (the full one is collapsed below it).
DAILY_COLUMNS = (
    ("wear_h", "Wear", "h"),
    ("steps", "Steps", ""),
    ("walking_min", "Walking", "min"),
    ("upright_h", "Upright", "h"),
    ("sitting_h", "Sitting", "h"),
    ("lying_h", "Lying", "h"),
    ("ws_all_avg", "Walking speed", "m/s"),
    ("sit_to_stand", "Sit-to-stand", ""),
    ("sleep_h", "Sleep", "h"),
)
EXTRA_DICTIONARY = {
    "upright_h": ("h", "standing_h + upright_moving_h"),
    "sleep_h": ("h", "total sleep of the night that ended on this day's morning (whole nights only)"),
    "date": ("local date", "the local calendar day (midnight to midnight in the stated zone)"),
}
DECIMALS_BY_UNIT = {"h": 1, "min": 0, "m/s": 2, "mg": 1, "%": 0, "s": 1, "m": 0, "steps/min": 0, "°": 0, "1": 0}


def fmt(v, decimals: int = 1, unit: str = "") -> str:
    """A number to the given decimals with thousands separators; '–' for missing."""
    if v is None or isinstance(v, str):
        return "–" if v is None else v
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    v = float(v)
    if not np.isfinite(v):
        return "–"
    text = f"{v:,.{decimals}f}"
    return f"{text} {unit}".strip() if unit else text


def fmt_col(name: str, v) -> str:
    unit = (DICTIONARY.get(name) or EXTRA_DICTIONARY.get(name) or ("", ""))[0]
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return f"{int(v):,}"
    return fmt(v, DECIMALS_BY_UNIT.get(unit, 2))


def local_hour(clock: Clock, t_s: np.ndarray) -> np.ndarray:
    """Wall-clock hour (0–23) of device seconds."""
    t_s = np.asarray(t_s, float)
    if not clock.known:
        return (np.floor((t_s + clock.day_offset_s) / 3600.0) % 24).astype(int)
    # Zone offsets are whole quarter hours: one lookup per quarter hour of UTC.
    utc0 = clock.start_utc.timestamp()
    key = np.floor((t_s + utc0) / 900.0).astype(np.int64)
    uniq, inv = np.unique(key, return_inverse=True)
    hours = np.array([clock.local(k * 900.0 - utc0).hour for k in uniq], dtype=int)
    return hours[inv]


@dataclass
class Period:
    midnights_s: np.ndarray  # bounds of the days, device seconds
    day_numbers: list[int]


def enrich_days(days: list[dict], clock: Clock, midnights_s: np.ndarray, nights: list[dict]) -> list[dict]:
    """Rows with date, upright_h and sleep_h added (copies)."""
    out = []
    for row in days:
        r = dict(row)
        k = int(row["day"])
        start = midnights_s[k] if 0 <= k < len(midnights_s) else np.nan
        r["date"] = clock.date(start + 3600.0) if np.isfinite(start) else f"day {k}"
        r["upright_h"] = float(row.get("standing_h", np.nan)) + float(row.get("upright_moving_h", np.nan))
        r["sleep_h"] = float("nan")
        for n in nights:
            if n["complete"] and np.isfinite(start) and start <= n["wake_s"] < start + 86400.0:
                r["sleep_h"] = n["total_sleep_s"] / 3600.0
        out.append(r)
    return out


def headline(days: list[dict], alerts: list[dict]) -> dict:
    """Key figures over the valid days, each against the patient's baseline: the first valid
    days (all but the last, at most 28) are the baseline, the rest the current period; the
    core's ChangeDetector standardises the current days (median, 1.4826·MAD) and runs its CUSUM."""
    valid = [d for d in days if d.get("valid_day")]
    n_valid = len(valid)
    b = min(MAX_BASELINE_DAYS, n_valid - 1)
    figures = []
    for col, label, unit, dec, direction in HEADLINE:
        vals = np.array([d.get(col, np.nan) for d in valid], float)
        item = {
            "key": col,
            "label": label,
            "unit": unit,
            "value": fmt(np.nanmean(vals) if np.isfinite(vals).any() else np.nan, dec),
        }
        item.update({"baseline": None, "change": None, "beyond": None, "z": None})
        if b >= MIN_BASELINE_DAYS and np.isfinite(vals[:b]).sum() >= MIN_BASELINE_DAYS and np.isfinite(vals[b:]).any():
            # The detector's baseline is its first `baseline_days` values: give it the
            # baseline days that have a value, then the current days (a missing baseline
            # value must not pull a current day into the baseline).
            base_vals = vals[:b][np.isfinite(vals[:b])]
            nb = len(base_vals)
            det = _core.ChangeDetector(direction=direction, baseline_days=nb).run(np.r_[base_vals, vals[b:]])
            z = det["z"][nb:]
            det = {"alarm": det["alarm"][nb:]}
            cur = float(np.nanmean(vals[b:]))
            base = float(np.nanmedian(vals[:b]))
            zm = float(np.nanmean(z)) if np.isfinite(z).any() else float("nan")
            item["value"] = fmt(cur, dec)
            item["baseline"] = fmt(base, dec)
            delta = cur - base
            if fmt(abs(delta), dec) == fmt(0.0, dec):
                delta = 0.0  # a change that rounds to nothing has no sign
            item["change"] = ("+" if delta > 0 else "−" if delta < 0 else "±") + fmt(abs(delta), dec)
            item["change_pct"] = (("+" if delta > 0 else "−") + fmt(abs(100.0 * delta / base), 0)) if base else "–"
            item["z"] = fmt(zm, 1)
            item["beyond"] = bool(det["alarm"].any() or (np.isfinite(zm) and abs(zm) >= BEYOND_Z))
            item["concern"] = bool(item["beyond"] and np.sign(delta) == direction)
        figures.append(item)
    n_urgent = sum(1 for a in alerts if a.get("severity") == "urgent")
    return {
        "figures": figures,
        "n_valid": n_valid,
        "n_days": len(days),
        "baseline_days": b if b >= MIN_BASELINE_DAYS else 0,
        "current_days": n_valid - b if b >= MIN_BASELINE_DAYS else 0,
        "n_alerts": len(alerts),
        "n_urgent": n_urgent,
        "sentences": _sentences(figures, n_valid, len(days), len(alerts), n_urgent, b),
    }


def _sentences(figures, n_valid, n_days, n_alerts, n_urgent, b) -> list[str]:
    s = [f"{n_valid} of {n_days} recorded days are valid (≥ {VALID_DAY_WEAR_H:.0f} h wear) and enter the averages."]
    if b >= MIN_BASELINE_DAYS:
        beyond = [f for f in figures if f["beyond"]]
        if beyond:
            parts = [f"{f['label'].lower()} {f['change']} {f['unit']} ({f['change_pct']} %)" for f in beyond]
            s.append(
                f"Against the baseline of the first {b} valid days, beyond normal variation: " + "; ".join(parts) + "."
            )
        else:
            s.append(f"No figure is beyond the normal variation of the baseline (first {b} valid days).")
    else:
        s.append(f"No baseline yet: a comparison needs at least {MIN_BASELINE_DAYS + 1} valid days.")
    s.append(f"{n_alerts} alert{'s' if n_alerts != 1 else ''}" + (f", {n_urgent} urgent." if n_urgent else "."))
    return s


def hour_matrix(days: list[dict], midnights_s: np.ndarray, clock: Clock, t_s, weights=None, mean=False):
    """day × wall-clock hour sums (or means) of events at `t_s` (e.g. steps at contact times)."""
    rows = np.full((len(days), 24), np.nan if mean else 0.0)
    t_s = np.asarray(t_s, float)
    if len(t_s) == 0:
        return rows
    w = np.ones(len(t_s)) if weights is None else np.asarray(weights, float)
    day = np.searchsorted(midnights_s, t_s, side="right") - 1
    hour = local_hour(clock, t_s)
    for i, row in enumerate(days):
        m = day == int(row["day"])
        s = np.bincount(hour[m], weights=w[m], minlength=24)
        if mean:
            n = np.bincount(hour[m], minlength=24)
            rows[i] = np.where(n > 0, s / np.maximum(n, 1), np.nan)
        else:
            rows[i] = s
    return rows


def worn_hours(result: ActivityResult, days, midnights_s, clock: Clock) -> np.ndarray:
    e = result.enmo
    worn = ~np.asarray(e["nonwear"], bool)
    return hour_matrix(days, midnights_s, clock, e["start_s"][worn], np.full(int(worn.sum()), 5.0 / 60.0))


def timeline(result: ActivityResult, t0: float, t1: float, clock: Clock, events, alerts) -> dict:
    """One day's series on hours after its local midnight: 1-min ENMO, posture per minute,
    non-wear and walking spans, events and alerts; tick labels on the local clock."""
    e, p, b = result.enmo, result.posture, result.bouts
    h = lambda t: (np.asarray(t, float) - t0) / 3600.0  # noqa: E731
    me = (e["start_s"] >= t0) & (e["start_s"] < t1)
    minute = np.floor((e["start_s"][me] - t0) / 60.0).astype(int)
    n_min = int(np.ceil((t1 - t0) / 60.0))
    s = np.bincount(minute, weights=np.where(e["nonwear"][me], 0.0, e["enmo_mg"][me]), minlength=n_min)
    n = np.bincount(minute, weights=(~e["nonwear"][me]).astype(float), minlength=n_min)
    enmo = np.where(n > 0, s / np.maximum(n, 1), np.nan)
    mp = (p["start_s"] >= t0) & (p["start_s"] < t1) & ~p["nonwear"]
    pm = np.floor((p["start_s"][mp] - t0) / 60.0).astype(int)
    post = np.full(n_min, np.nan)
    codes = np.asarray(p["posture"])[mp]
    for c in (0, 1, 2, 3):
        cnt = np.bincount(pm[codes == c], minlength=n_min)
        if c == 0:
            best = cnt
            post[cnt > 0] = 0
        else:
            better = cnt > best
            post[better] = c
            best = np.maximum(best, cnt)
    nonwear = _spans(e["start_s"][me], e["nonwear"][me], 5.0)
    ticks = np.arange(0.0, (t1 - t0) / 3600.0 + 1e-9, 2.0)
    marks = []
    for ev in events:
        ts = float(ev.get("time_s", np.nan))
        if t0 <= ts < t1:
            marks.append({"x": float(h(ts)), "text": str(ev.get("kind", "event")), "when": clock.hhmm(ts)})
    for a in alerts:
        ts = float(a.get("time_s", np.nan))
        if t0 <= ts < t1:
            marks.append({"x": float(h(ts)), "text": str(a.get("rule", "alert")), "when": clock.hhmm(ts)})
    # An event and the alert it raised name the same moment: one label.
    seen: set[tuple[str, str]] = set()
    marks = [m for m in marks if (m["text"], m["when"]) not in seen and not seen.add((m["text"], m["when"]))]
    walks = [(float(h(a)), float(h(z))) for a, z in zip(b["start_s"], b["end_s"]) if t0 <= a < t1]
    return {
        "x_h": (np.arange(n_min) / 60.0).round(4).tolist(),
        "enmo_mg": [None if not np.isfinite(v) else round(float(v), 1) for v in enmo],
        "posture": [None if not np.isfinite(v) else int(v) for v in post],
        "nonwear": [(float(h(a)), float(h(z))) for a, z in nonwear],
        "walks": walks,
        "marks": marks,
        "tickvals": ticks.tolist(),
        "ticktext": [clock.hhmm(t0 + 3600.0 * v) for v in ticks],
        "length_h": (t1 - t0) / 3600.0,
    }


def _spans(t: np.ndarray, flag: np.ndarray, epoch_s: float) -> list[tuple[float, float]]:
    out = []
    idx = np.flatnonzero(flag)
    if len(idx) == 0:
        return out
    cut = np.flatnonzero(np.diff(t[idx]) > 1.5 * epoch_s)
    starts = np.r_[0, cut + 1]
    ends = np.r_[cut, len(idx) - 1]
    for a, z in zip(starts, ends):
        out.append((float(t[idx[a]]), float(t[idx[z]] + epoch_s)))
    return out


def sleep_of(
    epochs: dict | None, result: ActivityResult, clock: Clock, placement: str | None
) -> tuple[list[dict], dict]:
    """Nights (noon-to-noon local windows) from the sleep epochs (`analyse.sleep.SleepEpochs`)
    and the rest-activity rhythm of hourly ENMO (from local midnight; an hour counts when at
    least 2/3 of it was worn)."""
    e = result.enmo
    if len(e["start_s"]) == 0:
        return [], {k: float("nan") for k in sleep_mod.RHYTHM_DICTIONARY}
    t0, t1 = float(np.min(e["start_s"])), float(np.max(e["start_s"])) + 5.0
    nights: list[dict] = []
    if epochs is not None and len(epochs["index"]):
        noons = clock.noons(t0, t1)
        nights = sleep_mod.nights_from_epochs(
            epochs, list(zip(noons[:-1], noons[1:])), posture=result.posture, placement=placement
        )
        for n in nights:
            n["bedtime"] = clock.stamp(n["bedtime_s"])
            n["wake"] = clock.stamp(n["wake_s"])
    mids = clock.midnights(t0, t1)
    hour = np.floor((e["start_s"] - mids[0]) / 3600.0).astype(int)
    worn = ~np.asarray(e["nonwear"], bool)
    n_h = int(np.ceil((t1 - mids[0]) / 3600.0)) + 1
    s = np.bincount(hour[worn], weights=e["enmo_mg"][worn], minlength=n_h)
    n = np.bincount(hour[worn], minlength=n_h)
    hourly = np.where(n >= 480, s / np.maximum(n, 1), np.nan)
    return nights, sleep_mod.rest_activity(hourly)


def night_rows(nights: list[dict]) -> list[dict]:
    return [
        {
            "night": n["window"],
            "bedtime": n["bedtime"],
            "wake": n["wake"],
            "time_in_bed_h": fmt(n["time_in_bed_s"] / 3600.0, 1),
            "total_sleep_h": fmt(n["total_sleep_s"] / 3600.0, 1),
            "efficiency_pct": fmt(100.0 * n["efficiency"], 0),
            "sleep_latency_min": fmt(n["sleep_latency_s"] / 60.0, 0),
            "waso_min": fmt(n["waso_s"] / 60.0, 0),
            "awakenings": str(n["awakenings"]),
            "method": n["method"],
            "complete": n["complete"],
        }
        for n in nights
    ]
