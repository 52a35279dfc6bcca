"""`Session`: one device's stream through decode → calibrate → estimate → analyse → rules,
fed byte chunks or sample blocks, emitting what completed at each call, its whole state
saved and restored as plain data (docs/architecture.md, the contract in notes)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..analyse.sleep import SleepEpochs
from ..constants import CLIP_THRESHOLD, GRAVITY_M_S2, clipped
from ..errors import KinetrackError
from .analysis import AnalysisStage
from .decode import DecodeStage, SampleGate, check_samples
from .estimate import EstimateStage
from .observe import make_rules, piece_observations
from .output import SampleBlock, SessionOutput
from .settings import SessionSettings

STATE_FORMAT = "kinetrack.Session/1"
G_M_S2 = GRAVITY_M_S2  # kinetrack.constants
# A sample at or beyond this fraction of the measurement range counts as clipped.
CLIP_LEVEL = CLIP_THRESHOLD  # kinetrack.constants (`clipped`)
# With `batch_s` > 0, bytes are decoded once this many are pending.
BATCH_BYTES = 1 << 16


def _load_profile(profile):
    from ..calibrate import load_profile

    return load_profile(profile)


class Session:
    def __init__(self, profile: Any = "thesis-nelson2005", settings: SessionSettings | None = None) -> None:
        self.settings = settings if settings is not None else SessionSettings()
        if not isinstance(self.settings, SessionSettings):
            raise KinetrackError("settings must be a SessionSettings")
        self.profile = _load_profile(profile)
        self._decode: DecodeStage | None = None  # built on the first bytes (sample feeds need none)
        self._gate = SampleGate()
        s = self.settings
        self._estimate = EstimateStage(
            s.placement, s.variant, s.orientation_method, s.startup, s.filter_params, position=s.position
        )
        prof = self.profile.to_dict()
        acc_g = (prof.get("acc") or {}).get("range_g")
        gyr = (prof.get("gyr") or {}).get("range_rad_s")
        if s.ranges_from_profile:
            self.acc_range_m_s2 = float(acc_g) * G_M_S2 if acc_g else None
            self.gyr_range_rad_s = float(gyr) if gyr else None
        else:
            self.acc_range_m_s2, self.gyr_range_rad_s = s.acc_range_m_s2, s.gyr_range_rad_s
        self._analysis = AnalysisStage(s, self.acc_range_m_s2) if s.analyse else None
        # The sleep method's 5-s epochs (median angle-z, gravity direction), computed per block
        # and handed out as they complete (`SessionOutput.sleep`): the state keeps only the
        # open epoch's samples.
        self._sleep = SleepEpochs() if s.analyse else None
        self.rules = make_rules(s.rules)
        self._clip = {f"{n}_{ax}": 0 for n in ("acc", "gyr") for ax in "xyz"}
        self._counts = {"samples_in": 0, "samples": 0, "observations": 0, "alerts": 0, "days": 0}
        self._finished = False
        self._bytes = bytearray()  # with batch_s: bytes not yet decoded
        self._last_qc: dict | None = None
        self._held: list[tuple[np.ndarray, ...]] = []  # with batch_s: samples not yet estimated

    # --- public -------------------------------------------------------------------------

    @property
    def wire_format(self) -> str:
        return self.profile.wire_format

    def feed_bytes(self, chunk: bytes | bytearray | memoryview) -> SessionOutput:
        """Raw wire bytes, any chunking (a frame may be cut anywhere)."""
        self._check_open()
        if not isinstance(chunk, (bytes, bytearray, memoryview)):
            raise KinetrackError(f"feed_bytes takes bytes; got {type(chunk).__name__}")
        if self.settings.batch_s > 0:
            self._bytes.extend(chunk)
            if len(self._bytes) < BATCH_BYTES:
                return SessionOutput(qc=self._cached_qc())  # nothing decoded: counters as they were
            chunk, self._bytes = bytes(self._bytes), bytearray()
        t, a, g = self._decoder().feed(chunk)
        return self._process(t, a, g)

    def feed_samples(self, time_s, acc_m_s2, gyr_rad_s, *, drop_unordered: bool = False) -> SessionOutput:
        """An already-decoded SI block: time_s (N,), acc_m_s2 (N, 3), gyr_rad_s (N, 3), time
        increasing within and across blocks; NaN, inf or impossible values are a ValueError.
        `drop_unordered`: samples whose time does not increase (a recording's damaged ticks)
        are dropped and counted (`qc["samples_dropped_time"]`) instead of refused."""
        self._check_open()
        t, a, g = check_samples(time_s, acc_m_s2, gyr_rad_s, ordered=not drop_unordered)
        if not drop_unordered and len(t) and t[0] <= self._gate.last_t:
            raise KinetrackError(
                f"block starts at {t[0]} s, not after the previous block's last sample {self._gate.last_t} s"
            )
        return self._process(t, a, g)

    def finish(self) -> SessionOutput:
        """End of stream: decode the pending bytes and flush open windows, epochs and days."""
        self._check_open()
        parts = []
        if self._bytes:
            chunk, self._bytes = bytes(self._bytes), bytearray()
            parts.append(self._process(*self._decoder().feed(chunk)))
        if self._decode is not None:
            parts.append(self._process(*self._decode.finish()))
        parts.append(self._run(*self._take_held()))
        tracks = self._estimate.finish()
        out = self._emit_tracks(tracks)
        if self._analysis is not None:
            out = self._with_emissions(out, self._analysis.finish())
        if self._sleep is not None:
            out.sleep = SessionOutput.merge_sleep([out.sleep, self._sleep.finish()])
        self._finished = True
        out.qc = self.qc()
        parts.append(out)
        return SessionOutput.merge(parts)

    def _cached_qc(self) -> dict[str, Any]:
        if self._last_qc is None:
            self._last_qc = self.qc()
        return dict(self._last_qc)

    def qc(self) -> dict[str, Any]:
        """Cumulative counters: decoder (frames, bytes, framing/CRC errors, gaps, tick outliers,
        ...), samples kept and dropped, clipped samples per channel, outputs so far."""
        q: dict[str, Any] = {}
        if self._decode is not None:
            q.update(self._decode.stats())
            q["bytes"] = self._decode.bytes_in
        q.update(self._counts)
        q["samples_dropped_time"] = self._gate.dropped_time
        q["last_time_s"] = self._gate.last_t if math.isfinite(self._gate.last_t) else None
        q["clipped"] = dict(self._clip)
        n = max(self._counts["samples_in"] - self._gate.dropped_time, 0)
        for name, r in (("acc", self.acc_range_m_s2), ("gyr", self.gyr_range_rad_s)):
            if r and n:
                for ax in "xyz":
                    q[f"clip_fraction_{name}_{ax}"] = self._clip[f"{name}_{ax}"] / n
        if self._analysis is not None:
            e = self._analysis.emitted_to
            q["analysed_to_s"] = e if math.isfinite(e) else (q["last_time_s"] if e > 0 else None)
            if self._analysis.falls_problem:
                q["falls"] = self._analysis.falls_problem
        if self._estimate.startup_report is not None:
            q["startup"] = self._estimate.startup_report
        q["method"] = dict(self._estimate.method)
        self._last_qc = q
        return dict(q)

    @property
    def analysis_params(self) -> dict:
        return {} if self._analysis is None else dict(self._analysis.params)

    @property
    def day_offset_s(self) -> float:
        return self.settings.day_offset_s

    # --- pipeline -----------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._finished:
            raise KinetrackError("the session is finished; start a new one")

    def _decoder(self) -> DecodeStage:
        if self._decode is None:
            self._decode = DecodeStage(self.profile)
        return self._decode

    def _process(self, t, a, g) -> SessionOutput:
        self._counts["samples_in"] += len(t)
        t, a, g = self._gate.apply(t, a, g)
        for name, x, r in (("acc", a, self.acc_range_m_s2), ("gyr", g, self.gyr_range_rad_s)):
            if r and len(x):
                at_rails = clipped(x, r)
                if not at_rails.any():  # the usual case: one flat pass, no per-axis reduction
                    continue
                hits = np.count_nonzero(at_rails, axis=0)
                for i, ax in enumerate("xyz"):
                    self._clip[f"{name}_{ax}"] += int(hits[i])
        if self.settings.batch_s > 0:
            if len(t):
                self._held.append((t, a, g))
            if not self._held or self._held[-1][0][-1] - self._held[0][0][0] < self.settings.batch_s:
                out = SessionOutput()
                out.qc = self.qc()
                return out
            t, a, g = self._take_held()
        return self._run(t, a, g)

    def _take_held(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        held, self._held = self._held, []
        if not held:
            return np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3))
        return tuple(np.concatenate([h[i] for h in held]) for i in range(3))

    def _take_held_copy(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if not self._held:
            return np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3))
        return tuple(np.concatenate([h[i] for h in self._held]) for i in range(3))

    def _run(self, t, a, g) -> SessionOutput:
        # The fall detector sees the samples before the estimator (which may hold them back
        # for its start-up window): a fall alert needs no orientation.
        detected = self._analysis.detect(t, a, g) if self._analysis is not None else []
        out = self._emit_tracks(self._estimate.add(t, a, g), detected)
        out.qc = self.qc()
        return out

    def _emit_tracks(self, estimated, detected: list | None = None) -> SessionOutput:
        out = SessionOutput()
        if estimated is None or len(estimated[0]) == 0:
            return self._with_emissions(out, detected) if detected else out
        tracks, blk = estimated
        self._counts["samples"] += len(tracks)
        out.tracks = tracks
        out.samples = SampleBlock(tracks.time_s, blk["a"], blk["g"], tracks.quat, tracks.down_sensor)
        if self._analysis is not None:
            ems = self._analysis.add(tracks.time_s, blk["a"], blk["g"], tracks.quat)
            out = self._with_emissions(out, [*(detected or []), *ems])
        if self._sleep is not None:
            out.sleep = self._take_sleep(tracks.time_s, blk["a"])
        return out

    def _take_sleep(self, t, a) -> dict | None:
        """Add a block to the sleep epochs and take the epochs it completed (the state keeps
        only the open epoch's samples)."""
        self._sleep.add(t, a)
        st = self._sleep.get_state()
        if not len(st["index"]):
            return None
        self._sleep.set_state(
            {
                "epoch_s": st["epoch_s"],
                "index": np.zeros(0, np.int64),
                "angle_z_deg": np.zeros(0),
                "gravity": np.zeros((0, 3)),
                "tail_t": st["tail_t"],
                "tail_a": st["tail_a"],
            }
        )
        return {k: st[k] for k in ("epoch_s", "index", "angle_z_deg", "gravity")}

    def _with_emissions(self, out: SessionOutput, log) -> SessionOutput:
        """Outputs of the analysis log: detected fall events go to the fast rules at once
        (an alert seconds after the event), settled rows to the other rules as observations."""
        from ..analyse.rules import Observation
        from .output import ActivityPiece

        fast = set(self.settings.fast_rules)
        pieces = []
        for kind, item in log:
            if kind == "detected":
                for ev in item:
                    o = Observation("event", float(ev["time_s"]), dict(ev))
                    for r in self.rules:
                        if r.name in fast:
                            out.alerts.extend(r.observe(o))
                continue
            piece, events, days = item
            if piece is not None:
                pieces.append(piece)
            dated = [(self._analysis.day_end_s(d["day"]), d) for d in days]
            obs = piece_observations(piece, events, dated)
            out.observations.extend(obs)
            for o in obs:
                for r in self.rules:
                    if r.name not in fast:
                        out.alerts.extend(r.observe(o))
            out.days.extend(days)
            out.events.extend(events)
        out.activity = ActivityPiece.concat([out.activity, *pieces])
        self._counts["observations"] += len(out.observations)
        self._counts["alerts"] += len(out.alerts)
        self._counts["days"] += len(out.days)
        return out

    # --- state --------------------------------------------------------------------------

    def get_state(self) -> dict[str, Any]:
        """The whole running state as plain data (JSON types and numpy arrays)."""
        return {
            "format": STATE_FORMAT,
            "profile": self.profile.to_dict(),
            "settings": self.settings.to_dict(),
            "decode": None if self._decode is None else self._decode.get_state(),
            "gate": self._gate.get_state(),
            "estimate": self._estimate.get_state(),
            "analysis": None if self._analysis is None else self._analysis.get_state(),
            "sleep": None if self._sleep is None else self._sleep.get_state(),
            "rules": [{"name": r.name, "state": r.get_state()} for r in self.rules],
            "clip": dict(self._clip),
            "pending_bytes": np.frombuffer(bytes(self._bytes), np.uint8).copy(),
            "held": dict(zip(("time_s", "acc_m_s2", "gyr_rad_s"), self._take_held_copy())),
            "counts": dict(self._counts),
            "finished": self._finished,
        }

    @classmethod
    def from_state(cls, state: dict[str, Any], rules: list | None = None) -> Session:
        """A session that continues where `state` (from `get_state`) stopped. Shipped rules
        are rebuilt by name; pass `rules` (objects) to restore rules of your own."""
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            raise KinetrackError(
                f"not a session state (format {state.get('format') if isinstance(state, dict) else state!r}, expected {STATE_FORMAT!r})"
            )
        try:
            settings = SessionSettings.from_dict(state["settings"], rules=rules)
            s = cls(state["profile"], settings)
            if state["decode"] is not None:
                s._decoder().set_state(state["decode"])
            s._gate.set_state(state["gate"])
            s._estimate.set_state(state["estimate"])
            if s._analysis is not None:
                s._analysis.set_state(state["analysis"])
            # A state saved before sleep epochs were kept has none: they start afresh.
            if s._sleep is not None and state.get("sleep") is not None:
                s._sleep.set_state(state["sleep"])
            saved = state["rules"]
            if [r["name"] for r in saved] != [r.name for r in s.rules]:
                raise KinetrackError(
                    f"session state has rules {[r['name'] for r in saved]}, the session {[r.name for r in s.rules]}"
                )
            for r, st in zip(s.rules, saved):
                r.set_state(st["state"])
            s._clip = {k: int(v) for k, v in state["clip"].items()}
            s._bytes = bytearray(np.asarray(state["pending_bytes"], np.uint8).tobytes())
            h = state["held"]
            ht = np.asarray(h["time_s"], np.float64)
            if len(ht):
                s._held = [
                    (
                        ht,
                        np.asarray(h["acc_m_s2"], np.float64).reshape(-1, 3),
                        np.asarray(h["gyr_rad_s"], np.float64).reshape(-1, 3),
                    )
                ]
            s._counts = {k: int(v) for k, v in state["counts"].items()}
            s._finished = bool(state["finished"])
        except KinetrackError:
            raise
        except (KeyError, TypeError, ValueError) as e:
            raise KinetrackError(f"session state is incomplete or damaged: {e!r}") from None
        return s

    def __repr__(self) -> str:
        return f"Session(profile={self.profile.name!r}, wire_format={self.wire_format!r}, placement={self.settings.placement!r})"
