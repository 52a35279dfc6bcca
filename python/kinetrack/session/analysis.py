"""The analyse stage of a session: the streaming `ActivityAnalyzer` (epochs, posture, non-wear,
contacts, bouts, steps, turns) and the fall detector (`FallStream`), with results emitted as
they become final and memory bounded by the algorithms' windows.

How it stays exact and bounded: on a grid of device time (`emit_every_s`), at checkpoint T
(every sample before T is in), the analyzer gives its rows so far (`ActivityAnalyzer.result`,
no finish, no copy) and the rows between the last emitted horizon and H = T − `settle_s` are
emitted (by then the 60-min non-wear window, posture smoothing and walking bouts around them
are decided). The analyzer then drops epochs older than H − `context_s` (`trim`; contacts,
steps and turns are kept back to the start of any walking bout not yet emitted). The gait
detector's windows sit on a grid of device time of their own (`gait_window_s`, from
`settle_s`: a window and its overlap, plus a bout's break, fit in the settle time), so the
contacts before H + BOUT_MARGIN_S are decided at every checkpoint, and the epochs are complete
up to T when T is a multiple of the 5-s epoch. Then the emitted rows depend only on the
samples — not on the emission grid, nor on how the input was chunked — and a state saved
anywhere resumes exactly. (With a shorter `settle_s` than that, the undecided part is
analysed on the side at each checkpoint, as a finish would, and the rows near H may then
differ by the grid; so may the non-wear flags of rows emitted less than 75 min after them.)
Days are summarised (`analyse.summary.daily_summary`) from the emitted rows once their local
midnight has passed H; only the rows of days not yet summarised are kept."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..analyse.activity import ENMO_EPOCH_S, GAIT_OVERLAP_S, GAIT_WINDOW_S, ActivityAnalyzer
from ..analyse.summary import daily_summary
from ..errors import KinetrackError
from .output import (
    ENMO_COLUMNS,
    NONWEAR_COLUMNS,
    POSTURE_COLUMNS,
    STEP_COLUMNS,
    TRANSITION_COLUMNS,
    TURN_COLUMNS,
    ActivityPiece,
)

# Samples are gathered into blocks of at least this span before the analyzer sees them (its
# gait detector re-reads 10 s of context per block; emissions wait for checkpoints anyway).
FEED_BLOCK_S = 60.0
# Contacts are kept this much before the earliest walking bout not yet emitted (bouts break
# at pauses < 3 s, so nothing further back can join it).
BOUT_MARGIN_S = 10.0


def gait_window_s(settle_s: float) -> float:
    """The gait detector's window for a settle time: the longest (≤ GAIT_WINDOW_S, ≥ one
    epoch) whose overlap and a bout's break still end before the checkpoint, so the contacts
    around the horizon are decided by then (30 s live: 10 s; the 75-min default: 600 s)."""
    return float(min(GAIT_WINDOW_S, max(ENMO_EPOCH_S, settle_s - GAIT_OVERLAP_S - BOUT_MARGIN_S)))


def _rows(table: dict[str, np.ndarray], key: str, lo: float, hi: float) -> dict[str, np.ndarray]:
    v = np.asarray(table[key])
    m = (v >= lo) & (v < hi)
    return {k: np.asarray(x)[m] for k, x in table.items()}


def _columns(table: dict, cols: tuple[str, ...]) -> dict[str, np.ndarray]:
    return {c: np.asarray(table[c]) for c in cols if c in table}


def _plain_event(ev: dict) -> dict:
    return {str(k): (v.item() if hasattr(v, "item") else v) for k, v in dict(ev).items()}


class AnalysisStage:
    def __init__(self, settings, acc_range_m_s2: float | None) -> None:
        self.settings = settings
        self.every_s = float(settings.emit_every_s)
        self.settle_s = float(settings.settle_s)
        self.context_s = float(settings.context_s)
        self.kw = {
            "upright_axis": tuple(settings.upright_axis),
            "sensor_height_m": settings.sensor_height_m,
            "height_m": settings.height_m,
            "acc_range_m_s2": acc_range_m_s2,
            "gait_window_s": gait_window_s(self.settle_s),
        }
        self.an = ActivityAnalyzer(**self.kw)
        self.falls = None
        self.falls_problem: str | None = None
        if settings.with_falls:
            try:
                from ..analyse.falls import FallStream

                self.falls = FallStream()
            except Exception as exc:  # noqa: BLE001 - a missing model is reported, not fatal
                self.falls_problem = f"fall detection unavailable: {exc}"
        else:
            self.falls_problem = "fall detection skipped"
        self.first_t = -math.inf  # the first sample's time (-inf: none yet, or a state without it)
        self.last_t = -math.inf
        self.emitted_to = -math.inf
        self.open_bout_start = math.inf
        self.ic_base = 0
        self.pending_events: list[dict] = []
        # Emitted rows of the days not yet summarised, as the pieces came (joined only when a
        # day is summarised or the state saved), and the days they touch.
        self._unsummarised: list[ActivityPiece] = []
        self._pending_days: set[int] = set()
        self.params: dict = {}
        self.finished = False
        self._buf: list[tuple[np.ndarray, ...]] = []
        self._log: list[tuple[str, Any]] = []

    # --- feeding --------------------------------------------------------------------------

    def add(self, t, a, g, q) -> list[tuple[str, Any]]:
        """Add samples (time increasing). Returns what happened, in order: ("detected",
        events) when the fall detector decided events, ("emit", (piece, events, days)) when
        a checkpoint emitted settled rows."""
        if len(t) == 0:
            return self._take_log()
        k = np.floor(t / self.every_s)
        prev_k = math.floor(self.last_t / self.every_s) if math.isfinite(self.last_t) else k[0]
        ks = np.concatenate([[prev_k], k])
        cross = np.flatnonzero(np.diff(ks) > 0)  # sample i starts a later grid cell
        start = 0
        for i in cross:
            self._feed(t[start:i], a[start:i], g[start:i], q[start:i])
            start = int(i)
            self._checkpoint(float(k[i]) * self.every_s)
        self._feed(t[start:], a[start:], g[start:], q[start:])
        return self._take_log()

    def _take_log(self) -> list[tuple[str, Any]]:
        log, self._log = self._log, []
        return log

    def detect(self, t, a, g) -> list[tuple[str, Any]]:
        """The fall detector on calibrated samples as they arrive, before orientation is
        estimated (it needs none): a fall is decided seconds after the impact also while the
        estimator's start-up window holds the first samples back. Every sample reaches it once,
        in order, whatever the chunking, so the events equal those of one run."""
        if self.falls is None or len(t) == 0:
            return []
        new = [_plain_event(e) for e in self.falls.update(t, a, g)]
        if not new:
            return []
        self.pending_events.extend(new)
        return [("detected", new)]

    def _feed(self, t, a, g, q) -> None:
        if len(t) == 0:
            return
        # The analyzer gets blocks of at least FEED_BLOCK_S (the fall detector has seen the
        # samples already, in `detect`).
        self._buf.append((t, a, g, q))
        if not math.isfinite(self.last_t):
            self.first_t = float(t[0])
        self.last_t = float(t[-1])
        if self.last_t - float(self._buf[0][0][0]) >= FEED_BLOCK_S:
            self._flush()

    def _flush(self) -> None:
        if not self._buf:
            return
        if len(self._buf) == 1:  # a block as large as FEED_BLOCK_S came whole: no copy
            t, a, g, q = self._buf[0]
        else:
            t, a, g, q = (np.concatenate([b[i] for b in self._buf]) for i in range(4))
        self._buf = []
        self.an.add(t, a, g, q)

    # --- emitting -------------------------------------------------------------------------

    def _checkpoint(self, T: float):
        hi = T - self.settle_s
        if hi <= self.emitted_to or not math.isfinite(self.last_t):
            return None
        if hi <= self.first_t:
            # Nothing before the horizon yet (a new stream's first settle_s): no row, event or
            # day can be emitted, so the finish on a copy is skipped; the analyzer is fed and the
            # horizon moves as at a full checkpoint, so every later emission is the same.
            self._flush()
            self.emitted_to = hi
            return None
        self._flush()
        try:
            r = self.an.result(until_s=T, horizon_s=hi + BOUT_MARGIN_S)
        except KinetrackError:  # no epochs kept (a long gap): nothing but events to emit
            r = None
        self._log.append(("emit", self._emit(r, hi)))
        # Drop from the analyzer what no later emission needs.
        ep_from = hi - self.context_s
        self.ic_base += self.an.trim(ep_from, min(ep_from, self.open_bout_start) - BOUT_MARGIN_S)

    def finish(self) -> list[tuple[str, Any]]:
        if self.finished:
            return []
        self.finished = True
        self._flush()
        try:
            r = self.an.finish()
        except KinetrackError:
            r = None
        self._log.append(("emit", self._emit(r, math.inf)))
        return self._take_log()

    def _emit(self, r, hi: float):
        lo = self.emitted_to
        if r is not None:
            if not self.params:
                self.params = r.params
            bouts = _rows(r.bouts, "end_s", lo, hi)
            for key in ("first_ic", "last_ic"):
                if key in bouts:
                    bouts[key] = bouts[key] + self.ic_base
            later = r.bouts["end_s"] >= hi
            self.open_bout_start = float(np.min(r.bouts["start_s"][later])) if later.any() else math.inf
            ics = np.asarray(r.ic_time_s)
            piece = ActivityPiece(
                enmo=_rows(_columns(r.enmo, ENMO_COLUMNS), "start_s", lo, hi),
                posture=_rows(_columns(r.posture, POSTURE_COLUMNS), "start_s", lo, hi),
                transitions=_rows(_columns(r.transitions, TRANSITION_COLUMNS), "start_s", lo, hi),
                ic_time_s=ics[(ics >= lo) & (ics < hi)],
                bouts=bouts,
                steps=_rows(_columns(r.steps, STEP_COLUMNS), "step_end_s", lo, hi),
                turns=_rows(_columns(r.turns, TURN_COLUMNS), "start_s", lo, hi),
                nonwear_blocks=_rows(_columns(r.nonwear_blocks, NONWEAR_COLUMNS), "start_s", lo, hi),
            )
        else:
            self.open_bout_start = math.inf
            piece = None
        events = sorted((e for e in self.pending_events if e["time_s"] < hi), key=lambda e: e["time_s"])
        self.pending_events = [e for e in self.pending_events if e["time_s"] >= hi]
        self.emitted_to = hi
        if piece is not None:
            self._add_unsummarised(piece)
        days = self._days(hi)
        return piece, events, days

    def _add_unsummarised(self, piece: ActivityPiece) -> None:
        self._unsummarised.append(piece)
        for tab in (piece.enmo, piece.posture):
            if len(tab.get("start_s", ())):
                self._pending_days.update(int(d) for d in np.unique(self._day(tab["start_s"])))

    @property
    def unsummarised(self) -> ActivityPiece | None:
        """The emitted rows of the days not yet summarised, as one piece."""
        if len(self._unsummarised) > 1:
            self._unsummarised = [ActivityPiece.concat(self._unsummarised)]
        return self._unsummarised[0] if self._unsummarised else None

    def _day(self, start_s: np.ndarray) -> np.ndarray:
        return self.settings.day_of(start_s)

    def day_end_s(self, day: int) -> float:
        return self.settings.day_start_s(day + 1)

    def _days(self, hi: float) -> list[dict]:
        """Summaries of the days whose local midnight has passed the horizon (and no walking
        bout begun that day is still open)."""
        limit = min(hi, self.open_bout_start)
        done = [d for d in sorted(self._pending_days) if self.day_end_s(d) <= limit]
        if not done:
            return []
        last = max(done)
        cut = self.day_end_s(last)
        keep, take = _split(self.unsummarised, cut)
        self._unsummarised, self._pending_days = [keep], {d for d in self._pending_days if d > last}
        first = int(min(done))
        mids = np.array([self.settings.day_start_s(d) for d in range(first, last + 2)])
        rows = daily_summary(take.result(self.params), midnights_s=mids)
        for r in rows:
            r["day"] = int(r["day"]) + first
        return [r for r in rows if r["day"] <= last]

    # --- state ----------------------------------------------------------------------------

    def get_state(self) -> dict[str, Any]:
        shapes = ((0,), (0, 3), (0, 3), (0, 4))
        buf = [np.concatenate([b[i] for b in self._buf]) if self._buf else np.zeros(s) for i, s in enumerate(shapes)]
        return {
            "buffer": {"time_s": buf[0], "acc_m_s2": buf[1], "gyr_rad_s": buf[2], "quat": buf[3]},
            "analyzer": self.an.get_state(),
            "falls": None if self.falls is None else self.falls.get_state(),
            "falls_problem": self.falls_problem,
            "first_t": self.first_t,
            "last_t": self.last_t,
            "emitted_to": self.emitted_to,
            "open_bout_start": self.open_bout_start,
            "ic_base": self.ic_base,
            "pending_events": [dict(e) for e in self.pending_events],
            "unsummarised": None if self.unsummarised is None else self.unsummarised.to_state(),
            "params": self.params,
            "finished": self.finished,
        }

    def set_state(self, st: dict[str, Any]) -> None:
        b = st["buffer"]
        t = np.asarray(b["time_s"], np.float64)
        self._buf = (
            [
                (
                    t,
                    *(
                        np.asarray(b[k], np.float64).reshape(-1, w)
                        for k, w in (("acc_m_s2", 3), ("gyr_rad_s", 3), ("quat", 4))
                    ),
                )
            ]
            if len(t)
            else []
        )
        self.an.set_state(st["analyzer"])
        if self.falls is not None:
            if st["falls"] is None:
                raise KinetrackError("session state has no fall-detector state but the settings run it")
            self.falls.set_state(st["falls"])
        self.falls_problem = st["falls_problem"]
        self.first_t = float(st.get("first_t", -math.inf))  # older states: no skipping
        self.last_t = float(st["last_t"])
        self.emitted_to = float(st["emitted_to"])
        self.open_bout_start = float(st["open_bout_start"])
        self.ic_base = int(st["ic_base"])
        self.pending_events = [dict(e) for e in st["pending_events"]]
        self._unsummarised, self._pending_days = [], set()
        if st["unsummarised"] is not None:
            self._add_unsummarised(ActivityPiece.from_state(st["unsummarised"]))
        self.params = dict(st["params"])
        self.finished = bool(st["finished"])


def _split(p: ActivityPiece, cut_s: float) -> tuple[ActivityPiece, ActivityPiece]:
    """(rows at or after cut_s, rows before) by each table's time key (bouts by start)."""
    keys = {
        "enmo": "start_s",
        "posture": "start_s",
        "transitions": "start_s",
        "bouts": "start_s",
        "steps": "step_start_s",
        "turns": "start_s",
        "nonwear_blocks": "start_s",
    }
    after: dict[str, Any] = {}
    before: dict[str, Any] = {}
    for name, key in keys.items():
        tab = getattr(p, name)
        if not tab:
            after[name], before[name] = {}, {}
            continue
        m = np.asarray(tab[key]) >= cut_s
        after[name] = {k: np.asarray(v)[m] for k, v in tab.items()}
        before[name] = {k: np.asarray(v)[~m] for k, v in tab.items()}
    ic = np.asarray(p.ic_time_s)
    after["ic_time_s"], before["ic_time_s"] = ic[ic >= cut_s], ic[ic < cut_s]
    return ActivityPiece(**after), ActivityPiece(**before)
