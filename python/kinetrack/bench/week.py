"""`kinetrack bench week`: a simulated 7-day patient at 100 Hz (modern IMU; `--as-thesis-device`
for the thesis hardware) through the whole pipeline, hour by hour: encode on the wire (the
device's part, timed apart) → decode → calibrate (profile) → orientation and position
(`TrackEstimator`, lower-back method, state carried across chunks) → analytics (activity,
posture, gait, falls) → daily summaries, rules, tables and the HTML report. Prints and writes
wall time per stage and peak memory (ru_maxrss) as flat records."""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path

import numpy as np

CHUNK_S = 3600.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--days", type=int, default=7)
    p.add_argument("--rate-hz", type=float, default=100.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="JSON file for the records")
    p.add_argument("--report-dir", default=None, help="write the report here (default: a temp dir)")
    p.add_argument("--as-thesis-device", action="store_true")


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run(args: argparse.Namespace) -> int:
    import tempfile

    from .. import _core
    from ..analyse import rules as rules_mod
    from ..analyse.activity import ActivityAnalyzer
    from ..analyse.summary import daily_summary, person_summary, write_tables
    from ..calibrate import load_profile
    from ..estimate.pipeline import TrackEstimator, choose_method
    from ..io.recording_wire import wire_format
    from ..present.daily import write_html
    from ..sim import sensors
    from ..sim.device import load_profile_dict
    from ..sim.patient import plan_days, render_day
    from . import thesis_device

    device = "thesis-nelson2005" if args.as_thesis_device else "modern-imu"
    prof_d = load_profile_dict(device)
    profile = load_profile(device)
    wf = wire_format(profile.wire_format)
    sensor = sensors.draw(prof_d, sensors.SPREADS[device], np.random.default_rng(args.seed), True, False,
                          (args.rate_hz / 2, args.rate_hz / 2))
    plans = plan_days(args.days, seed=args.seed, fall_day=min(3, args.days - 1))
    estimator = TrackEstimator(choose_method("lower_back", orientation="kinetrack"))
    analyzer = ActivityAnalyzer()
    fall_stream = None
    try:
        from ..analyse.falls import FallStream

        fall_stream = FallStream()
    except Exception as exc:  # noqa: BLE001 - optional stage
        print(f"fall detection unavailable: {exc}")
    decoder = _core.ImuDecoder() if wf.name == "imu28" else _core.ThesisDecoder()
    stage = dict.fromkeys(["simulate", "encode", "decode", "calibrate", "orientation_position",
                           "analytics", "falls", "report"], 0.0)
    n_samples = 0
    events: list[dict] = []
    clip = np.zeros(6)
    t_wall = time.perf_counter()
    for plan in plans:
        for h0 in np.arange(0.0, 86400.0, CHUNK_S):
            t0 = time.perf_counter()
            d = render_day(plan, rate_hz=args.rate_hz, seed=args.seed, window_s=(h0, h0 + CHUNK_S))
            if len(d.time_s) == 0:
                continue
            t, a, g = d.time_s, d.acc_m_s2, d.gyr_rad_s
            if args.as_thesis_device:
                t, g, a, _ = thesis_device.reduce(t, g, a, seed=args.seed + int(t[0]))
            counts = sensors.quantise(sensors.analog_counts(prof_d, sensor, a, g, np.full((len(t), 3), 25.0)),
                                      prof_d["adc"]["bits"])
            stage["simulate"] += time.perf_counter() - t0
            t0 = time.perf_counter()
            if wf.name == "imu28":
                tick = (np.round(t * 1e6).astype(np.int64) % 2**32).astype(np.uint32)
                wire = _core.encode_imu(tick, np.zeros(len(t), np.uint8), wf.words_from_counts(counts))
            else:
                tick = (np.round(t * profile.tick_hz).astype(np.int64) % 2**16).astype(np.uint16)
                wire = _core.encode_thesis(tick, counts)
            stage["encode"] += time.perf_counter() - t0
            t0 = time.perf_counter()
            frames = decoder.feed(wire)
            words = wf.words_of(frames)
            # The decoder's device clock, unwrapped against the known chunk start (a real
            # recording unwraps it as it goes; the tick never jumps a whole period here).
            period = 2**32 / 1e6 if wf.name == "imu28" else 2**16 / profile.tick_hz
            ticks = np.asarray(frames["time_us"] if "time_us" in frames else frames["tick"], np.float64)
            tt = ticks / (1e6 if wf.name == "imu28" else profile.tick_hz)
            tt = tt + np.round((t[0] - tt[0]) / period) * period
            tt = tt + np.concatenate([[0.0], np.cumsum(np.diff(tt) < 0)]) * period
            stage["decode"] += time.perf_counter() - t0
            t0 = time.perf_counter()
            cal = profile.apply(wf.counts(words, prof_d["adc"]["mid_scale_counts"]))
            acc, gyr = cal.acc_m_s2, cal.gyr_rad_s
            clip += np.r_[cal.acc_clipped.sum(0), cal.gyr_clipped.sum(0)]
            stage["calibrate"] += time.perf_counter() - t0
            t0 = time.perf_counter()
            tracks = estimator.run(tt, gyr, acc)
            stage["orientation_position"] += time.perf_counter() - t0
            t0 = time.perf_counter()
            analyzer.add(tt, acc, gyr, tracks.quat)
            stage["analytics"] += time.perf_counter() - t0
            t0 = time.perf_counter()
            if fall_stream is not None:
                events += fall_stream.update(tt, acc, gyr)
            stage["falls"] += time.perf_counter() - t0
            n_samples += len(tt)
    t0 = time.perf_counter()
    result = analyzer.finish()
    days = daily_summary(result)
    person = person_summary(days)
    alerts = [a.to_dict() for a in rules_mod.run_rules(rules_mod.default_rules(), rules_mod.observations(result, events, days))]
    stage["analytics"] += time.perf_counter() - t0
    t0 = time.perf_counter()
    out_dir = Path(args.report_dir or tempfile.mkdtemp(prefix="kinetrack-week-"))
    write_tables(out_dir, days, person)
    write_html(out_dir / "report.html", result, days, person, events, alerts, "kinetrack bench week")
    stage["report"] = time.perf_counter() - t0
    wall = time.perf_counter() - t_wall
    pipeline_s = wall - stage["simulate"] - stage["encode"]
    rss = _peak_rss_mb()
    truth = [p.truth() for p in plans]
    steps_err = 100.0 * abs(sum(d["steps"] for d in days) - sum(x["steps"] for x in truth)) / sum(x["steps"] for x in truth)
    method = "kinetrack" + ("+thesis-device" if args.as_thesis_device else "")
    rec = lambda m, v, u: {"dataset": "sim-patient-week", "trial": "all", "method": method, "metric": m, "value": float(v), "unit": u}  # noqa: E731
    records = [rec("wall_s", pipeline_s, "s"), rec("wall_total_with_simulation_s", wall, "s"),
               rec("peak_rss_mb", rss, "MB"), rec("samples", n_samples, "1"),
               rec("step_count_error_pct", steps_err, "%")]
    records += [rec(f"stage_{k}_s", v, "s") for k, v in stage.items()]
    records += [rec(f"clip_fraction_{n}", c / max(n_samples, 1), "1")
                for n, c in zip(["acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z"], clip)]
    print(f"{args.days} days, {n_samples} samples at {args.rate_hz:g} Hz ({device})")
    for k, v in stage.items():
        print(f"  {k:<22}{v:8.1f} s")
    print(f"pipeline wall (decode → report): {pipeline_s:.1f} s; with simulation: {wall:.1f} s; "
          f"peak RSS {rss:.0f} MB")
    print(f"steps {sum(d['steps'] for d in days)} (truth {sum(x['steps'] for x in truth)}), "
          f"{len(events)} fall-detector events, {len(alerts)} alerts; report in {out_dir}")
    if args.out:
        Path(args.out).write_text(json.dumps(records, indent=1))
    return 0
