"""`kinetrack bench week`: a simulated 7-day patient at 100 Hz (modern IMU; `--as-thesis-device`
for the thesis hardware) through the whole pipeline.

`--path session` (default): the device's bytes, simulated and encoded hour by hour in this
process, are piped to a child process that reads them in 1-s blocks and feeds a `Session`
(decode → calibrate → orientation → analytics, falls, rules) and writes the report
(`analyse.report.write_report`); the child measures its own peak memory (ru_maxrss and
/proc VmHWM), so the figure is the decode → report path's alone, without the simulator.

`--path stages`: the stages called one by one in this process, hour by hour (decode →
calibrate → `TrackEstimator` → `ActivityAnalyzer` → falls → summaries, rules, report via
`analyse.report.write_results`), with wall and CPU time per stage; its peak RSS includes the
simulation.

`--path process`: the simulated week written as a recording by the recorder's writer
(`--work-dir`), then `kinetrack process REC --navigation` in its own process: its wall and CPU
time and peak RSS (VmHWM) — the tracks and the segmented navigation of a whole week.

A progress bar (or log lines) follows the simulated hours; `--quiet` turns it off.

Both print and write flat JSON records; `wall_s` is the pipeline's (decode → report)."""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path

import numpy as np

from ..sim import thesis_device

CHUNK_S = 3600.0


def encode_chunk(wf, profile, time_s: np.ndarray, counts: np.ndarray, first_seq: int = 0) -> bytes:
    """A chunk's samples as the device sends them: its clock (time × the profile's tick rate,
    wrapped at the format's width) and the format's encoder (`kinetrack.formats`)."""
    from ..source.emulator import Emission

    n = len(time_s)
    tick = np.round(time_s * profile.tick_hz).astype(np.int64) % (wf.tick_modulus or 1 << 62)
    seq = (first_seq + np.arange(n)) % 65536
    return wf.encode(Emission(tick, counts, time_s, wire_format=wf.name, seq=seq))


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--days", type=int, default=7)
    p.add_argument("--rate-hz", type=float, default=100.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="JSON file for the records")
    p.add_argument("--report-dir", default=None, help="write the report here (default: a temp dir)")
    thesis_device.add_argument(p, "simulate the thesis device instead of the modern IMU")
    p.add_argument(
        "--path", choices=("session", "stages", "process"), default="session", help="what runs decode → report"
    )
    p.add_argument("--work-dir", default=None, help="(process) write the recording here (default: a temp dir)")
    p.add_argument("--quiet", action="store_true", help="no progress bar or progress log lines")
    p.add_argument("--block-s", type=float, default=1.0, help="(session) seconds of bytes per feed_bytes call")
    p.add_argument("--batch-s", type=float, default=60.0, help="(session) SessionSettings.batch_s")


class _Stages:
    """Wall and CPU time per stage. On a shared machine the process's CPU time is the fairer
    "one core" figure: wall time also counts the time other processes held the core."""

    def __init__(self, names: list[str]) -> None:
        self.wall = dict.fromkeys(names, 0.0)
        self.cpu = dict.fromkeys(names, 0.0)
        self.start()

    def start(self) -> None:
        self._w, self._c = time.perf_counter(), time.process_time()

    def stop(self, name: str) -> None:
        w, c = time.perf_counter(), time.process_time()
        self.wall[name] += w - self._w
        self.cpu[name] += c - self._c
        self._w, self._c = w, c


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _device_bytes(args: argparse.Namespace):
    """(device name, frame bytes, nominal rate, iterator of the encoded hours, plans): the
    simulated week on the wire, hour by hour, as the device would send it."""
    from ..calibrate import load_profile
    from ..io.recording_wire import wire_format
    from ..sim import sensors
    from ..sim.device import load_profile_dict
    from ..sim.patient import plan_days, render_day

    device = "thesis-nelson2005" if args.as_thesis_device else "modern-imu"
    prof_d = load_profile_dict(device)
    profile = load_profile(device)
    wf = wire_format(profile.wire_format)
    sensor = sensors.draw(
        prof_d,
        sensors.SPREADS[device],
        np.random.default_rng(args.seed),
        True,
        False,
        (args.rate_hz / 2, args.rate_hz / 2),
    )
    plans = plan_days(args.days, seed=args.seed, fall_day=min(3, args.days - 1))

    def hours():
        sent = 0
        for plan in plans:
            for h0 in np.arange(0.0, 86400.0, CHUNK_S):
                d = render_day(plan, rate_hz=args.rate_hz, seed=args.seed, window_s=(h0, h0 + CHUNK_S))
                if len(d.time_s) == 0:
                    continue
                t, a, g = d.time_s, d.acc_m_s2, d.gyr_rad_s
                if args.as_thesis_device:
                    t, a, g, _ = thesis_device.reduce(t, a, g, seed=args.seed + int(t[0]))
                counts = sensors.quantise(
                    sensors.analog_counts(prof_d, sensor, a, g, np.full((len(t), 3), 25.0)), prof_d["adc"]["bits"]
                )
                wire = encode_chunk(wf, profile, t, counts, first_seq=sent)
                sent += len(t)
                yield wire, len(t)

    rate = args.rate_hz if not args.as_thesis_device else thesis_device.NOMINAL_RATE_HZ
    return device, wf.frame_bytes, rate, hours(), plans


