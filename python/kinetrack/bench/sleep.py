"""`kinetrack bench sleep`: sleep periods and the rest-activity rhythm beside peers, against
the simulator's truth.

Datasets (records {dataset, trial, method, metric, value, unit}, printed as JSON lines and
written to --out):
- `sim-trunk`: simulated patient days (`sim.patient`, lower-back sensor, true orientation)
  with each night's true bedtime and wake (`DayPlan.truth`). Methods: kinetrack's lying rule
  (the trunk method), and — to show what a wrist method makes of a trunk sensor — kinetrack's
  HDCZA and scikit-digital-health's `Sleep` (its HDCZA-style TSO window).
- `sim-wrist`: the same day plans seen from a wrist: angle-z wanders while awake (arm
  movement), stays still in bed but for a turn about every 40 min. Methods: kinetrack HDCZA
  and skdh `Sleep`, both against the plans' bedtime and wake.
- rest-activity rhythm: IS, IV, RA, L5, M10 of the trunk days' ENMO (1-min means, hourly
  for IS / IV) by kinetrack's core and by pyActigraphy (`BaseRaw`, binarize=False).
- `device-files`: the recordings in <data>/device-files (read by `io.devices`): each file's
  duration; those that can hold a 30-min block also get the periods kinetrack's HDCZA and
  skdh find in them and the difference between the two (no truth: most files are minutes
  long, the longest about 14 h).

Per night: bedtime and wake error (min), and the fraction of nights with both within 10 min.
Peers that are not installed are reported as skipped, naming the package."""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

import numpy as np

DAY_S = 86400.0
START_UNIX_S = 1767571200.0  # 2026-01-05 00:00 UTC, the simulated recording's start
log = logging.getLogger(__name__)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--days", type=int, default=8, help="simulated days (nights = days - 1)")
    p.add_argument("--patients", type=int, default=3, help="simulated patients (seeds)")
    p.add_argument("--rate-hz", type=float, default=10.0, help="simulated sample rate")
    p.add_argument("--data", default=None, help="data dir with device-files/ (default: KINETRACK_DATA)")
    p.add_argument("--out", default=None, help="JSON file for the records")
    p.add_argument("--no-peers", action="store_true", help="kinetrack only")


def _rec(out: list, dataset, trial, method, metric, value, unit="") -> None:
    r = {"dataset": dataset, "trial": trial, "method": method, "metric": metric, "value": value, "unit": unit}
    out.append(r)
    print(json.dumps(r, default=float), flush=True)


def truth_nights(plans) -> list[tuple[float, float]]:
    """(bedtime, wake) in recording seconds of each whole night (evening of day d to d + 1)."""
    return [
        (d * DAY_S + plans[d].truth()["bedtime_s"], (d + 1) * DAY_S + plans[d + 1].truth()["wake_s"])
        for d in range(len(plans) - 1)
    ]


