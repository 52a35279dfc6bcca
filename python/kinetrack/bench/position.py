"""`kinetrack bench position`: kinetrack's navigation methods, gaitmap's RtsKalman (its default
detector and a SHOE variant) and the thesis double-integration baseline on every reference trial
in a directory, one parameter set per method. Writes a flat list of records
`{dataset, trial, method, metric, value, unit}` and prints a summary table.

Metrics (where the trial's reference allows): `ate_rmse_m` (horizontal RMSE after the best rigid
2-D fit to `ref_pos_m`), `loop_closure_m` / `loop_closure_pct` (trials with `loop_closed`),
`stride_length_mae_m` / `stride_length_bias_m` (horizontal displacement between each reference
stride's start and end), `walking_speed_mae_m_s` (mean speed over each reference bout),
`runtime_s`. gaitmap assumes a constant rate, so it gets the trial resampled onto a uniform grid
over the real `time_s` (duplicate rows and gaps would otherwise stretch its time axis)."""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..estimate.position import estimate_position
from ..io.reference_trial import ReferenceTrial, list_reference_trials, read_reference_trial
from ..paths import data_dir
from ..sim import thesis_device

Track = tuple[np.ndarray, np.ndarray]  # (time_s, pos_m)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", default=None, help="directory of reference trials (default: <data dir>/reference-trials)")
    p.add_argument("--out", required=True, help="JSON file for the records")
    thesis_device.add_argument(p, "also run on the data reduced to the thesis device")
    p.add_argument("--methods", default=None, help="comma-separated subset of methods")
    p.add_argument("--no-peers", action="store_true", help="skip gaitmap (its numba start-up takes tens of seconds)")
    p.add_argument(
        "--rates",
        default=None,
        help="comma-separated rates (Hz): also run every trial resampled to each (anti-aliased, uniform grid)",
    )
    p.add_argument(
        "--repeats", type=int, default=5, help="runtime_s is the minimum over this many runs of each method (default 5)"
    )
    p.add_argument(
        "--no-cv",
        action="store_true",
        help="skip the foot settings' in-sample / leave-one-dataset-out figures (bench.position_cv)",
    )


# ---- metrics -------------------------------------------------------------------------------


def _interp(t_query: np.ndarray, t: np.ndarray, pos: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(t_query, t, pos[:, i]) for i in range(pos.shape[1])])


