"""`kinetrack bench orientation`: every orientation filter of kinetrack and the peers installed
from PyPI (vqf incl. offline VQF, imufusion, ahrs Madgwick/Mahony) on every BROAD-format trial
in a directory, one parameter set per method for all trials. Writes a flat list of records
`{dataset, trial, method, metric, value, unit}` (inclination and heading RMSE over movement
samples, BROAD's definitions; throughput on one long array) and prints means per trial group.

Latency: the IMU data of BROAD lag the optical reference by about 2.6 ms (≈ 0.75 samples),
the same in every trial (see docs/orientation.md: shifting any filter's output by this lag
halves its error on the fast trials). Methods marked `+latency` advance their output by
`BROAD_LATENCY_S` along the gyro rate (causal; the smoother uses the next sample). It is a
property of the recording set-up, applied identically to kinetrack's and the peers' outputs."""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .. import _core
from ..estimate.methods import ORIENTATION_METHODS
from ..io import broad
from ..sim import thesis_device

BROAD_LATENCY_S = 0.0026
QuatFn = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", default=None, help="directory of BROAD-format *.hdf5 trials (default: <data dir>/broad)")
    p.add_argument("--out", required=True, help="JSON file for the records")
    thesis_device.add_argument(p)
    p.add_argument("--methods", default=None, help="comma-separated subset of methods")
    p.add_argument(
        "--throughput-samples",
        type=int,
        default=1_000_000,
        help="length of the long array for throughput (fast methods)",
    )
    p.add_argument(
        "--slow-throughput-samples",
        type=int,
        default=20_000,
        help="length for the per-sample Python peers (ahrs, imufusion)",
    )


# ---- methods: (time_s, acc, gyr) -> quat; `fixed_ts` peers need a constant sample time ----


def _mean_dt(t: np.ndarray) -> float:
    return float((t[-1] - t[0]) / (len(t) - 1))


def _ours(method, device: dict, latency: float | None) -> QuatFn:
    """One entry of the orientation registry (`estimate.methods`), with the device's ranges and
    a latency where the method takes them."""
    params = {**device, "latency_s": latency} if method.device_params else {}
    return lambda t, a, g: method.run(t, a, g, **params)["quat"]


def _vqf(latency: float) -> QuatFn:
    from vqf import VQF

    def run(t, a, g):
        out = VQF(_mean_dt(t)).updateBatch(np.ascontiguousarray(g), np.ascontiguousarray(a))
        q = out["quat6D"]
        if latency:
            q = _core.quat_advance(q, g - out["bias"], latency)
        return q

    return run


def _vqf_offline(latency: float) -> QuatFn:
    from vqf import offlineVQF

    def run(t, a, g):
        out = offlineVQF(np.ascontiguousarray(g), np.ascontiguousarray(a), None, _mean_dt(t))
        q = out["quat6D"]
        if latency:
            nxt = np.vstack([g[1:], g[-1:]])
            q = _core.quat_advance(q, nxt - out["bias"], latency)
        return q

    return run


def _fusion(device: dict) -> QuatFn:
    import imufusion

    if not (hasattr(imufusion, "AhrsSettings") and hasattr(imufusion, "Bias")):
        raise ImportError("imufusion without the 1.3 API (AhrsSettings, Bias)")

    def run(t, a, g):
        rate = 1.0 / _mean_dt(t)
        ahrs = imufusion.Ahrs()
        gyr_range = float(np.rad2deg(device.get("gyr_range_rad_s", np.deg2rad(2000.0))))
        ahrs.set_settings(
            imufusion.AhrsSettings(
                sample_rate=rate,
                convention=imufusion.CONVENTION_ENU,
                gain=0.5,
                gyroscope_range=gyr_range,
                acceleration_rejection=10.0,
                magnetic_rejection=0.0,
                rejection_timeout=int(5 * rate),
            )
        )
        bias = imufusion.Bias()
        bias.set_settings(imufusion.BiasSettings(sample_rate=rate))
        gd = np.rad2deg(g)
        ag = a / thesis_device.G_M_S2
        out = np.empty((len(t), 4))
        dts = np.diff(t, prepend=t[0] - 1.0 / rate)
        for k in range(len(t)):
            ahrs.set_sample_period(float(dts[k]))
            ahrs.update_no_magnetometer(bias.update(gd[k]), ag[k])
            out[k] = ahrs.get_quaternion()
        return out

    return run


