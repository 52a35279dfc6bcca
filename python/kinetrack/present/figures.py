"""The thesis's result figures (Nelson 2005, §6) from a recording or a simulation, plus an
orientation-error plot against ground truth.

- Fig. 6-1: raw traces of walking with gravity subtracted — three specific forces and three rates
  against sample number (bottom axis) and time from the device tick (top axis).
- Fig. 6-2: the estimated attitude through the four rotations as 3-D arrows: one arrowhead per
  sample at the direction the device faces (its x axis in ENU), a barb to a second point marking
  its "top" (its z axis); shafts only on the first and last arrow of each series of motion.
- Fig. 6-3: the estimated "down" vector's components in the sensor frame over time (truth dashed).
- error: inclination error against the simulator's ground truth.

Each function draws with matplotlib's object API on the Agg canvas (no pyplot state, no display)
and returns what it drew, read back from the artists, so tests check the picture's content.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..constants import GRAVITY_M_S2
from ..errors import KinetrackError
from ..estimate.tracks import Tracks, down_in_sensor

G_M_S2 = GRAVITY_M_S2  # kinetrack.constants
AXES = ("x", "y", "z")
COLORS = ("tab:red", "tab:green", "tab:blue")
# The thesis device's body rates: x = roll, y = pitch, z = yaw (process_data.m).
RATE_NAMES = ("roll (x)", "pitch (y)", "yaw (z)")
# |ω − bias| above this is hand or body motion, not gyro noise (0.05 °/s/√Hz ≈ 0.005 rad/s at 30 Hz).
MOTION_RAD_S = 0.3


@dataclass
class Source:
    """What the figures are drawn from: calibrated samples, the estimate, optional truth."""

    label: str
    time_s: np.ndarray
    acc_m_s2: np.ndarray
    gyr_rad_s: np.ndarray
    tracks: Tracks
    truth_quat: np.ndarray | None = None  # (N, 4) aligned to the samples, NaN rows where missing

    def __post_init__(self) -> None:
        n = self.time_s.shape[0]
        for name in ("acc_m_s2", "gyr_rad_s"):
            if getattr(self, name).shape != (n, 3):
                raise KinetrackError(f"{name} has shape {getattr(self, name).shape}, expected ({n}, 3)")
        if len(self.tracks) != n:
            raise KinetrackError(f"tracks have {len(self.tracks)} samples but the data has {n}")
        if self.truth_quat is not None and not np.isfinite(self.truth_quat).any():
            self.truth_quat = None

    @property
    def has_truth(self) -> bool:
        return self.truth_quat is not None


@dataclass
class Plotted:
    figure: str
    path: Path
    data: dict[str, np.ndarray] = field(default_factory=dict)


def _new_figure(width_in: float, height_in: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def gravity_removed(acc_m_s2: np.ndarray, down_sensor: np.ndarray) -> np.ndarray:
    """Specific force minus gravity's reaction, in the sensor frame: a + g·d (d = down in sensor).

    At rest the accelerometer reads −g·d (specific force points up), so this is ≈ 0 at rest and the
    body's own acceleration in motion — the thesis's "gravity subtracted" traces."""
    return np.asarray(acc_m_s2, dtype=np.float64) + G_M_S2 * np.asarray(down_sensor, dtype=np.float64)


def motion_segments(
    time_s: np.ndarray,
    gyr_rad_s: np.ndarray,
    bias_rad_s: np.ndarray | None = None,
    threshold_rad_s: float = MOTION_RAD_S,
    min_gap_s: float = 0.3,
    min_len_s: float = 0.3,
) -> list[tuple[int, int]]:
    """Runs of motion as [start, stop) sample ranges: the "series" of Fig. 6-2.

    Pauses shorter than `min_gap_s` join their neighbours; runs shorter than `min_len_s` are
    dropped as twitches."""
    rate = np.asarray(gyr_rad_s, dtype=np.float64)
    if bias_rad_s is not None:
        rate = rate - bias_rad_s
    moving = np.linalg.norm(rate, axis=1) > threshold_rad_s
    edges = np.flatnonzero(np.diff(np.r_[0, moving.astype(np.int8), 0]))
    runs = [[int(a), int(b)] for a, b in zip(edges[::2], edges[1::2])]
    merged: list[list[int]] = []
    for run in runs:
        if merged and time_s[run[0]] - time_s[merged[-1][1] - 1] < min_gap_s:
            merged[-1][1] = run[1]
        else:
            merged.append(run)
    return [(a, b) for a, b in merged if time_s[b - 1] - time_s[a] >= min_len_s]


def motion_span(src: Source, *, acc_dev_m_s2: float = 0.5, gyr_rad_s: float = 0.1) -> tuple[int, int]:
    """First and last sample that are clearly not rest: |a| off g by more than `acc_dev_m_s2`
    or a rate above `gyr_rad_s` (walking's trunk sway is ≈ 0.15 rad/s); the whole if none."""
    rate = np.linalg.norm(src.gyr_rad_s - src.tracks.gyr_bias_rad_s, axis=1)
    dev = np.abs(np.linalg.norm(src.acc_m_s2, axis=1) - G_M_S2)
    moving = np.flatnonzero((rate > gyr_rad_s) | (dev > acc_dev_m_s2))
    return (int(moving[0]), int(moving[-1])) if moving.size else (0, src.time_s.shape[0] - 1)


def _window(src: Source, window_s: tuple[float, float] | None, span_s: float) -> slice:
    t = src.time_s
    if window_s is None:
        start = max(t[0], t[motion_span(src)[0]] - 0.5)
        window_s = (start, start + span_s)
    a, b = np.searchsorted(t, window_s[0]), np.searchsorted(t, window_s[1], side="right")
    if b - a < 2:
        raise KinetrackError(f"the window {window_s[0]:.2f}–{window_s[1]:.2f} s holds fewer than two samples")
    return slice(int(a), int(b))


def raw_traces(src: Source, path: Path, window_s: tuple[float, float] | None = None, span_s: float = 6.5) -> Plotted:
    """Fig. 6-1. By default a `span_s` window starting just before the first motion."""
    sl = _window(src, window_s, span_s)
    sample = np.arange(src.time_s.shape[0])[sl]
    t = src.time_s[sl]
    acc = gravity_removed(src.acc_m_s2[sl], src.tracks.down_sensor[sl])
    gyr = src.gyr_rad_s[sl]
    fig = _new_figure(9.0, 9.5)
    axes = fig.subplots(6, 1, sharex=True)
    for i in range(3):
        axes[i].plot(sample, acc[:, i], color=COLORS[i], lw=1.0, label=f"{AXES[i]}-acc − gravity")
        axes[i].set_ylabel(f"{AXES[i]}-acc\n(m/s²)")
        axes[3 + i].plot(sample, gyr[:, i], color=COLORS[i], lw=1.0, label=f"{RATE_NAMES[i]} rate")
        axes[3 + i].set_ylabel(f"{RATE_NAMES[i].split()[0]} rate\n(rad/s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.axhline(0.0, color="0.4", lw=0.6)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("sample number")
    # Time comes from the device tick and the rate is irregular, so the top axis is a mapping,
    # not a constant scale factor.
    s_f, t_f = sample.astype(float), t - t[0]
    top = axes[0].secondary_xaxis("top", functions=(lambda s: np.interp(s, s_f, t_f), lambda x: np.interp(x, t_f, s_f)))
    top.set_xlabel("time from window start (s, from device tick)")
    fig.suptitle(f"Fig. 6-1 — raw traces with gravity subtracted: {src.label}")
    drawn = {
        "sample": axes[0].lines[0].get_xdata(),
        "acc_free_m_s2": np.column_stack([axes[i].lines[0].get_ydata() for i in range(3)]),
        "gyr_rad_s": np.column_stack([axes[3 + i].lines[0].get_ydata() for i in range(3)]),
        "time_s": t,
    }
    return Plotted("6-1", _save(fig, path), drawn)


def _axes_in_earth(quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from .. import _core

    n = quat.shape[0]
    facing = _core.quat_rotate(quat, np.broadcast_to([1.0, 0.0, 0.0], (n, 3)))
    top = _core.quat_rotate(quat, np.broadcast_to([0.0, 0.0, 1.0], (n, 3)))
    return np.asarray(facing), np.asarray(top)


def _heading_aligned(truth_facing: np.ndarray, est_facing: np.ndarray) -> np.ndarray:
    """Truth rotated about Up so its first facing direction has the estimate's heading: a
    six-axis filter's heading is arbitrary, and only the shape of the trail is comparable."""
    a = np.arctan2(est_facing[0, 1], est_facing[0, 0]) - np.arctan2(truth_facing[0, 1], truth_facing[0, 0])
    c, s = np.cos(a), np.sin(a)
    out = truth_facing.copy()
    out[:, 0] = c * truth_facing[:, 0] - s * truth_facing[:, 1]
    out[:, 1] = s * truth_facing[:, 0] + c * truth_facing[:, 1]
    return out


def orientation_arrows(src: Source, path: Path, barb: float = 0.14) -> Plotted:
    """Fig. 6-2: one arrowhead per sample of each series of motion (plus the rest before/after)."""
    segs = motion_segments(src.time_s, src.gyr_rad_s, src.tracks.gyr_bias_rad_s)
    if not segs:
        segs = [(0, src.time_s.shape[0])]
    facing, top = _axes_in_earth(src.tracks.quat)
    fig = _new_figure(8.5, 8.0)
    ax = fig.add_subplot(projection="3d")
    cmap = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink")
    tips, tops, series = [], [], []
    for k, (a, b) in enumerate(segs):
        c = cmap[k % len(cmap)]
        p, u = facing[a:b], top[a:b]
        q = p + barb * (u - 0.6 * p)  # the "second point": back from the tip, toward the top
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color=c, lw=0.8, alpha=0.5)
        ax.scatter(
            p[:, 0], p[:, 1], p[:, 2], color=c, s=9, depthshade=False, label=f"series {k + 1} (samples {a}–{b - 1})"
        )
        for j in range(p.shape[0]):
            ax.plot([p[j, 0], q[j, 0]], [p[j, 1], q[j, 1]], [p[j, 2], q[j, 2]], color=c, lw=0.7)
        ax.scatter(q[:, 0], q[:, 1], q[:, 2], color="k", s=3, depthshade=False)
        for j in (0, p.shape[0] - 1):  # shafts only on the first and last of each series
            ax.plot([0, p[j, 0]], [0, p[j, 1]], [0, p[j, 2]], color=c, lw=2.0)
        tips.append(p), tops.append(q), series.append(np.full(p.shape[0], k))
    if src.has_truth:
        ok = np.all(np.isfinite(src.truth_quat), axis=1)
        tf = _heading_aligned(_axes_in_earth(src.truth_quat[ok])[0], facing[ok])
        ax.plot(
            tf[:, 0],
            tf[:, 1],
            tf[:, 2],
            color="0.3",
            ls="--",
            lw=1.0,
            label="truth: facing direction (heading aligned at start)",
        )
    ax.scatter([], [], color="k", s=3, label="second point: device top")
    ax.plot([], [], color="0.2", lw=2.0, label="shaft: first/last of a series")
    for vec, name in (((1.1, 0, 0), "E"), ((0, 1.1, 0), "N"), ((0, 0, 1.1), "Up")):
        ax.plot([0, vec[0]], [0, vec[1]], [0, vec[2]], color="0.6", lw=0.6)
        ax.text(*vec, name, color="0.4")
    # A cube around the origin and everything drawn: equal scales, so angles look like angles.
    pts = np.vstack([np.concatenate(tips), np.concatenate(tops), np.zeros((1, 3))])
    centre = (pts.max(axis=0) + pts.min(axis=0)) / 2
    half = max(0.6, (pts.max(axis=0) - pts.min(axis=0)).max() / 2 + 0.1)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("East (unit vector)"), ax.set_ylabel("North (unit vector)"), ax.set_zlabel("Up (unit vector)")
    ax.view_init(elev=22, azim=-58)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(
        f"Fig. 6-2 — estimated attitude: direction the device faces (x axis) per sample\n"
        f"{src.label}; {src.tracks.method.get('orientation', '')}",
        fontsize=10,
    )
    drawn = {"facing": np.concatenate(tips), "top_point": np.concatenate(tops), "series": np.concatenate(series)}
    return Plotted("6-2", _save(fig, path), drawn)


def _shade_rest(ax, t: np.ndarray, rest: np.ndarray, label: bool) -> None:
    edges = np.flatnonzero(np.diff(np.r_[0, rest.astype(np.int8), 0]))
    for k, (a, b) in enumerate(zip(edges[::2], edges[1::2])):
        ax.axvspan(t[a], t[b - 1], color="0.85", lw=0, label="filter: at rest" if label and k == 0 else None)


def down_vector(src: Source, path: Path) -> Plotted:
    """Fig. 6-3: components of the estimated down vector in the sensor frame, from 2 s before the
    first motion to 4 s after the last (so the correction at rest afterwards shows)."""
    first, last = motion_span(src)
    sl = _window(src, (src.time_s[first] - 2.0, src.time_s[last] + 4.0), 0.0)
    t, d = src.time_s[sl], src.tracks.down_sensor[sl]
    fig = _new_figure(9.0, 4.8)
    ax = fig.add_subplot()
    _shade_rest(ax, t, src.tracks.rest[sl], label=True)
    for i in range(3):
        ax.plot(t, d[:, i], color=COLORS[i], lw=1.3, zorder=2.5, label=f"down {AXES[i]} (estimate)")
    drawn = {
        "sample": np.arange(src.time_s.shape[0])[sl],
        "time_s": t,
        "down": np.column_stack([ax.lines[i].get_ydata() for i in range(3)]),
    }
    if src.has_truth:
        dt = np.full_like(d, np.nan)
        ref = src.truth_quat[sl]
        ok = np.all(np.isfinite(ref), axis=1)
        dt[ok] = down_in_sensor(ref[ok])
        for i in range(3):
            # Wide and pale underneath, so the estimate stays readable where the two agree.
            ax.plot(
                t, dt[:, i], color=COLORS[i], lw=3.0, ls="--", alpha=0.4, zorder=1.5, label=f"down {AXES[i]} (truth)"
            )
        drawn["down_truth"] = dt
    ax.set_xlabel("time (s, from device tick)")
    ax.set_ylabel("component of unit down vector (sensor frame)")
    ax.set_ylim(-1.1, 1.1)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    ax.set_title(f'Fig. 6-3 — estimated "down" vector: {src.label}; {src.tracks.method.get("orientation", "")}')
    return Plotted("6-3", _save(fig, path), drawn)


def orientation_error(src: Source, path: Path) -> Plotted:
    """Inclination error of the estimate against the ground truth, with its RMSE and maximum."""
    from .truth import error_stats_deg, inclination_error_rad

    if not src.has_truth:
        raise KinetrackError("the orientation-error plot needs ground truth (a simulation or --truth DIR)")
    err = np.degrees(inclination_error_rad(src.tracks.quat, src.truth_quat))
    stats = error_stats_deg(np.radians(err))
    fig = _new_figure(9.0, 4.2)
    ax = fig.add_subplot()
    _shade_rest(ax, src.time_s, src.tracks.rest, label=True)
    ax.plot(src.time_s, err, color="tab:red", lw=1.2, label="inclination error")
    ax.axhline(stats["rmse_deg"], color="tab:red", ls=":", lw=1.0, label=f"RMSE {stats['rmse_deg']:.2f}°")
    ax.set_xlabel("time (s, from device tick)")
    ax.set_ylabel("inclination error (°)")
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(
        f"Inclination error against ground truth: {src.label}; {src.tracks.method.get('orientation', '')}\n"
        f"RMSE {stats['rmse_deg']:.2f}°, max {stats['max_deg']:.2f}° over {stats['samples']} samples",
        fontsize=10,
    )
    return Plotted("error", _save(fig, path), {"time_s": src.time_s, "inclination_error_deg": err})


FIGURES: dict[str, tuple[str, Callable[[Source, Path], Plotted]]] = {
    "6-1": ("fig6-1-raw-traces.png", raw_traces),
    "6-2": ("fig6-2-orientation-arrows.png", orientation_arrows),
    "6-3": ("fig6-3-down-vector.png", down_vector),
    "error": ("orientation-error.png", orientation_error),
}


def figure_names(spec: str, has_truth: bool) -> list[str]:
    """`all` → every figure (the error plot only with truth); else the one named."""
    if spec == "all":
        return [k for k in FIGURES if k != "error" or has_truth]
    if spec not in FIGURES:
        raise KinetrackError(f"unknown figure {spec!r}; choose one of {', '.join([*FIGURES, 'all'])}")
    return [spec]


def make_figures(src: Source, spec: str, out_dir: str | Path) -> list[Plotted]:
    out_dir = Path(out_dir)
    return [FIGURES[name][1](src, out_dir / FIGURES[name][0]) for name in figure_names(spec, src.has_truth)]