def _recorder(method: str):
    """The benchmark's flat JSON record maker for one method."""

    def rec(metric: str, value, unit: str) -> dict:
        return {
            "dataset": "sim-patient-week",
            "trial": "all",
            "method": method,
            "metric": metric,
            "value": float(value),
            "unit": unit,
        }

    return rec


def session_child() -> None:
    """The decode → report path of `--path session`, in its own process: bytes from stdin in
    blocks, through a Session, into a report; prints one JSON line with its figures."""
    import sys
    import tempfile

    from ..analyse.report import ReportCollector, session_qc, write_report
    from ..session import Session, SessionSettings

    cfg = json.loads(sys.argv[1])
    t_wall, t_cpu = time.perf_counter(), time.process_time()
    session = Session(cfg["device"], SessionSettings(placement="lower_back", batch_s=cfg["batch_s"]))
    col = ReportCollector()
    block = int(cfg["block_bytes"])
    src = sys.stdin.buffer
    calls = 0
    while True:
        chunk = src.read(block)
        if not chunk:
            break
        col.add(session.feed_bytes(chunk))
        calls += 1
    col.add(session.finish())
    out_dir = Path(cfg["report_dir"] or tempfile.mkdtemp(prefix="kinetrack-week-"))
    rep = write_report(out_dir, col, session.analysis_params, "kinetrack bench week", session_qc(col.qc))
    vm_hwm_mb = None
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                vm_hwm_mb = int(line.split()[1]) / 1024.0
    except OSError:
        pass
    print(
        json.dumps(
            {
                "wall_s": time.perf_counter() - t_wall,
                "cpu_s": time.process_time() - t_cpu,
                "peak_rss_mb": _peak_rss_mb(),
                "vm_hwm_mb": vm_hwm_mb,
                "calls": calls,
                "samples": col.samples,
                "days": rep["days"],
                "steps": sum(d["steps"] for d in rep["days"]),
                "events": len(rep["events"]),
                "alerts": len(rep["alerts"]),
                "qc": {k: v for k, v in col.qc.items() if isinstance(v, (int, float))},
                "report_dir": str(out_dir),
            },
            default=str,
        )
    )


