#!/usr/bin/env python3
"""Figure for docs/falls.md: a typical false alarm of the fall detector next to a real fall.

The false alarm is taken from a `kinetrack bench falls --cv` output (the most frequent
activity code among the held-out false alarms at 200 Hz, its highest-probability alarm);
without --bench, the trial given by --false-alarm. The fall (--fall) defaults to a backward
fall when trying to sit down (F11), the fall most like sitting down hard. Shown per trial, as
read (nominal count conversion): |a| with the 1.6 g trigger, |ω|, and the trunk's tilt from
its direction in the trial's first second (both trials start standing).

    .venv/bin/python scripts/plot_falls_false_alarm.py --bench cv.json --out docs/figures/falls_false_alarm.png
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))

from kinetrack.constants import GRAVITY_M_S2  # noqa: E402
from kinetrack.io.import_sisfall import SAMPLE_RATE_HZ, read_trial  # noqa: E402
from kinetrack.paths import data_dir  # noqa: E402


def typical_false_alarm(bench: Path) -> tuple[str, float, str]:
    """(trial, time in trial, label) of the most frequent code's most confident alarm."""
    recs = [
        r for r in json.loads(bench.read_text()) if r.get("metric") == "alarm_threshold" and r["dataset"] == "sisfall"
    ]
    alarms = [a for r in recs for a in r.get("false_alarm_list", [])]
    if not alarms:
        raise SystemExit(f"{bench}: no false alarms listed (run `kinetrack bench falls --cv`)")
    code = collections.Counter(a["code"] for a in alarms).most_common(1)[0][0]
    a = max((a for a in alarms if a["code"] == code), key=lambda a: a["probability"])
    n = sum(x["code"] == code for x in alarms)
    return (
        a["trial"],
        a["time_in_trial_s"],
        f"false alarm: {a['trial']} (p = {a['probability']:.2f}; {code}: {n} of {len(alarms)} held-out false alarms)",
    )


def panel(axes, trial: str, t_mark: float | None, title: str, root: Path) -> None:
    subject = trial.split("_")[1]
    tr = read_trial(next((root / subject).glob(trial + ".txt*")))
    t = np.arange(len(tr.acc_m_s2)) / SAMPLE_RATE_HZ
    acc, gyr = tr.acc_m_s2, tr.gyr_rad_s
    am = np.linalg.norm(acc, axis=1) / GRAVITY_M_S2
    # Low-pass gravity (1 s), tilt from the first second's direction.
    k = int(SAMPLE_RATE_HZ)
    lp = np.vstack([np.convolve(acc[:, i], np.ones(k) / k, mode="same") for i in range(3)]).T
    up = acc[:k].mean(axis=0)
    tilt = np.degrees(np.arccos(np.clip(lp @ up / (np.linalg.norm(lp, axis=1) * np.linalg.norm(up)), -1, 1)))
    if t_mark is None:
        t_mark = float(t[np.argmax(am)])
    axes[0].plot(t, am, lw=0.7)
    axes[0].axhline(1.6, color="r", lw=0.6, ls="--", label="trigger 1.6 g")
    axes[0].set_ylabel("|a| (g)")
    axes[0].set_title(title, fontsize=9)
    axes[0].legend(loc="upper left", fontsize=7)
    axes[1].plot(t, np.linalg.norm(gyr, axis=1), lw=0.7, color="C1")
    axes[1].set_ylabel("|ω| (rad/s)")
    axes[2].plot(t, tilt, lw=0.9, color="C2")
    axes[2].axhline(60, color="k", lw=0.6, ls=":", label="60°: horizontal")
    axes[2].set_ylim(0, 120)
    axes[2].set_ylabel("tilt from standing (°)")
    axes[2].set_xlabel("time in trial (s)")
    axes[2].legend(loc="upper left", fontsize=7)
    for ax in axes:
        ax.axvspan(t_mark, t_mark + 3.0, color="0.85", zorder=0)  # the 3 s the detector waits
        ax.axvline(t_mark, color="k", lw=0.6)
        ax.grid(lw=0.3)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bench", type=Path, help="a `kinetrack bench falls --cv` JSON output")
    ap.add_argument("--false-alarm", default="D10_SE08_R05", help="ADL trial (without --bench)")
    ap.add_argument("--fall", default="F11_SA05_R01", help="fall trial")
    ap.add_argument("--data", type=Path, default=data_dir() / "sisfall")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "figures" / "falls_false_alarm.png")
    args = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if args.bench:
        fa_trial, fa_t, fa_title = typical_false_alarm(args.bench)
    else:
        fa_trial, fa_t, fa_title = args.false_alarm, None, f"ADL: {args.false_alarm}"
    fig, ax = plt.subplots(3, 2, figsize=(11, 6.5), sharex="col")
    panel(ax[:, 0], fa_trial, fa_t, fa_title, args.data)
    panel(ax[:, 1], args.fall, None, f"fall: {args.fall}", args.data)
    fig.suptitle("impact (line) and the 3 s the detector waits before deciding (grey)", fontsize=9)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=90)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
