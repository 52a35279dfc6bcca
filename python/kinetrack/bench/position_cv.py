"""Leave-one-dataset-out choice of the foot navigation default (issue 16), part of
`kinetrack bench position`.

A *setting* is a foot method with a grid of free parameters (detector and integration). For
every grid point the setting runs on every foot trial; per foot dataset (gaitmap example,
x-io, PyShoe VICON) the figures are the median and 90th percentile over its trials of the
trajectory error (ATE) and, for a closed walk, the loop closure. How far a dataset is from the
goals is one number, the *goal ratio* (the largest of ATE median / 0.05 m, ATE p90 / 0.20 m,
short-loop closure / 0.015 m; ≤ 1 meets every goal).

- in-sample: the grid point with the smallest worst goal ratio over all three datasets;
- held out (leave one dataset out): the point chosen that way on two datasets, scored on the
  third;
- the setting's cross-validated score is its worst held-out fold; the shipped default is the
  setting with the best such score, with its point chosen on all three datasets.

One setting, one parameter set for every dataset, rate and speed: nothing here switches on a
trial or a dataset. The records are flat `{dataset, trial, method, metric, value, unit}` rows with
`trial = "*"` (a dataset's aggregate).
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..estimate.methods import position_method_for
from ..estimate.position import estimate_position
from ..io.reference_trial import ReferenceTrial

log = logging.getLogger(__name__)

FOOT_DATASETS = ("gaitmap-example", "xio-gait-tracking", "pyshoe-vicon")
#: Issue 16's goals: ATE median and 90th percentile per dataset, short closed loop.
GOALS_M = {"ate_median_m": 0.05, "ate_p90_m": 0.20, "loop_closure_m": 0.015}


@dataclass(frozen=True)
class Setting:
    name: str
    #: Position method (`estimate.methods.POSITION_METHODS`).
    method: str
    #: Free parameters: name → candidate values (every combination is a grid point).
    grid: dict[str, tuple[Any, ...]] = field(default_factory=dict)
    fixed: dict[str, Any] = field(default_factory=dict)

    def points(self) -> list[dict[str, Any]]:
        keys = list(self.grid)
        return [dict(self.fixed, **dict(zip(keys, vals))) for vals in itertools.product(*self.grid.values())]


#: What is cross-validated. `max_range` 0 is the detector without the range cap (the previous
#: default); `jerk_ref_m_s3` 0 is linear drift removal.
SETTINGS = (
    Setting(
        "zupt-stride",
        "zupt-stride",
        {
            "max_range": (0.0, 1e3, 3e3),
            "alpha": (0.25, 0.3, 0.35),
            "jerk_ref_m_s3": (0.0, 1000.0, 3000.0),
            "tilt_window_s": (1.5, 3.0),
        },
    ),
    Setting("zupt", "zupt", {"max_range": (0.0, 1e3, 3e3), "alpha": (0.25, 0.3)}),
)


def trial_figures(trial: ReferenceTrial, method: str, params: dict[str, Any], metrics: Callable) -> dict[str, float]:
    res = estimate_position(trial.time_s, trial.acc_m_s2, trial.gyr_rad_s, trial.placement, method=method, **params)
    if res.qc["status"] != "ok":
        return {}
    return {k: v for k, v, _ in metrics(trial, (res.time_s, res.pos_m))}


def dataset_figures(per_trial: Iterable[dict[str, float]]) -> dict[str, float]:
    """Median / 90th percentile ATE over a dataset's trials, its loop closure (median) and its
    median stride-length MAE. A trial without a figure its dataset's other trials have (the
    method failed or was refused there) counts as an infinite error."""
    rows = list(per_trial)

    def vals(key: str) -> np.ndarray | None:
        if not any(key in r for r in rows):
            return None
        return np.array([r.get(key, np.inf) for r in rows])

    out: dict[str, float] = {}
    if (a := vals("ate_rmse_m")) is not None:
        out["ate_median_m"] = _percentile(a, 50)
        out["ate_p90_m"] = _percentile(a, 90)
    if (lc := vals("loop_closure_m")) is not None:
        out["loop_closure_m"] = _percentile(lc, 50)
    if (sl := vals("stride_length_mae_m")) is not None:
        out["stride_mae_median_m"] = _percentile(sl, 50)
    return out


def _percentile(x: np.ndarray, q: float) -> float:
    """numpy's linear percentile, infinite where it would interpolate towards a failed trial."""
    finite = x[np.isfinite(x)]
    if not len(finite):
        return float("inf")
    v = float(np.percentile(np.where(np.isfinite(x), x, 2 * finite.max() + 1.0), q))
    return v if v <= finite.max() else float("inf")


def goal_ratio(figs: dict[str, float]) -> float:
    r = [figs[k] / g for k, g in GOALS_M.items() if k in figs]
    return max(r) if r else float("inf")


def choose(table: list[dict[str, dict[str, float]]], datasets: Iterable[str]) -> int:
    """Index of the grid point with the smallest worst goal ratio over `datasets`."""
    ds = list(datasets)
    return int(np.argmin([max(goal_ratio(t.get(d, {})) for d in ds) for t in table]))