def _ahrs(name: str) -> QuatFn:
    import ahrs.filters

    cls = getattr(ahrs.filters, name)

    def run(t, a, g):
        q = cls(gyr=np.ascontiguousarray(g), acc=np.ascontiguousarray(a), frequency=1.0 / _mean_dt(t)).Q
        return np.asarray(q, dtype=np.float64)

    return run


def build_methods(device: dict) -> tuple[dict[str, tuple[QuatFn, bool]], dict[str, str]]:
    """name -> (function, slow); and name -> reason for peers missing from the environment."""
    methods: dict[str, tuple[QuatFn, bool]] = {}
    for m in ORIENTATION_METHODS.values():  # ours: every registered method
        methods[m.record_name] = (_ours(m, device, 0.0), False)
        if m.device_params:
            methods[m.record_name + "+latency"] = (_ours(m, device, BROAD_LATENCY_S), False)
    missing: dict[str, str] = {}
    peers: list[tuple[str, Callable[[], QuatFn], bool]] = [
        ("vqf", lambda: _vqf(0.0), False),
        ("vqf+latency", lambda: _vqf(BROAD_LATENCY_S), False),
        ("vqf_offline", lambda: _vqf_offline(0.0), False),
        ("vqf_offline+latency", lambda: _vqf_offline(BROAD_LATENCY_S), False),
        ("imufusion", lambda: _fusion(device), True),
        ("ahrs_madgwick", lambda: _ahrs("Madgwick"), True),
        ("ahrs_mahony", lambda: _ahrs("Mahony"), True),
    ]
    for name, make, slow in peers:
        try:
            methods[name] = (make(), slow)
        except ImportError as exc:
            missing[name] = f"not installed: {exc}"
    return methods, missing


def rmse_deg(values_rad: np.ndarray, mask: np.ndarray) -> float:
    ok = mask & np.isfinite(values_rad)
    return float(np.degrees(np.sqrt(np.mean(values_rad[ok] ** 2)))) if ok.any() else float("nan")


def _prepare(trial: broad.BroadTrial, thesis: bool):
    if not thesis:
        return trial.time_s, trial.acc_m_s2, trial.gyr_rad_s, trial.quat_ref, trial.movement
    t, a, g, idx = thesis_device.reduce(trial.time_s, trial.acc_m_s2, trial.gyr_rad_s)
    return t, a, g, trial.quat_ref[idx], trial.movement[idx]


