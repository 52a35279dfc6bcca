"""Piecewise motion from keyframes: hold or move every channel by C² smoothsteps."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .signals import Sig, ramp_sequence

CHANNELS = ("yaw", "pitch", "roll", "twist", "x", "y", "z")


@dataclass(frozen=True)
class Segment:
    """`duration_s` spent moving from the previous pose to `pose` (a hold if nothing changes).

    `pose` gives new values (angles in degrees, positions in metres) for some of `CHANNELS`;
    unspecified channels keep their value.
    """

    duration_s: float
    label: str
    pose: dict[str, float]


def run(
    t: np.ndarray, start: dict[str, float], segments: list[Segment], t0: float = 0.0
) -> tuple[dict[str, Sig], np.ndarray, list[tuple[float, float, str]]]:
    """Channel signals (angles in radians), per-sample labels and the segment spans.

    Samples before `t0` get the first segment's label; after the last segment, its label.
    """
    unknown = set(start) - set(CHANNELS) | {k for s in segments for k in s.pose} - set(CHANNELS)
    if unknown:
        raise ValueError(f"unknown keyframe channels {sorted(unknown)}; known: {CHANNELS}")
    level = {c: float(start.get(c, 0.0)) for c in CHANNELS}
    moves: dict[str, list[tuple[float, float, float]]] = {c: [] for c in CHANNELS}
    labels = np.empty(len(t), dtype="<U12")
    labels[:] = segments[0].label if segments else "rest"
    spans = []
    now = t0
    for seg in segments:
        if seg.duration_s <= 0:
            raise ValueError(f"segment {seg.label!r} has duration_s {seg.duration_s} <= 0")
        for c, value in seg.pose.items():
            if value != level[c]:
                moves[c].append((now, seg.duration_s, float(value)))
                level[c] = float(value)
        labels[t >= now] = seg.label
        spans.append((now, now + seg.duration_s, seg.label))
        now += seg.duration_s
    sigs = {}
    for c in CHANNELS:
        s = ramp_sequence(t, float(start.get(c, 0.0)), moves[c])
        sigs[c] = s * (np.pi / 180.0) if c in ("yaw", "pitch", "roll", "twist") else s
    return sigs, labels, spans