def wrist_signal(plans, rate_hz: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A wrist's specific force over the planned days (see the module doc)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, len(plans) * DAY_S, 1.0 / rate_hz)
    in_bed = np.zeros(len(t), bool)
    for p in plans:
        for s in p.segments:
            # nights (they run over midnight, so a piece may be short), not a short lie by day
            night = s.start_s == 0.0 or s is p.segments[-1] or s.duration_s >= 1800.0
            if s.kind in ("lying", "lying_side") and night:
                a, b = np.searchsorted(t, [p.day * DAY_S + s.start_s, p.day * DAY_S + s.start_s + s.duration_s])
                in_bed[a:b] = True
    turns = in_bed & (rng.uniform(size=len(t)) < 1.0 / (2400.0 * rate_hz))
    angles = []
    for _ in range(2):  # elevation and azimuth of the forearm, each a bounded random walk
        step = np.where(in_bed, 0.0, rng.normal(0.0, 4.0, len(t)))
        step[turns] = rng.normal(0.0, 30.0, int(turns.sum()))
        angles.append(np.deg2rad(60.0 * np.sin(np.deg2rad(np.cumsum(step)))))
    el, az = angles
    acc = 9.80665 * np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    return t, acc + rng.normal(0.0, 0.02, acc.shape)


def match(found: list[tuple[float, float]], truth: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """(bedtime error, wake error) in minutes per true night, from the found period that
    overlaps it most (NaN when none does)."""
    out = []
    for tb, tw in truth:
        best, ov = None, 0.0
        for fb, fw in found:
            o = min(tw, fw) - max(tb, fb)
            if o > ov:
                best, ov = (fb, fw), o
        out.append((np.nan, np.nan) if best is None else ((best[0] - tb) / 60.0, (best[1] - tw) / 60.0))
    return out


def kinetrack_periods(t, acc, posture, placement) -> list[tuple[float, float]]:
    from ..analyse import sleep

    n_days = int(np.ceil(t[-1] / DAY_S))
    windows = [(DAY_S / 2 + k * DAY_S, DAY_S / 2 + (k + 1) * DAY_S) for k in range(-1, n_days)]
    return [(n["bedtime_s"], n["wake_s"]) for n in sleep.nights(t, acc, windows, posture=posture, placement=placement)]


def skdh_periods(t, acc, rate_hz, wear_check: bool = True) -> list[tuple[float, float]]:
    """skdh's TSO windows; `wear_check` False turns off its internal movement-based non-wear
    (30-min SD of 5-s means < 1 mg on any axis), which a still sleeper's wrist can trip."""
    import warnings

    from skdh.preprocessing import GetDayWindowIndices
    from skdh.sleep import Sleep

    ts = START_UNIX_S + t
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        de = GetDayWindowIndices(bases=[12], periods=[24]).predict(time=ts, fs=rate_hz, tz_name="UTC")
        kw = {} if wear_check else {"internal_wear_move_thresh": 0.0}
        res = Sleep(min_day_hours=6, downsample=False, **kw).predict(
            time=ts, accel=acc / 9.80665, fs=rate_hz, tz_name="UTC", **de
        )
    start = np.asarray(res["TSO Start Timestamp"], float) - START_UNIX_S
    dur = np.asarray(res["TSO Duration"], float) * 60.0
    return [(a, a + d) for a, d in zip(start, dur) if np.isfinite(a) and np.isfinite(d)]


def _score(out, dataset, trial, method, errs) -> None:
    e = np.asarray(errs, float).reshape(-1, 2)
    ok = np.isfinite(e).all(axis=1)
    within = ok & (np.abs(e) <= 10.0).all(axis=1)
    _rec(out, dataset, trial, method, "nights", int(len(e)))
    _rec(out, dataset, trial, method, "nights_found", int(ok.sum()))
    _rec(out, dataset, trial, method, "within_10min_fraction", float(within.mean()) if len(e) else float("nan"))
    if ok.any():
        _rec(out, dataset, trial, method, "bedtime_abs_err_median", float(np.median(np.abs(e[ok, 0]))), "min")
        _rec(out, dataset, trial, method, "wake_abs_err_median", float(np.median(np.abs(e[ok, 1]))), "min")


def rhythm_pair(out, trial, r_enmo) -> None:
    """IS/IV/RA/L5/M10 by the core and by pyActigraphy on the same 1-min ENMO."""
    from ..analyse import sleep

    e = r_enmo
    minute = np.floor(e["start_s"] / 60.0).astype(int)
    n = int(minute.max()) + 1
    worn = ~np.asarray(e["nonwear"], bool)
    s = np.bincount(minute[worn], weights=e["enmo_mg"][worn], minlength=n)
    c = np.bincount(minute[worn], minlength=n)
    per_min = np.where(c > 0, s / np.maximum(c, 1), np.nan)
    n_h = n // 60
    hourly = np.nanmean(per_min[: n_h * 60].reshape(n_h, 60), axis=1)
    ours = sleep.rest_activity(hourly)
    for k, v in ours.items():
        _rec(out, "rhythm", trial, "kinetrack", k, float(v))
    try:
        import pandas as pd
        from pyActigraphy.io import BaseRaw
    except Exception as exc:  # noqa: BLE001 - a missing or broken peer is reported
        _rec(out, "rhythm", trial, "pyActigraphy", "skipped", str(exc))
        return
    idx = pd.date_range(pd.Timestamp(START_UNIX_S, unit="s"), periods=n, freq="1min")
    data = pd.Series(per_min, index=idx)
    raw = BaseRaw(
        name="sim",
        uuid="sim",
        format="custom",
        axial_mode="tri-axial",
        start_time=idx[0],
        period=pd.Timedelta(minutes=n),
        frequency=pd.Timedelta("1min"),
        data=data,
        light=None,
    )
    peer = {
        "IS": raw.IS(freq="1h", binarize=False),
        "IV": raw.IV(freq="1h", binarize=False),
        "RA": raw.RA(binarize=False),
        "L5_mg": raw.L5(binarize=False),
        "M10_mg": raw.M10(binarize=False),
    }
    for k, v in peer.items():
        _rec(out, "rhythm", trial, "pyActigraphy", k, float(v))
        _rec(
            out,
            "rhythm",
            trial,
            "kinetrack/pyActigraphy",
            k + "_ratio",
            float(ours[k]) / float(v) if v else float("nan"),
        )


def device_files(out, data_dir, with_peers: bool = True) -> None:
    """Each device file (read by `io.devices`): its duration and, when it can hold a sleep
    block, the periods kinetrack's HDCZA and skdh find, and their difference."""
    from ..paths import data_dir as default_data

    root = Path(data_dir) if data_dir else Path(default_data()) / "device-files"
    if (root / "device-files").is_dir():
        root = root / "device-files"
    for ref in sorted(root.glob("*.reference.json")):
        name = ref.name.removesuffix(".reference.json")
        try:
            t, acc, rate_hz = _read_device(root / name)
        except Exception as exc:  # noqa: BLE001 - a file the readers refuse is reported
            _rec(out, "device-files", name, "all", "skipped", f"not read: {exc}")
            continue
        dur = float(t[-1] - t[0]) if len(t) > 1 else 0.0
        _rec(out, "device-files", name, "all", "duration", dur, "s")
        if dur < 1800.0:
            _rec(out, "device-files", name, "all", "skipped", "shorter than one sleep block (30 min): no night")
            continue
        n = int(np.ceil((t[-1] + DAY_S / 2) / DAY_S)) + 1
        windows = [(-DAY_S / 2 + k * DAY_S, DAY_S / 2 + k * DAY_S) for k in range(n)]
        from ..analyse import sleep

        ours = [(x["bedtime_s"], x["wake_s"]) for x in sleep.nights(t, acc, windows, placement="wrist")]
        _rec(out, "device-files", name, "kinetrack-hdcza", "periods", len(ours))
        for a, z in ours:
            _rec(out, "device-files", name, "kinetrack-hdcza", "period_h", [a / 3600.0, z / 3600.0], "h")
        if with_peers:
            try:
                peer = skdh_periods(t, acc, rate_hz)
            except Exception as exc:  # noqa: BLE001 - the peer's refusal is a result
                _rec(out, "device-files", name, "skdh", "skipped", f"{type(exc).__name__}: {exc}")
                continue
            _rec(out, "device-files", name, "skdh", "periods", len(peer))
            for a, z in peer:
                _rec(out, "device-files", name, "skdh", "period_h", [a / 3600.0, z / 3600.0], "h")
            for (a, z), (pa, pz) in zip(ours, peer):
                _rec(out, "device-files", name, "kinetrack-skdh", "bedtime_diff", (a - pa) / 60.0, "min")
                _rec(out, "device-files", name, "kinetrack-skdh", "wake_diff", (z - pz) / 60.0, "min")


def _read_device(path: Path) -> tuple[np.ndarray, np.ndarray, float]:
    from ..io.devices import open_device_file

    rec = open_device_file(path)
    ts, accs = [], []
    for ch in rec.iter_chunks(1 << 20):
        ts.append(ch.time_s)
        accs.append(ch.acc_m_s2)
    t, acc = np.concatenate(ts), np.concatenate(accs)
    keep = np.r_[True, np.diff(t) > 0]  # the core needs increasing time
    return t[keep], acc[keep], float(rec.meta.rate_hz)


def run(args: argparse.Namespace) -> int:
    from ..analyse.activity import analyse_arrays
    from ..sim.patient import plan_days, render_day

    out: list[dict] = []
    errs: dict[tuple[str, str], list] = {}
    t_run = time.perf_counter()
    for k in range(args.patients):
        seed = 100 + k
        plans = plan_days(args.days, seed=seed)
        truth = truth_nights(plans)
        parts = [render_day(p, rate_hz=args.rate_hz, seed=seed) for p in plans]
        cat = lambda name: np.concatenate([getattr(d, name) for d in parts])  # noqa: E731
        t, acc = cat("time_s"), cat("acc_m_s2")
        r = analyse_arrays(t, acc, cat("gyr_rad_s"), cat("quat"))
        trial = f"patient{k}"
        runs = [
            ("sim-trunk", "kinetrack-lying", lambda: kinetrack_periods(t, acc, r.posture, "lower_back")),
            ("sim-trunk", "kinetrack-hdcza", lambda: kinetrack_periods(t, acc, None, "wrist")),
        ]
        tw, aw = wrist_signal(plans, args.rate_hz, seed)
        runs.append(("sim-wrist", "kinetrack-hdcza", lambda: kinetrack_periods(tw, aw, None, "wrist")))
        if not args.no_peers:
            runs += [
                ("sim-trunk", "skdh", lambda: skdh_periods(t, acc, args.rate_hz)),
                ("sim-wrist", "skdh", lambda: skdh_periods(tw, aw, args.rate_hz)),
                ("sim-wrist", "skdh-no-wear-check", lambda: skdh_periods(tw, aw, args.rate_hz, wear_check=False)),
            ]
        for dataset, method, fn in runs:
            t0 = time.perf_counter()
            try:
                found = fn()
            except ImportError as exc:
                _rec(out, dataset, trial, method, "skipped", f"not installed: {exc.name}")
                continue
            e = match(found, truth)
            errs.setdefault((dataset, method), []).extend(e)
            _score(out, dataset, trial, method, e)
            _rec(out, dataset, trial, method, "wall_time", time.perf_counter() - t0, "s")
        if not args.no_peers:
            rhythm_pair(out, trial, r.enmo)
    for (dataset, method), e in errs.items():
        _score(out, dataset, "all", method, e)
    device_files(out, args.data, not args.no_peers)
    _rec(out, "bench", "all", "all", "wall_time", time.perf_counter() - t_run, "s")
    if args.out:
        Path(args.out).write_text(json.dumps(out, indent=1, default=float))
    return 0