def run_session_path(args: argparse.Namespace) -> int:
    import subprocess
    import sys

    device, frame_bytes, rate, hours, plans = _device_bytes(args)
    cfg = {
        "device": device,
        "batch_s": args.batch_s,
        "block_bytes": int(round(frame_bytes * rate * args.block_s)),
        "report_dir": args.report_dir,
    }
    code = "from kinetrack.bench.week import session_child; session_child()"
    child = subprocess.Popen(
        [sys.executable, "-c", code, json.dumps(cfg)], stdin=subprocess.PIPE, stdout=subprocess.PIPE
    )
    t_wall = time.perf_counter()
    sim_s = 0.0
    n_sent = 0
    try:
        t = time.perf_counter()
        with _hours_bar(args) as bar:
            for wire, n in hours:
                sim_s += time.perf_counter() - t
                child.stdin.write(wire)
                n_sent += n
                bar.update(1)
                t = time.perf_counter()
        child.stdin.close()
        out = child.stdout.read()
    finally:
        rc = child.wait()
    if rc != 0:
        print(f"the session child failed (exit {rc})")
        return 1
    res = json.loads(out.decode().strip().splitlines()[-1])
    wall = time.perf_counter() - t_wall
    truth = [p.truth() for p in plans]
    true_steps = sum(x["steps"] for x in truth)
    method = "kinetrack-session" + ("+thesis-device" if args.as_thesis_device else "")
    rec = _recorder(method)
    records = [
        rec("wall_s", res["wall_s"], "s"),
        rec("cpu_s", res["cpu_s"], "s"),
        rec("wall_total_with_simulation_s", wall, "s"),
        rec("peak_rss_mb", res["peak_rss_mb"], "MB"),
        rec("samples", res["samples"], "1"),
        rec("feed_calls", res["calls"], "1"),
        rec("step_count_error_pct", 100.0 * abs(res["steps"] - true_steps) / true_steps, "%"),
    ]
    print(
        f"{args.days} days, {n_sent} samples sent at {rate:g} Hz ({device}); Session fed "
        f"{res['calls']} blocks of {args.block_s:g} s (batch_s {args.batch_s:g})"
    )
    print(
        f"decode → report (child process): wall {res['wall_s']:.1f} s, cpu {res['cpu_s']:.1f} s, "
        f"peak RSS {res['peak_rss_mb']:.0f} MB (VmHWM {res['vm_hwm_mb']} MB); with simulation: wall {wall:.1f} s"
    )
    print(
        f"steps {res['steps']} (truth {true_steps}), {res['events']} fall-detector events, "
        f"{res['alerts']} alerts, {len(res['days'])} days; report in {res['report_dir']}"
    )
    if args.out:
        Path(args.out).write_text(json.dumps(records, indent=1))
    return 0


def run(args: argparse.Namespace) -> int:
    from ..progress import configure_logging

    configure_logging(args.quiet)
    if args.path == "session":
        return run_session_path(args)
    if args.path == "process":
        return run_process_path(args)
    return run_stages(args)


def _hours_bar(args: argparse.Namespace):
    from ..progress import Progress

    return Progress(args.days * 24, "bench week", "h simulated", quiet=args.quiet)


def run_process_path(args: argparse.Namespace) -> int:
    import shutil
    import subprocess
    import sys
    import tempfile

    from ..calibrate import load_profile
    from ..io.recording_writer import RecordingWriter
    from .memory import PEAK_TAG

    device, _frame_bytes, rate, hours, _plans = _device_bytes(args)
    own = args.work_dir is None
    work = Path(tempfile.mkdtemp(prefix="kinetrack-week-rec-") if own else args.work_dir)
    rec = work / "rec"
    try:
        if rec.exists():
            shutil.rmtree(rec)
        writer = RecordingWriter(rec, load_profile(device), port="bench://week", placement="lower_back")
        n_sent = 0
        with _hours_bar(args) as bar:
            for wire, n in hours:
                for i in range(0, len(wire), 1 << 20):
                    writer.write(wire[i : i + (1 << 20)])
                writer.tick()
                n_sent += n
                bar.update(1)
        writer.finalise()
        raw_mb = (rec / "raw.bin").stat().st_size / 1e6
        argv = [sys.executable, "-m", "kinetrack.bench.memory", "cli", "process", str(rec), "--navigation", "--quiet"]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        proc = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if proc.returncode != 0:
            print(f"process failed ({proc.returncode}): {proc.stderr.strip()[-800:]}")
            return 1
        peak_mb = int([ln for ln in proc.stderr.splitlines() if ln.startswith(PEAK_TAG)][-1][len(PEAK_TAG) :]) / 1024
        cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
        nav = json.loads((rec / "qc.json").read_text())["navigation"]
    finally:
        if own:
            shutil.rmtree(work, ignore_errors=True)
    method = "kinetrack process --navigation" + (" (thesis device)" if args.as_thesis_device else "")
    rec_ = _recorder(method)
    records = [
        rec_("wall_s", wall, "s"),
        rec_("cpu_s", cpu, "s"),
        rec_("peak_rss_mb", peak_mb, "MB"),
        rec_("samples", n_sent, "1"),
        rec_("raw_mb", raw_mb, "MB"),
        rec_("nav_segments", nav.get("segments", 0), "1"),
        rec_("nav_steps", nav.get("steps", 0), "1"),
        rec_("nav_distance_walked_m", nav.get("distance_walked_m", float("nan")), "m"),
    ]
    print(f"{args.days} days, {n_sent} samples at {rate:g} Hz ({device}), raw.bin {raw_mb:.0f} MB")
    print(
        f"kinetrack process --navigation (child process): wall {wall:.1f} s, cpu {cpu:.1f} s, peak RSS {peak_mb:.0f} MB; "
        f"navigation {nav.get('status')} ({nav.get('method')}): {nav.get('segments')} segments, "
        f"{nav.get('steps')} steps, {nav.get('distance_walked_m', float('nan')):.0f} m, "
        f"{nav.get('cuts_in_motion')} cuts in motion"
    )
    if args.out:
        Path(args.out).write_text(json.dumps(records, indent=1))
    return 0