def evaluate(
    trials: list[ReferenceTrial], metrics: Callable, settings: Iterable[Setting] = SETTINGS
) -> tuple[list[dict], dict[str, Any]]:
    """Run every setting's grid on the foot trials; returns (records, summary). The summary holds,
    per setting, the in-sample point and figures and the held-out fold of each dataset, and the
    name and point of the setting that is best on its worst held-out fold."""
    foot = [t for t in trials if t.placement == "foot" and t.dataset in FOOT_DATASETS]
    present = [d for d in FOOT_DATASETS if any(t.dataset == d for t in foot)]
    records: list[dict] = []
    summary: dict[str, Any] = {"settings": {}, "datasets": present}
    for s in settings:
        points = s.points()
        table = []
        for i, p in enumerate(points):
            log.info("cv %s point %d/%d %s", s.name, i + 1, len(points), p)
            per = {d: [trial_figures(t, s.method, p, metrics) for t in foot if t.dataset == d] for d in present}
            table.append({d: dataset_figures(v) for d, v in per.items()})
        ins = choose(table, present)
        entry: dict[str, Any] = {"in_sample": {"params": points[ins], "figures": table[ins]}, "held_out": {}}
        for d in present:
            j = choose(table, [x for x in present if x != d]) if len(present) > 1 else ins
            entry["held_out"][d] = {"params": points[j], "figures": table[j][d], "goal_ratio": goal_ratio(table[j][d])}
        entry["worst_held_out"] = max(f["goal_ratio"] for f in entry["held_out"].values())
        summary["settings"][s.name] = entry
        for d in present:
            for kind, figs in (("in_sample", table[ins][d]), ("held_out", entry["held_out"][d]["figures"])):
                for k, v in figs.items():
                    unit = "m"
                    records.append(
                        {
                            "dataset": d,
                            "trial": "*",
                            "method": f"cv:{s.name}",
                            "metric": f"{kind}_{k}",
                            "value": v,
                            "unit": unit,
                        }
                    )
    best = min(summary["settings"], key=lambda n: summary["settings"][n]["worst_held_out"])
    summary["best"] = {"setting": best, "params": summary["settings"][best]["in_sample"]["params"]}
    return records, summary


def default_figures(trials: list[ReferenceTrial], metrics: Callable) -> dict[str, dict[str, float]]:
    """The shipped foot default (no parameters given) per foot dataset."""
    method = position_method_for("foot")
    return {
        d: dataset_figures(trial_figures(t, method, {}, metrics) for t in trials if t.dataset == d)
        for d in FOOT_DATASETS
        if any(t.dataset == d for t in trials)
    }


def peer_figures(records: list[dict], method: str) -> dict[str, dict[str, float]]:
    """Per-dataset figures of a method from the per-trial records of the same run."""
    per: dict[str, dict[str, dict[str, float]]] = {}
    for r in records:
        if r["method"] == method and r["dataset"] in FOOT_DATASETS and r["trial"] != "*":
            per.setdefault(r["dataset"], {}).setdefault(r["trial"], {})[r["metric"]] = r["value"]
    return {d: dataset_figures(v.values()) for d, v in per.items()}


def _cells(figs: dict[str, float]) -> str:
    def f(k: str) -> str:
        return f"{figs[k]:>8.3f}" if k in figs else f"{'':>8}"

    return f("ate_median_m") + f("ate_p90_m") + f("loop_closure_m") + f("stride_mae_median_m")


def print_cv(summary: dict[str, Any], default: dict[str, dict[str, float]], peers: dict[str, dict]) -> None:
    head = f"{'setting':<28}{'dataset':<20}{'kind':<10}" + "".join(
        f"{s:>8}" for s in ("ate_med", "ate_p90", "loop", "sl_mae")
    )
    print("\nfoot: per dataset (median / p90 over its trials); held out = parameters chosen on the other two")
    print(head + "  ratio  parameters")
    for name, e in summary["settings"].items():
        for d in summary["datasets"]:
            ins, ho = e["in_sample"], e["held_out"][d]
            print(
                f"{name:<28}{d:<20}{'in-sample':<10}{_cells(ins['figures'][d])}  {goal_ratio(ins['figures'][d]):5.2f}"
            )
            print(f"{'':<28}{d:<20}{'held-out':<10}{_cells(ho['figures'])}  {ho['goal_ratio']:5.2f}  {ho['params']}")
        print(
            f"{name:<28}worst held-out goal ratio {e['worst_held_out']:.2f}; in-sample parameters {e['in_sample']['params']}"
        )
    for label, table in [("shipped default", default), *peers.items()]:
        for d, figs in table.items():
            print(f"{label:<28}{d:<20}{'':<10}{_cells(figs)}  {goal_ratio(figs):5.2f}")
    b = summary["best"]
    print(f"best on the worst held-out fold: {b['setting']} with {b['params']} (chosen on all foot datasets)")
    same = default == summary["settings"][b["setting"]]["in_sample"]["figures"]
    print(f"the shipped default gives {'the same' if same else 'OTHER'} figures as that choice")
