"""What a session emits per call: `SessionOutput` (samples, tracks, observations, alerts, QC,
days, and the analysis rows completed since the last call) and its parts."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

# Columns of the analysis tables a session emits, per table (as `ActivityResult` holds them).
ENMO_COLUMNS = ("index", "start_s", "enmo_mg", "n_samples", "band", "nonwear")
POSTURE_COLUMNS = ("index", "start_s", "posture", "raw", "inclination_deg", "acc_std_m_s2", "n_samples", "nonwear")
TRANSITION_COLUMNS = ("start_s", "end_s", "from", "to")
STEP_COLUMNS = ("step_start_s", "step_end_s", "step_length_m", "clipped")
TURN_COLUMNS = ("start_s", "end_s", "duration_s", "angle_deg", "peak_rate_deg_s")
NONWEAR_COLUMNS = ("index", "start_s", "nonwear")


@dataclass
class SampleBlock:
    """Calibrated samples with their orientation: time (N,), acc/gyr (N,3) SI, quat (N,4)
    [w,x,y,z] sensor→ENU, down_sensor (N,3) earth's down seen from the sensor."""

    time_s: np.ndarray
    acc_m_s2: np.ndarray
    gyr_rad_s: np.ndarray
    quat: np.ndarray
    down_sensor: np.ndarray

    def __len__(self) -> int:
        return int(self.time_s.shape[0])

    @staticmethod
    def concat(blocks: list[SampleBlock | None]) -> SampleBlock | None:
        blocks = [b for b in blocks if b is not None and len(b)]
        if not blocks:
            return None
        names = ("time_s", "acc_m_s2", "gyr_rad_s", "quat", "down_sensor")
        return SampleBlock(**{n: np.concatenate([getattr(b, n) for b in blocks]) for n in names})


@dataclass
class ActivityPiece:
    """Analysis rows that became final in one call: the tables of `ActivityResult` (ENMO and
    posture epochs, transitions, contacts, bouts, steps, turns, non-wear blocks) restricted to
    the emitted span. Concatenated in order they give the recording's `ActivityResult`."""

    enmo: dict[str, np.ndarray]
    posture: dict[str, np.ndarray]
    transitions: dict[str, np.ndarray]
    ic_time_s: np.ndarray
    bouts: dict[str, np.ndarray]
    steps: dict[str, np.ndarray]
    turns: dict[str, np.ndarray]
    nonwear_blocks: dict[str, np.ndarray]

    _TABLES = ("enmo", "posture", "transitions", "bouts", "steps", "turns", "nonwear_blocks")

    @classmethod
    def concat(cls, pieces: list[ActivityPiece | None]) -> ActivityPiece | None:
        pieces = [p for p in pieces if p is not None]
        if not pieces:
            return None
        out: dict[str, Any] = {"ic_time_s": np.concatenate([p.ic_time_s for p in pieces])}
        for name in cls._TABLES:
            tabs = [getattr(p, name) for p in pieces if getattr(p, name)]
            out[name] = {k: np.concatenate([t[k] for t in tabs]) for k in tabs[0]} if tabs else {}
        return cls(**out)

    def result(self, params: dict | None = None):
        """This piece as an `ActivityResult` (what the summaries and the HTML report read)."""
        from ..analyse.activity import ActivityResult

        return ActivityResult(
            self.enmo,
            self.posture,
            self.transitions,
            self.ic_time_s,
            self.bouts,
            self.nonwear_blocks,
            dict(params or {}),
            self.steps,
            self.turns,
        )

    def to_state(self) -> dict[str, Any]:
        st: dict[str, Any] = {"ic_time_s": np.asarray(self.ic_time_s, np.float64)}
        for name in self._TABLES:
            st[name] = {k: np.asarray(v) for k, v in getattr(self, name).items()}
        return st

    @classmethod
    def from_state(cls, st: dict[str, Any]) -> ActivityPiece:
        return cls(
            ic_time_s=np.asarray(st["ic_time_s"], np.float64),
            **{name: {k: np.asarray(v) for k, v in st[name].items()} for name in cls._TABLES},
        )


@dataclass
class SessionOutput:
    """Everything completed since the previous call (every field present, possibly empty);
    `qc` is cumulative."""

    samples: SampleBlock | None = None
    observations: list = field(default_factory=list)
    alerts: list = field(default_factory=list)
    qc: dict = field(default_factory=dict)
    days: list[dict] = field(default_factory=list)
    activity: ActivityPiece | None = None  # the analysis rows behind the observations
    tracks: Any = None  # estimate.tracks.Tracks of `samples` (bias, rest, velocity, position)
    events: list[dict] = field(default_factory=list)  # fall detector events emitted (also observations)
    # Sleep epochs completed (analyse.sleep.SleepEpochs: epoch_s, index, angle_z_deg, gravity).
    sleep: dict | None = None

    @staticmethod
    def merge_sleep(parts: list[dict | None]) -> dict | None:
        """Consecutive sleep-epoch pieces as one (what `render_report(sleep_epochs=...)` takes)."""
        parts = [p for p in parts if p is not None and len(p["index"])]
        if not parts:
            return None
        out = {k: np.concatenate([np.asarray(p[k]) for p in parts]) for k in ("index", "angle_z_deg", "gravity")}
        return {"epoch_s": np.asarray(parts[0]["epoch_s"]), **out}

    @staticmethod
    def merge(outputs: list[SessionOutput]) -> SessionOutput:
        """The outputs of consecutive calls as one (QC of the last)."""
        from ..estimate.tracks import Tracks

        tracks = [o.tracks for o in outputs if o.tracks is not None and len(o.tracks)]
        return SessionOutput(
            samples=SampleBlock.concat([o.samples for o in outputs]),
            observations=[x for o in outputs for x in o.observations],
            alerts=[x for o in outputs for x in o.alerts],
            qc=dict(outputs[-1].qc) if outputs else {},
            days=[x for o in outputs for x in o.days],
            activity=ActivityPiece.concat([o.activity for o in outputs]),
            tracks=Tracks.concatenate(tracks) if tracks else None,
            events=[x for o in outputs for x in o.events],
            sleep=SessionOutput.merge_sleep([o.sleep for o in outputs]),
        )