def run_stages(args: argparse.Namespace) -> int:
    import tempfile

    from ..analyse import rules as rules_mod
    from ..analyse.activity import ActivityAnalyzer
    from ..analyse.report import write_results
    from ..analyse.summary import daily_summary
    from ..calibrate import load_profile
    from ..estimate.pipeline import TrackEstimator, choose_method
    from ..io.recording_wire import wire_format
    from ..sim import sensors
    from ..sim.device import load_profile_dict
    from ..sim.patient import plan_days, render_day

    device = "thesis-nelson2005" if args.as_thesis_device else "modern-imu"
    prof_d = load_profile_dict(device)
    profile = load_profile(device)
    wf = wire_format(profile.wire_format)
    sensor = sensors.draw(
        prof_d,
        sensors.SPREADS[device],
        np.random.default_rng(args.seed),
        True,
        False,
        (args.rate_hz / 2, args.rate_hz / 2),
    )
    plans = plan_days(args.days, seed=args.seed, fall_day=min(3, args.days - 1))
    estimator = TrackEstimator(choose_method("lower_back", orientation="kinetrack"))
    analyzer = ActivityAnalyzer()
    fall_stream = None
    try:
        from ..analyse.falls import FallStream

        fall_stream = FallStream()
    except Exception as exc:  # noqa: BLE001 - optional stage
        print(f"fall detection unavailable: {exc}")
    decoder = wf.decoder(profile)
    clock = _Stages(
        ["simulate", "encode", "decode", "calibrate", "orientation_position", "analytics", "falls", "rules", "report"]
    )
    n_samples = 0
    events: list[dict] = []
    clip = np.zeros(6)
    t_wall = time.perf_counter()
    bar = _hours_bar(args)
    for plan in plans:
        for h0 in np.arange(0.0, 86400.0, CHUNK_S):
            bar.update(1)
            clock.start()
            d = render_day(plan, rate_hz=args.rate_hz, seed=args.seed, window_s=(h0, h0 + CHUNK_S))
            if len(d.time_s) == 0:
                clock.stop("simulate")
                continue
            t, a, g = d.time_s, d.acc_m_s2, d.gyr_rad_s
            if args.as_thesis_device:
                t, a, g, _ = thesis_device.reduce(t, a, g, seed=args.seed + int(t[0]))
            counts = sensors.quantise(
                sensors.analog_counts(prof_d, sensor, a, g, np.full((len(t), 3), 25.0)), prof_d["adc"]["bits"]
            )
            clock.stop("simulate")
            wire = encode_chunk(wf, profile, t, counts, first_seq=0)
            clock.stop("encode")
            frames = decoder.feed(wire)
            words = wf.words_of(frames)
            # The decoder's device clock, unwrapped against the known chunk start (a real
            # recording unwraps it as it goes; the tick never jumps a whole period here).
            tt = np.asarray(frames[wf.clock_key], np.float64) / profile.tick_hz
            if wf.tick_modulus is not None:
                period = wf.tick_modulus / profile.tick_hz
                tt = tt + np.round((t[0] - tt[0]) / period) * period
                tt = tt + np.concatenate([[0.0], np.cumsum(np.diff(tt) < 0)]) * period
            clock.stop("decode")
            cal = profile.apply(wf.counts(words, prof_d["adc"]["mid_scale_counts"]))
            acc, gyr = cal.acc_m_s2, cal.gyr_rad_s
            clip += np.r_[cal.acc_clipped.sum(0), cal.gyr_clipped.sum(0)]
            clock.stop("calibrate")
            tracks = estimator.run(tt, acc, gyr)
            clock.stop("orientation_position")
            analyzer.add(tt, acc, gyr, tracks.quat)
            clock.stop("analytics")
            if fall_stream is not None:
                events += fall_stream.update(tt, acc, gyr)
            clock.stop("falls")
            n_samples += len(tt)
    bar.close()
    clock.start()
    result = analyzer.finish()
    days = daily_summary(result)
    clock.stop("analytics")
    alerts = [
        a.to_dict()
        for a in rules_mod.run_rules(rules_mod.default_rules(), rules_mod.observations(result, events, days))
    ]
    clock.stop("rules")
    out_dir = Path(args.report_dir or tempfile.mkdtemp(prefix="kinetrack-week-"))
    write_results(out_dir, result, days, events, alerts, "kinetrack bench week", {"source": "bench week (stages)"})
    clock.stop("report")
    wall = time.perf_counter() - t_wall
    pipeline_s = wall - clock.wall["simulate"] - clock.wall["encode"]
    pipeline_cpu_s = sum(v for k, v in clock.cpu.items() if k not in ("simulate", "encode"))
    rss = _peak_rss_mb()
    truth = [p.truth() for p in plans]
    steps_err = (
        100.0 * abs(sum(d["steps"] for d in days) - sum(x["steps"] for x in truth)) / sum(x["steps"] for x in truth)
    )
    method = "kinetrack" + ("+thesis-device" if args.as_thesis_device else "")
    rec = _recorder(method)
    records = [
        rec("wall_s", pipeline_s, "s"),
        rec("cpu_s", pipeline_cpu_s, "s"),
        rec("wall_total_with_simulation_s", wall, "s"),
        rec("peak_rss_mb", rss, "MB"),
        rec("samples", n_samples, "1"),
        rec("step_count_error_pct", steps_err, "%"),
    ]
    records += [rec(f"stage_{k}_s", v, "s") for k, v in clock.wall.items()]
    records += [rec(f"stage_{k}_cpu_s", v, "s") for k, v in clock.cpu.items()]
    records += [
        rec(f"clip_fraction_{n}", c / max(n_samples, 1), "1")
        for n, c in zip(["acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z"], clip)
    ]
    print(f"{args.days} days, {n_samples} samples at {args.rate_hz:g} Hz ({device})")
    print(f"  {'stage':<22}{'wall':>8}  {'cpu':>8}   (simulate and encode are the device's part, not counted)")
    for k in clock.wall:
        print(f"  {k:<22}{clock.wall[k]:8.1f}  {clock.cpu[k]:8.1f} s")
    print(
        f"pipeline (decode → report): wall {pipeline_s:.1f} s, cpu {pipeline_cpu_s:.1f} s; "
        f"with simulation: wall {wall:.1f} s; peak RSS {rss:.0f} MB (includes the simulation)"
    )
    print(
        f"steps {sum(d['steps'] for d in days)} (truth {sum(x['steps'] for x in truth)}), "
        f"{len(events)} fall-detector events, {len(alerts)} alerts; report in {out_dir}"
    )
    if args.out:
        Path(args.out).write_text(json.dumps(records, indent=1))
    return 0
