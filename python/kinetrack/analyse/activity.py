"""Analysis of a recording chunk by chunk: ENMO and intensity (5-s epochs), posture (1-s
epochs), non-wear (15-min blocks), initial contacts and walking bouts. The algorithms are the
Rust core's; this class only cuts the stream where the result cannot depend on the cut, so
chunked equals one run: epochs are analysed in pieces that end on epoch boundaries, and the
gait detector (contacts, steps, turns) runs on windows of `gait_window_s` on a fixed grid of
device time, each with GAIT_OVERLAP_S of samples on both sides — a window sees the same
samples however the stream was chunked (the detector resamples its buffer onto a grid that
starts at the buffer's first sample, so a buffer cut elsewhere moves contacts by a sample).
`result(until_s, horizon_s)` gives the rows so far without finishing, `trim` drops what no
later row needs: a streaming session emits and bounds memory with these two."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _core
from ..errors import KinetrackError
from . import activity_state, gait
from .activity_state import SAMPLE_COLS as _SAMPLE_COLS
from .activity_state import SAMPLE_NAMES as _SAMPLE_NAMES

ENMO_EPOCH_S = 5.0
POSTURE_EPOCH_S = 1.0
# Inclination on a finer grid times the transitions (sit-to-stand duration) below the posture
# epoch; a power of two, so its epoch grid is exact on every 5-s chunk boundary.
FINE_EPOCH_S = 0.25
GAIT_OVERLAP_S = 10.0
# Span of the gait detector's windows (plus GAIT_OVERLAP_S on each side): long enough that the
# overlap costs little (620 s read per 600 s); a stream that needs contacts sooner passes less.
GAIT_WINDOW_S = 600.0
# Hildebrand et al. 2014, hip-worn, ENMO mg: sedentary < 47.4 ≤ light < 69.1 ≤ moderate < 258.7 ≤ vigorous.
CUT_POINTS_MG = (47.4, 69.1, 258.7)
BAND_NAMES = ("sedentary", "light", "moderate", "vigorous")
POSTURE_NAMES = ("lying", "sitting", "standing", "upright_moving", "transition")


@dataclass
class ActivityResult:
    enmo: dict[str, np.ndarray]  # index, start_s, enmo_mg, band, nonwear
    posture: dict[str, np.ndarray]  # index, start_s, posture (smoothed), raw, inclination_deg, nonwear
    transitions: dict[str, np.ndarray]
    ic_time_s: np.ndarray
    bouts: dict[str, np.ndarray]  # + distance_m, walking_speed_m_s, stride_length_m (gait.bout_distance_speed)
    nonwear_blocks: dict[str, np.ndarray]
    params: dict[str, Any] = field(default_factory=dict)
    steps: dict[str, np.ndarray] = field(default_factory=dict)  # step_start_s, step_end_s, step_length_m
    turns: dict[str, np.ndarray] = field(default_factory=dict)  # core detect_turns columns


def _cat(a: dict | None, b: dict) -> dict:
    return b if a is None else {k: np.concatenate([a[k], b[k]]) for k in b}


def _cat_all(parts: list[dict]) -> dict:
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _take(c: dict, sl: slice) -> dict:
    return {k: v[sl] for k, v in c.items()}


class ActivityAnalyzer:
    def __init__(
        self,
        upright_axis=(0.0, 0.0, 1.0),
        ic_params: dict | None = None,
        posture_params: dict | None = None,
        sensor_height_m: float | None = None,
        acc_range_m_s2: float | None = None,
        height_m: float | None = None,
        gait_window_s: float = GAIT_WINDOW_S,
    ) -> None:
        """`sensor_height_m`: lower-back sensor height for step lengths; `height_m`: the
        person's body height, used when the sensor height is not known
        (`gait.pendulum_length_m`; neither: an adult's 0.93 m — `params` says which,
        `pendulum_length_source`). `acc_range_m_s2`: the accelerometer's range, so steps whose
        samples reach it are flagged (their lengths are cut) per bout and per day.
        `gait_window_s`: the gait detector's window (see the module docstring); contacts are
        decided once GAIT_OVERLAP_S of samples after the window's end are in."""
        if not (np.isfinite(gait_window_s) and gait_window_s > 0):
            raise KinetrackError(f"gait_window_s must be a positive number of seconds; got {gait_window_s!r}")
        self.gait_window_s = float(gait_window_s)
        self.sensor_height_m = sensor_height_m
        self.height_m = height_m
        self._pendulum_m, self._pendulum_source = gait.pendulum_length_m(sensor_height_m, height_m)
        self.acc_range_m_s2 = acc_range_m_s2
        self._steps: list[dict] = []
        self._turns: list[dict] = []
        self.posture_params = {"upright_axis": [float(v) for v in upright_axis], **(posture_params or {})}
        self.ic_params = dict(ic_params or {})
        self._epoch_tail: dict | None = None
        # The samples from GAIT_OVERLAP_S before the undecided gait window on, as the chunks
        # came (views): a window copies only its own span, a saved state joins them.
        self._gait_parts: list[dict] = []
        self._last_t = -np.inf
        self._enmo: list[dict] = []
        self._posture: list[dict] = []
        self._fine: list[tuple[np.ndarray, np.ndarray]] = []
        self._ics: list[np.ndarray] = []
        self._ic_done_s = -np.inf
        self._nonwear = _core.NonwearAccumulator()

    def _fingerprint(self) -> dict[str, Any]:
        """Everything the state depends on: a state is only resumed under the same values."""
        return {
            "posture": self.posture_params,
            "ic": self.ic_params,
            "sensor_height_m": self.sensor_height_m,
            "height_m": self.height_m,
            "acc_range_m_s2": self.acc_range_m_s2,
            "nonwear": self._nonwear.params(),
            "enmo_epoch_s": ENMO_EPOCH_S,
            "posture_epoch_s": POSTURE_EPOCH_S,
            "fine_epoch_s": FINE_EPOCH_S,
            "gait_overlap_s": GAIT_OVERLAP_S,
            "gait_window_s": self.gait_window_s,
            "cut_points_mg": list(CUT_POINTS_MG),
        }

    def get_state(self) -> dict[str, np.ndarray]:
        """The running state as a flat dict of numpy arrays (`activity_state.get_state`), so
        `np.savez(path, **state)` holds it and `set_state(np.load(path))` resumes: adding the
        rest of the recording then equals one run."""
        return activity_state.get_state(self)

    def set_state(self, state) -> None:
        """Resume from `get_state()` (a dict or the mapping `np.load` gives); a state saved
        under other parameters, or a broken one, is a KinetrackError and changes nothing."""
        activity_state.set_state(self, state)

    def add(self, time_s, acc_m_s2, gyr_rad_s, quat) -> None:
        """Add consecutive samples; `quat` sensor→ENU (from the orientation stage)."""
        c = {
            "t": np.asarray(time_s, np.float64),
            "a": np.asarray(acc_m_s2, np.float64),
            "g": np.asarray(gyr_rad_s, np.float64),
            "q": np.asarray(quat, np.float64),
        }
        n = len(c["t"])
        if any(len(v) != n for v in c.values()):
            raise KinetrackError("time_s, acc, gyr and quat must have one row per sample")
        if n == 0:
            return
        # The whole chunk is checked before anything is kept: a refused chunk leaves the
        # analyzer as it was, so the corrected chunk can be added next.
        for k, cols in _SAMPLE_COLS.items():
            want = (n,) if cols == 1 else (n, cols)
            if c[k].shape != want:
                raise KinetrackError(f"{_SAMPLE_NAMES[k]} has shape {c[k].shape}; expected {want}")
            if not np.isfinite(c[k]).all():  # one flat pass; the row is found only on failure
                bad = ~np.isfinite(c[k]) if cols == 1 else ~np.isfinite(c[k]).all(axis=1)
                raise KinetrackError(f"{_SAMPLE_NAMES[k]} row {int(np.argmax(bad))} is not finite")
        if np.any(np.diff(c["t"]) <= 0):
            i = int(np.argmax(np.diff(c["t"]) <= 0)) + 1
            raise KinetrackError(f"time goes backwards or repeats at sample {i} of the chunk")
        if c["t"][0] <= self._last_t:
            raise KinetrackError(f"chunk starts at {c['t'][0]} s, not after the previous chunk's end {self._last_t} s")
        # What the core refuses beyond these checks (units, say) must not leave half a chunk
        # kept either: the running state is put back as it was before the chunk.
        snapshot = self._snapshot()
        try:
            self._add_checked(c)
        except Exception:
            self._restore(snapshot)
            raise

    def _snapshot(self) -> tuple:
        lists = (self._enmo, self._posture, self._fine, self._ics, self._steps, self._turns)
        return (
            tuple(list(x) for x in lists),
            self._epoch_tail,
            list(self._gait_parts),
            self._last_t,
            self._ic_done_s,
        )

    def _restore(self, snap: tuple) -> None:
        lists, self._epoch_tail, self._gait_parts, self._last_t, self._ic_done_s = snap
        self._enmo, self._posture, self._fine, self._ics, self._steps, self._turns = lists

    def _add_checked(self, c: dict) -> None:
        self._last_t = float(c["t"][-1])
        # Epochs complete before the chunk's last epoch boundary are analysed now, the rest kept.
        # Only the epoch the previous tail belongs to is joined to it (a copy of ≤ one epoch);
        # the remainder is analysed in place. Every piece ends on an epoch boundary, so the
        # epochs equal one run.
        t, tail = c["t"], self._epoch_tail
        worn: list[tuple[np.ndarray, np.ndarray]] = []
        last_boundary = np.floor(t[-1] / ENMO_EPOCH_S) * ENMO_EPOCH_S
        if tail is not None and len(tail["t"]) and tail["t"][0] >= last_boundary:
            self._epoch_tail = _cat(tail, c)  # the whole chunk is still in the open epoch
        else:
            cut = int(np.searchsorted(t, last_boundary))
            head = min(cut, int(np.searchsorted(t, (np.floor(t[0] / ENMO_EPOCH_S) + 1) * ENMO_EPOCH_S)))
            self._epochs(_cat(tail, _take(c, slice(0, head))), worn)
            self._epochs(_take(c, slice(head, cut)), worn)
            self._epoch_tail = _take(c, slice(cut, None))
        self._gait_parts.append(c)
        self._gait_windows(self._last_t)
        # The non-wear accumulator (the only running state in the core) takes the pieces last,
        # when nothing else can refuse the chunk (it checks only what `add` checked), so a
        # refused chunk is undone without a copy of its state.
        for t, a in worn:
            self._nonwear.add(t, a)

    def _gait_join(self) -> dict | None:
        """The undecided gait samples as one buffer (None: none yet)."""
        if len(self._gait_parts) > 1:
            self._gait_parts = [_cat_all(self._gait_parts)]
        return self._gait_parts[0] if self._gait_parts else None

    def _gait_drop(self, before_s: float) -> None:
        """Drop the gait samples before `before_s` (no window reads them any more)."""
        parts = self._gait_parts
        while parts and parts[0]["t"][-1] < before_s:
            parts.pop(0)
        if parts:
            i = int(np.searchsorted(parts[0]["t"], before_s))
            if i:
                parts[0] = _take(parts[0], slice(i, None))

    def _gait_span(self, to_s: float) -> dict:
        """The kept gait samples before `to_s` as one buffer (a copy only when they lie in
        more than one chunk)."""
        span = []
        for p in self._gait_parts:
            j = int(np.searchsorted(p["t"], to_s))
            if j:
                span.append(p if j == len(p["t"]) else _take(p, slice(0, j)))
            if j < len(p["t"]):
                break
        return span[0] if len(span) == 1 else _cat_all(span)

    def _next_window_end(self, after_s: float) -> float:
        w = self.gait_window_s
        end = (np.floor(after_s / w) + 1.0) * w
        return end + w if end <= after_s else end  # after_s on the grid but k·W / W rounded below k

    def _epoch_rows(self, d: dict) -> tuple[dict, dict, tuple[np.ndarray, np.ndarray]]:
        enmo = _core.enmo_epochs(d["t"], d["a"], ENMO_EPOCH_S)
        post = _core.classify_posture(d["t"], d["a"], epoch_s=POSTURE_EPOCH_S, **self.posture_params)
        fine = _core.classify_posture(d["t"], d["a"], epoch_s=FINE_EPOCH_S, **self.posture_params)
        return enmo, post, (fine["index"], fine["inclination_deg"].astype(np.float32))

    def _epochs(self, d: dict, nonwear_later: list | None = None) -> None:
        """Keep the epochs of `d` (a piece ending on an epoch boundary, or the last one); its
        samples go to the non-wear accumulator now or, with `nonwear_later`, onto that list."""
        if len(d["t"]) == 0:
            return
        enmo, post, fine = self._epoch_rows(d)
        self._enmo.append(enmo)
        self._posture.append(post)
        self._fine.append(fine)
        if nonwear_later is None:
            self._nonwear.add(d["t"], d["a"])
        else:
            nonwear_later.append((d["t"], d["a"]))

    def _gait_windows(self, complete_to_s: float) -> None:
        """Decide every gait window whose samples are all in: those ending GAIT_OVERLAP_S or
        more before `complete_to_s` (the last sample's time, or a time before which no more
        samples will come). Window k holds the contacts in (k·W, (k+1)·W] and reads the samples
        in [k·W − GAIT_OVERLAP_S, (k+1)·W + GAIT_OVERLAP_S)."""
        w, c = self.gait_window_s, GAIT_OVERLAP_S
        while True:
            done = self._ic_done_s
            if np.isfinite(done) and self._next_window_end(done) + c > complete_to_s:
                return  # no window due
            self._gait_drop(done - c)
            if not self._gait_parts:
                return
            t0 = float(self._gait_parts[0]["t"][0])
            end = self._next_window_end(done if np.isfinite(done) else t0)
            if t0 >= end + c:
                # No sample in this window's reach (a gap): on to the window of the next sample.
                self._ic_done_s = max(done, float(np.floor((t0 - c) / w) * w))
                continue
            if end + c > complete_to_s:
                return
            ics, steps, turns = self._gait_rows(self._gait_span(end + c), done, end, self._ics)
            self._keep_gait(ics, steps, turns)
            self._ic_done_s = float(end)

    def _keep_gait(self, ics: np.ndarray, steps: dict, turns: dict) -> None:
        self._ics.append(ics)
        if steps:
            self._steps.append(steps)
        if turns:
            self._turns.append(turns)

    def _gait_rows(self, g: dict, after_s: float, to_s: float, kept_ics: list) -> tuple[np.ndarray, dict, dict]:
        """Contacts in (after_s, to_s] of the buffer `g`, the steps ending at them and the
        turns whose midpoint lies there (turns are ≤ 10 s long: the GAIT_OVERLAP_S on both sides
        covers a turn's half and the yaw rate's 0.5-Hz low-pass edge, as it covers the step
        model's 1-Hz high-pass edge). The step into the first contact starts at the last
        contact of `kept_ics`, so windowed equals one run."""
        t = g["t"]
        if len(t) <= 3:
            return np.zeros(0), {}, {}
        ict = t[_core.detect_initial_contacts(t, g["a"], g["g"], g["q"], **self.ic_params)]
        new = ict[(ict > after_s) & (ict <= to_s)]
        steps: dict = {}
        if len(new):
            prev = np.zeros(0)
            for part in reversed(kept_ics):  # the last kept contact may be in an earlier part
                if len(part):
                    prev = part[-1:]
                    break
            prev = prev[prev >= t[0]]
            kw = {} if self.acc_range_m_s2 is None else {"acc_range_m_s2": float(self.acc_range_m_s2)}
            steps = gait.step_lengths(t, g["a"], g["q"], np.concatenate([prev, new]), self._pendulum_m, **kw)
        tr = _core.detect_turns(t, g["g"], g["q"])
        mid = 0.5 * (tr["start_s"] + tr["end_s"])
        m = (mid > after_s) & (mid <= to_s)
        return new, steps, {k: v[m] for k, v in tr.items()}

    def finish(self) -> ActivityResult:
        """The result of everything added; the analyzer is spent."""
        if self._epoch_tail is not None:
            self._epochs(self._epoch_tail)
            self._epoch_tail = None
        g = self._gait_join()
        if g is not None:
            lo = int(np.searchsorted(g["t"], self._ic_done_s - GAIT_OVERLAP_S))
            ics, steps, turns = self._gait_rows(_take(g, slice(lo, None)), self._ic_done_s, np.inf, self._ics)
            self._keep_gait(ics, steps, turns)
            self._gait_parts = []
        return self._assemble(self._enmo, self._posture, self._fine, self._ics, self._steps, self._turns, self._nonwear)

    def result(self, until_s: float, horizon_s: float) -> ActivityResult:
        """The rows so far, without finishing: no more samples before `until_s` will come
        (so the epochs and gait windows complete by then are decided, as a later sample would
        decide them), and the rows before `horizon_s` are wanted final. When the decided
        epochs and contacts reach `horizon_s`, nothing else is computed (the rows then depend
        only on the samples); otherwise the open epoch and the undecided gait window are
        analysed on the side, as `finish` would, and not kept."""
        if self._epoch_tail is not None and len(self._epoch_tail["t"]):
            tail = self._epoch_tail
            if (np.floor(tail["t"][0] / ENMO_EPOCH_S) + 1.0) * ENMO_EPOCH_S <= until_s:
                self._epochs(tail)
                self._epoch_tail = None
        self._gait_windows(until_s)
        enmo, post, fine, nonwear = self._enmo, self._posture, self._fine, self._nonwear
        ics, steps, turns = self._ics, self._steps, self._turns
        tail = self._epoch_tail
        if tail is not None and len(tail["t"]) and tail["t"][0] < horizon_s:
            e, p, f = self._epoch_rows(tail)
            enmo, post, fine = [*enmo, e], [*post, p], [*fine, f]
            nonwear = _core.NonwearAccumulator(**self._fingerprint()["nonwear"])
            nonwear.set_state(self._nonwear.get_state())
            nonwear.add(tail["t"], tail["a"])
        g = self._gait_join() if self._ic_done_s < horizon_s else None
        if g is not None and len(g["t"]):
            lo = int(np.searchsorted(g["t"], self._ic_done_s - GAIT_OVERLAP_S))
            i, s, tr = self._gait_rows(_take(g, slice(lo, None)), self._ic_done_s, np.inf, ics)
            ics, steps, turns = [*ics, i], [*steps, s], [*turns, tr]  # empty parts: _assemble drops them
        return self._assemble(enmo, post, fine, ics, steps, turns, nonwear)

    def trim(self, epochs_from_s: float, contacts_from_s: float) -> int:
        """Drop the kept epochs starting before `epochs_from_s` and the contacts, steps (by
        their end) and turns (by their start) before `contacts_from_s`; each series is left
        as one part. Returns the number of contacts dropped."""
        n_ics = 0

        def keep(parts: list[dict], key: str, scale: float, frm: float) -> list[dict]:
            parts = [p for p in parts if p and len(p[key])]
            if not parts:
                return []
            joined = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]} if len(parts) > 1 else parts[0]
            m = np.asarray(joined[key], np.float64) * scale >= frm
            if m.all():
                return [joined]
            return [{k: v[m] for k, v in joined.items()}] if m.any() else []

        self._enmo = keep(self._enmo, "index", ENMO_EPOCH_S, epochs_from_s)
        self._posture = keep(self._posture, "index", POSTURE_EPOCH_S, epochs_from_s)
        fine = keep([{"index": i, "x": x} for i, x in self._fine], "index", FINE_EPOCH_S, epochs_from_s)
        self._fine = [(f["index"], f["x"]) for f in fine]
        before = sum(len(x) for x in self._ics)
        ics = keep([{"t": x} for x in self._ics], "t", 1.0, contacts_from_s)
        self._ics = [f["t"] for f in ics]
        n_ics = before - sum(len(x) for x in self._ics)
        self._steps = keep(self._steps, "step_end_s", 1.0, contacts_from_s)
        self._turns = keep(self._turns, "start_s", 1.0, contacts_from_s)
        return n_ics

    def _assemble(self, enmo_parts, posture_parts, fine_parts, ic_parts, step_parts, turn_parts, nonwear):
        """The result tables of the given kept series (finish's and result's last step)."""
        step_parts = [p for p in step_parts if p]
        turn_parts = [p for p in turn_parts if p]
        if not enmo_parts:
            raise KinetrackError("no samples to analyse")
        cat = lambda parts, k: np.concatenate([p[k] for p in parts])  # noqa: E731
        enmo = {k: cat(enmo_parts, k) for k in ("index", "enmo_mg", "n_samples")}
        post = {k: cat(posture_parts, k) for k in ("index", "posture", "inclination_deg", "acc_std_m_s2", "n_samples")}
        blk_idx, blk_start, blk_nw = nonwear.result()
        enmo["start_s"] = enmo["index"] * ENMO_EPOCH_S
        post["start_s"] = post["index"] * POSTURE_EPOCH_S
        block_s = float(blk_start[1] - blk_start[0]) / float(blk_idx[1] - blk_idx[0]) if len(blk_idx) > 1 else 900.0
        nw_blocks = blk_idx[blk_nw]
        enmo["nonwear"] = np.isin(np.floor(enmo["start_s"] / block_s).astype(np.int64), nw_blocks)
        post["nonwear"] = np.isin(np.floor(post["start_s"] / block_s).astype(np.int64), nw_blocks)
        enmo["band"] = _core.intensity_bands(enmo["enmo_mg"], np.asarray(CUT_POINTS_MG))
        # Non-wear epochs are not postures: transitions are found on the worn epochs only.
        worn = ~post["nonwear"]
        smoothed = np.full(len(post["index"]), 4, dtype=np.int64)
        sm, transitions = _core.postural_transitions(
            post["index"][worn], post["posture"][worn], epoch_s=POSTURE_EPOCH_S, **self.posture_params
        )
        smoothed[worn] = sm
        if len(transitions["start_s"]) and fine_parts:
            fine_start = np.concatenate([f[0] for f in fine_parts]) * FINE_EPOCH_S
            fine_incl = np.concatenate([f[1] for f in fine_parts]).astype(np.float64)
            transitions = _core.refine_transitions(fine_start, fine_incl, FINE_EPOCH_S, transitions)
        post["raw"] = post["posture"]
        post["posture"] = smoothed
        ics = np.concatenate(ic_parts) if ic_parts else np.zeros(0)
        bouts = _core.walking_bouts(ics)
        steps = {
            k: np.concatenate([p[k] for p in step_parts]) if step_parts else np.zeros(0)
            for k in ("step_start_s", "step_end_s", "step_length_m", "clipped")
        }
        steps["clipped"] = steps["clipped"].astype(bool)
        bouts.update(gait.bout_distance_speed(bouts, steps))
        # The step model's pendulum length and whether it was assumed (no sensor height given),
        # on every bout: the gait table says what its lengths and speeds rest on.
        bouts["pendulum_length_m"] = np.full(len(bouts["start_s"]), self._pendulum_m)
        bouts["pendulum_length_assumed"] = np.full(len(bouts["start_s"]), self._pendulum_source != "sensor_height")
        turns = (
            {k: np.concatenate([p[k] for p in turn_parts]) for k in turn_parts[0]}
            if turn_parts
            else {k: np.zeros(0) for k in ("start_s", "end_s", "duration_s", "angle_deg", "peak_rate_deg_s")}
        )
        bouts.update(
            _core.turns_per_bout(turns["start_s"], turns["end_s"], turns["angle_deg"], bouts["start_s"], bouts["end_s"])
        )
        return ActivityResult(
            enmo,
            post,
            transitions,
            ics,
            bouts,
            {"index": blk_idx, "start_s": blk_start, "nonwear": blk_nw},
            {
                "cut_points_mg": list(CUT_POINTS_MG),
                "posture": self.posture_params,
                "ic": self.ic_params or _core.ic_default_params(),
                "sensor_height_m": self._pendulum_m,
                "sensor_height_assumed": self._pendulum_source != "sensor_height",
                "pendulum_length_source": self._pendulum_source,
                "acc_range_m_s2": self.acc_range_m_s2,
            },
            steps,
            turns,
        )


def analyse_arrays(time_s, acc_m_s2, gyr_rad_s, quat, chunk_rows: int = 1 << 18, **kw: Any) -> ActivityResult:
    """One recording held in memory, fed in chunks (as a long recording would be)."""
    an = ActivityAnalyzer(**kw)
    for s in range(0, len(time_s), chunk_rows):
        sl = slice(s, s + chunk_rows)
        an.add(time_s[sl], acc_m_s2[sl], gyr_rad_s[sl], quat[sl])
    return an.finish()