def run(args: argparse.Namespace) -> int:
    from ..paths import data_dir

    data = Path(args.data) if args.data else data_dir() / "broad"
    files = broad.trial_files(data)
    groups = broad.trial_groups(data)
    thesis = bool(args.as_thesis_device)
    dataset = "broad-thesis-device" if thesis else "broad"
    device = (
        {
            "acc_range_m_s2": thesis_device.ACC_RANGE_M_S2 * 0.999,
            "gyr_range_rad_s": thesis_device.GYR_RANGE_RAD_S * 0.999,
        }
        if thesis
        else {}
    )
    methods, missing = build_methods(device)
    if args.methods:
        wanted = [m.strip() for m in args.methods.split(",") if m.strip()]
        unknown = [m for m in wanted if m not in methods and m not in missing]
        if unknown:
            from ..errors import KinetrackError

            raise KinetrackError(f"unknown methods {unknown}; known: {sorted(methods) + sorted(missing)}")
        methods = {k: v for k, v in methods.items() if k in wanted}
        missing = {k: v for k, v in missing.items() if k in wanted}

    records: list[dict] = []
    for name, why in missing.items():
        print(f"peer {name}: MISSING ({why})")
        records.append(
            {
                "dataset": dataset,
                "trial": "",
                "method": name,
                "metric": "missing",
                "value": None,
                "unit": "",
                "note": why,
            }
        )
    per_trial: dict[str, dict[str, float]] = {m: {} for m in methods}
    long_t = long_g = long_a = None
    for f in files:
        trial = broad.read_trial(f, groups)
        t, a, g, qref, mov = _prepare(trial, thesis)
        for name, (fn, _slow) in methods.items():
            q = fn(t, a, g)
            e = _core.orientation_errors(q, qref)
            inc, head = rmse_deg(e["inclination_rad"], mov), rmse_deg(e["heading_rad"], mov)
            per_trial[name][trial.name] = inc
            for metric, value in (("inclination_rmse_deg", inc), ("heading_rmse_deg", head)):
                records.append(
                    {
                        "dataset": dataset,
                        "trial": trial.name,
                        "method": name,
                        "metric": metric,
                        "value": value,
                        "unit": "deg",
                    }
                )
        print(f"{trial.name}: " + " ".join(f"{m}={per_trial[m][trial.name]:.3f}" for m in methods), flush=True)
        long_t, long_g, long_a = _grow(long_t, long_g, long_a, t, g, a, args.throughput_samples)

    long_t, long_g, long_a = _repeat_to(long_t, long_g, long_a, args.throughput_samples)
    for name, (fn, slow) in methods.items():
        n = min(args.slow_throughput_samples if slow else args.throughput_samples, len(long_t))
        # CPU time of this process: every method is single-threaded, and other jobs on the
        # machine then do not distort the comparison. Best of three calls.
        best = float("inf")
        for _ in range(1 if slow else 3):
            t0 = time.process_time()
            fn(long_t[:n], long_a[:n], long_g[:n])
            best = min(best, time.process_time() - t0)
        rate = n / best
        records.append(
            {
                "dataset": dataset,
                "trial": "",
                "method": name,
                "metric": "throughput_samples_per_s",
                "value": rate,
                "unit": "1/s",
                "samples": n,
                "clock": "process CPU time, best of 3 (1 for slow peers)",
            }
        )
        print(f"throughput {name}: {rate / 1e6:.3f} M samples/s ({n} samples, one call, CPU time)", flush=True)

    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(records, indent=1))
    _print_table(per_trial, groups)
    print(f"wrote {len(records)} records to {args.out}")
    return 0


def _grow(lt, lg, la, t, g, a, n_max):
    """One long, time-continuous array made of the trials one after another."""
    if lt is None:
        return t.copy(), g.copy(), a.copy()
    if len(lt) >= n_max:
        return lt, lg, la
    dt = float(np.median(np.diff(t)))
    t2 = t - t[0] + lt[-1] + dt
    return np.concatenate([lt, t2]), np.vstack([lg, g]), np.vstack([la, a])


def _repeat_to(t, g, a, n):
    """The trials' long array repeated (time continuing) until it has n samples."""
    reps = -(-n // len(t))
    dt = float(np.median(np.diff(t)))
    span = t[-1] - t[0] + dt
    tt = np.concatenate([t + i * span for i in range(reps)])[:n]
    return tt, np.tile(g, (reps, 1))[:n], np.tile(a, (reps, 1))[:n]


def _print_table(per_trial: dict[str, dict[str, float]], groups: dict[str, tuple[str, ...]]) -> None:
    trials = sorted({t for v in per_trial.values() for t in v})
    names = ["all_trials"] + sorted({g for t in trials for g in groups.get(t, ()) if g != "all_trials"})
    members = {g: [t for t in trials if g == "all_trials" or g in groups.get(t, ())] for g in names}
    names = [g for g in names if members[g]]
    print("\nmean inclination RMSE (deg) per trial group; 'max' = worst trial")
    head = f"{'method':28s}" + "".join(f"{g[:11]:>12s}" for g in names) + f"{'max':>8s}"
    print(head)
    for m, vals in per_trial.items():
        row = f"{m:28s}" + "".join(f"{np.mean([vals[t] for t in members[g]]):12.3f}" for g in names)
        print(row + f"{max(vals.values()):8.3f}")
    print("groups: " + ", ".join(f"{g}={len(members[g])}" for g in names))