def rigid_fit_2d(est: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Estimate (N,2) rotated about z and translated to best fit ref (N,2) — Kabsch, no reflection."""
    me, mr = est.mean(axis=0), ref.mean(axis=0)
    h = (est - me).T @ (ref - mr)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1.0, d]) @ u.T
    return (est - me) @ r.T + mr


def ate_rmse(track: Track, ref_t: np.ndarray, ref_pos: np.ndarray) -> float:
    ok = np.all(np.isfinite(ref_pos[:, :2]), axis=1) & (ref_t >= track[0][0]) & (ref_t <= track[0][-1])
    est = _interp(ref_t[ok], track[0], track[1][:, :2])
    fit = rigid_fit_2d(est, ref_pos[ok, :2])
    return float(np.sqrt(np.mean(np.sum((fit - ref_pos[ok, :2]) ** 2, axis=1))))


def horizontal_path_length(pos: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(pos[:, :2], axis=0), axis=1)))


def stride_lengths(track: Track, start_s: np.ndarray, end_s: np.ndarray) -> np.ndarray:
    a = _interp(start_s, track[0], track[1][:, :2])
    b = _interp(end_s, track[0], track[1][:, :2])
    return np.linalg.norm(b - a, axis=1)


def bout_speeds(track: Track, start_s: np.ndarray, end_s: np.ndarray) -> np.ndarray:
    out = []
    for s, e in zip(start_s, end_s):
        m = (track[0] >= s) & (track[0] <= e)
        pos = np.vstack([_interp(np.array([s]), *track), track[1][m], _interp(np.array([e]), *track)])
        out.append(horizontal_path_length(pos) / (e - s))
    return np.asarray(out)


def metrics(trial: ReferenceTrial, track: Track) -> list[tuple[str, float, str]]:
    if not np.all(np.isfinite(track[1])):
        return []
    out: list[tuple[str, float, str]] = []
    ref = trial.ref
    if "ref_pos_m" in ref:
        out.append(("ate_rmse_m", ate_rmse(track, ref["ref_time_s"], ref["ref_pos_m"]), "m"))
    if trial.loop_closed:
        d = float(np.linalg.norm(track[1][-1, :2] - track[1][0, :2]))
        out.append(("loop_closure_m", d, "m"))
        out.append(("loop_closure_pct", 100.0 * d / max(horizontal_path_length(track[1]), 1e-9), "%"))
    if "ref_stride_length_m" in ref:
        ok = np.isfinite(ref["ref_stride_length_m"])
        est = stride_lengths(track, ref["ref_stride_start_s"][ok], ref["ref_stride_end_s"][ok])
        err = est - ref["ref_stride_length_m"][ok]
        out.append(("stride_length_mae_m", float(np.mean(np.abs(err))), "m"))
        out.append(("stride_length_bias_m", float(np.mean(err)), "m"))
    if "ref_bout_speed_m_s" in ref:
        ok = np.isfinite(ref["ref_bout_speed_m_s"])
        est = bout_speeds(track, ref["ref_bout_start_s"][ok], ref["ref_bout_end_s"][ok])
        out.append(("walking_speed_mae_m_s", float(np.mean(np.abs(est - ref["ref_bout_speed_m_s"][ok]))), "m/s"))
    return out


# ---- methods: trial -> track, or raise Unsupported with the QC message ----------------------


class Unsupported(Exception):
    pass


def _kinetrack(
    method: str, reference_steps: bool = False, heading: str = "none"
) -> Callable[[ReferenceTrial, dict], Track]:
    """`reference_steps`: step-and-heading on the reference's initial contacts, which isolates
    the step-length and heading model from step detection (not a deployable method)."""

    def run(trial: ReferenceTrial, device: dict) -> Track:
        ic = trial.ref.get("ref_ic_time_s") if reference_steps else None
        res = estimate_position(
            trial.time_s,
            trial.acc_m_s2,
            trial.gyr_rad_s,
            trial.placement,
            method=method,
            ic_time_s=ic,
            sensor_height_m=trial.sensor_height_m,
            heading=heading,
            **device,
        )
        if res.qc["status"] == "unsupported":
            raise Unsupported("; ".join(res.qc["messages"]))
        return res.time_s, res.pos_m

    return run


def _gaitmap(detector: str) -> Callable[[ReferenceTrial, dict], Track]:
    def run(trial: ReferenceTrial, device: dict) -> Track:
        import pandas as pd
        from gaitmap.trajectory_reconstruction import RtsKalman
        from gaitmap.utils.rotations import get_gravity_rotation
        from gaitmap.zupt_detection import ShoeZuptDetector

        if trial.placement != "foot":
            raise Unsupported("gaitmap's RtsKalman is a foot-mounted method")
        t, dt, (acc, gyr) = thesis_device.uniform_grid(trial.time_s, trial.acc_m_s2, trial.gyr_rad_s)
        gyr = np.rad2deg(gyr)
        df = pd.DataFrame(np.hstack([acc, gyr]), columns=["acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z"])
        init = get_gravity_rotation(np.median(acc[: max(int(0.5 / dt), 1)], axis=0))
        kw = {"initial_orientation": init}
        if detector == "shoe":
            kw["zupt_detector"] = ShoeZuptDetector()
        est = RtsKalman(**kw).estimate(df, sampling_rate_hz=1.0 / dt)
        pos = est.position_.to_numpy()
        tt = t[0] + dt * np.arange(len(pos))
        return tt, pos

    return run


def _double_integration(trial: ReferenceTrial, device: dict) -> Track:
    res = estimate_position(trial.time_s, trial.acc_m_s2, trial.gyr_rad_s, None, method="double-integration")
    return res.time_s, res.pos_m


METHODS: dict[str, Callable[[ReferenceTrial, dict], Track]] = {
    "kinetrack-zupt-stride": _kinetrack("zupt-stride"),
    "kinetrack-zupt": _kinetrack("zupt"),
    "kinetrack-zupt+dominant-direction": _kinetrack("zupt", heading="dominant-direction"),
    "kinetrack-zupt-causal": _kinetrack("zupt-causal"),
    "kinetrack-step-heading": _kinetrack("step-heading"),
    "kinetrack-step-heading@ref-ic": _kinetrack("step-heading", reference_steps=True),
    "thesis-double-integration": _double_integration,
    "gaitmap-rtskalman": _gaitmap("default"),
    "gaitmap-rtskalman-shoe": _gaitmap("shoe"),
}
PEERS = ("gaitmap-rtskalman", "gaitmap-rtskalman-shoe")


def applicable(method: str, trial: ReferenceTrial) -> bool:
    if "zupt" in method or method.startswith("gaitmap"):
        return trial.placement == "foot"
    if "step-heading" in method:
        return trial.placement != "foot"
    return True


def as_thesis_device(trial: ReferenceTrial, seed: int = 0) -> ReferenceTrial:
    t, a, g, _ = thesis_device.reduce(trial.time_s, trial.acc_m_s2, trial.gyr_rad_s, seed=seed)
    import dataclasses

    return dataclasses.replace(trial, time_s=t, gyr_rad_s=g, acc_m_s2=a, sampling_rate_hz=thesis_device.NOMINAL_RATE_HZ)


def resampled(trial: ReferenceTrial, rate_hz: float) -> ReferenceTrial:
    """The trial on a uniform grid at `rate_hz`: first interpolated onto a uniform grid at its own
    median interval (real timestamps, gaps bridged), then resampled with scipy's polyphase
    anti-aliasing filter — what a sensor sampling at `rate_hz` would have recorded."""
    import dataclasses
    from fractions import Fraction

    from scipy.signal import resample_poly

    t, dt, (gyr, acc) = thesis_device.uniform_grid(trial.time_s, trial.gyr_rad_s, trial.acc_m_s2)
    frac = Fraction(rate_hz * dt).limit_denominator(512)
    sig = np.hstack([gyr, acc])
    out = resample_poly(sig, frac.numerator, frac.denominator, axis=0, padtype="line")
    t_new = t[0] + np.arange(len(out)) * dt * frac.denominator / frac.numerator
    return dataclasses.replace(
        trial,
        time_s=t_new,
        gyr_rad_s=np.ascontiguousarray(out[:, :3]),
        acc_m_s2=np.ascontiguousarray(out[:, 3:]),
        sampling_rate_hz=float(rate_hz),
    )


def run_trial(
    trial: ReferenceTrial, methods: list[str], device: dict, dataset_suffix: str = "", repeats: int = 1
) -> list[dict]:
    records = []
    for m in methods:
        if not applicable(m, trial):
            continue
        rec = {"dataset": trial.dataset + dataset_suffix, "trial": trial.trial, "method": m}
        runtime = float("inf")
        try:
            # Runtime: the fastest of `repeats` runs in this process (a busy machine only adds time).
            for _ in range(max(repeats, 1)):
                t0 = time.perf_counter()
                track = METHODS[m](trial, device)
                runtime = min(runtime, time.perf_counter() - t0)
        except Unsupported as e:
            records.append({**rec, "metric": "unsupported", "value": float("nan"), "unit": str(e)})
            continue
        except Exception as e:  # noqa: BLE001 — a method failing on a trial is a result, not a crash
            records.append({**rec, "metric": "failed", "value": float("nan"), "unit": f"{type(e).__name__}: {e}"})
            continue
        for metric, value, unit in metrics(trial, track):
            records.append({**rec, "metric": metric, "value": value, "unit": unit})
        records.append({**rec, "metric": "runtime_s", "value": runtime, "unit": "s"})
    return records


def run(args: argparse.Namespace) -> int:
    directory = Path(args.data) if args.data else data_dir() / "reference-trials"
    methods = args.methods.split(",") if args.methods else list(METHODS)
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        from ..errors import KinetrackError

        raise KinetrackError(f"unknown methods {unknown}; known: {', '.join(METHODS)}")
    if args.no_peers:
        methods = [m for m in methods if m not in PEERS]
    records: list[dict] = []
    foot_trials: list[ReferenceTrial] = []
    peers_cold = any(m in PEERS for m in methods)
    ours_cold = "kinetrack-zupt-stride" in methods
    for path in list_reference_trials(directory):
        trial = read_reference_trial(path)
        if trial.placement == "foot":
            foot_trials.append(trial)
        if ours_cold and trial.placement == "foot":
            # kinetrack's first call in this process (the extension is compiled ahead of time).
            t0 = time.perf_counter()
            METHODS["kinetrack-zupt-stride"](trial, {})
            records.append(
                {
                    "dataset": trial.dataset,
                    "trial": trial.trial,
                    "method": "kinetrack-zupt-stride",
                    "metric": "runtime_cold_s",
                    "value": time.perf_counter() - t0,
                    "unit": "s",
                }
            )
            ours_cold = False
        if peers_cold:
            # First gaitmap call pays numba compilation: reported separately as the cold run.
            t0 = time.perf_counter()
            METHODS["gaitmap-rtskalman"](trial, {}) if trial.placement == "foot" else None
            if trial.placement == "foot":
                records.append(
                    {
                        "dataset": trial.dataset,
                        "trial": trial.trial,
                        "method": "gaitmap-rtskalman",
                        "metric": "runtime_cold_s",
                        "value": time.perf_counter() - t0,
                        "unit": "s",
                    }
                )
                peers_cold = False
        records += run_trial(trial, methods, {}, repeats=args.repeats)
        for rate in [float(r) for r in args.rates.split(",")] if args.rates else []:
            records += run_trial(
                resampled(trial, rate), methods, {}, dataset_suffix=f"@{rate:g}Hz", repeats=args.repeats
            )
        if args.as_thesis_device:
            device = {"acc_range_m_s2": thesis_device.ACC_RANGE_M_S2, "gyr_range_rad_s": thesis_device.GYR_RANGE_RAD_S}
            records += run_trial(as_thesis_device(trial), methods, device, dataset_suffix="+thesis-device")
    summary = None
    if not args.no_cv and foot_trials:
        summary, cv_records, default, peers = cross_validate(foot_trials, methods, records)
        records += cv_records
    Path(args.out).write_text(json.dumps(records, indent=1))
    print_summary([r for r in records if r["trial"] != "*"])
    if summary is not None:
        from . import position_cv

        position_cv.print_cv(summary, default, peers)
    return 0


def cross_validate(foot_trials: list[ReferenceTrial], methods: list[str], records: list[dict]):
    """The foot settings' grids (`position_cv`), the shipped default and gaitmap's default (from
    this run's `records`) per foot dataset, also on the gaitmap example resampled to 60 Hz (a rate
    nothing was tuned at). Returns (summary, records, default figures, other rows)."""
    from . import position_cv as cv

    cv_records, summary = cv.evaluate(foot_trials, metrics)
    default = cv.default_figures(foot_trials, metrics)
    rows: dict[str, dict] = {}
    gm60 = [resampled(t, 60.0) for t in foot_trials if t.dataset == "gaitmap-example"]
    if gm60:
        rows["shipped default @60Hz"] = cv.default_figures(gm60, metrics)
    if "gaitmap-rtskalman" in methods:
        rows["gaitmap default"] = cv.peer_figures(records, "gaitmap-rtskalman")
        if gm60:
            recs60 = [r for t in gm60 for r in run_trial(t, ["gaitmap-rtskalman"], {})]
            rows["gaitmap default @60Hz"] = cv.peer_figures(recs60, "gaitmap-rtskalman")
    for label, table in [("shipped default", default), *rows.items()]:
        for d, figs in table.items():
            for k, v in figs.items():
                cv_records.append({"dataset": d, "trial": "*", "method": label, "metric": k, "value": v, "unit": "m"})
    return summary, cv_records, default, rows


def print_summary(records: list[dict]) -> None:
    metrics_ = [
        "ate_rmse_m",
        "loop_closure_m",
        "loop_closure_pct",
        "stride_length_mae_m",
        "stride_length_bias_m",
        "walking_speed_mae_m_s",
        "runtime_s",
    ]
    rows: dict[tuple[str, str, str], dict[str, float]] = {}
    notes: dict[tuple[str, str, str], str] = {}
    for r in records:
        key = (r["dataset"], r["trial"], r["method"])
        rows.setdefault(key, {})[r["metric"]] = r["value"]
        if r["metric"] in ("unsupported", "failed"):
            notes[key] = f"{r['metric']}: {r['unit']}"[:160]
    short = ["ate", "loop", "loop%", "sl_mae", "sl_bias", "ws_mae", "run_ms", "gm_x"]
    print(f"{'trial':<44}{'method':<34}" + "".join(f"{s:>9}" for s in short))
    for (ds, tr, m), v in rows.items():
        name = f"{ds}__{tr}"[:43]
        if (ds, tr, m) in notes:
            print(f"{name:<44}{m:<34}  {notes[(ds, tr, m)]}")
            continue
        cells = "".join(f"{v[k]:>9.3f}" if k in v else f"{'':>9}" for k in metrics_[:-1])
        run = v.get("runtime_s")
        cells += f"{1e3 * run:>9.2f}" if run is not None else f"{'':>9}"
        # gm_x: how many times faster than gaitmap's RtsKalman (warm, min of repeats) on this trial.
        gm = rows.get((ds, tr, "gaitmap-rtskalman"), {}).get("runtime_s")
        cells += f"{gm / run:>9.1f}" if gm and run else f"{'':>9}"
        if "runtime_cold_s" in v:
            cells += f"   cold {1e3 * v['runtime_cold_s']:.1f} ms"
        print(f"{name:<44}{m:<34}{cells}")
