"""Observations of emitted analysis rows, in time order, as the rules read them (the same
kinds and layout as `analyse.rules.observations` gives for a whole recording), and the
rules of a session by name."""

from __future__ import annotations

import heapq

from ..analyse import rules as rules_mod
from ..analyse.rules import Observation
from ..errors import KinetrackError
from .output import ActivityPiece


def piece_observations(piece: ActivityPiece | None, events: list[dict], days: list[tuple[float, dict]]):
    """Posture runs, ENMO epochs, bouts, events and days of one emission, merged by time."""
    streams: list[list[Observation]] = []
    if piece is not None:
        p = piece.posture
        streams.append(
            rules_mod.posture_runs(p["start_s"], p["posture"], p["nonwear"], 1.0, [float(e["time_s"]) for e in events])
        )
        e = piece.enmo
        streams.append(
            [
                Observation("enmo_epoch", float(s), {"enmo_mg": float(v), "nonwear": bool(nw), "epoch_s": 5.0})
                for s, v, nw in zip(e["start_s"].tolist(), e["enmo_mg"].tolist(), e["nonwear"].tolist())
            ]
        )
        b = piece.bouts
        n = len(b["start_s"]) if b else 0
        streams.append(
            [
                Observation(
                    "bout",
                    float(b["end_s"][i]),
                    {k: (v[i].item() if hasattr(v[i], "item") else v[i]) for k, v in b.items()},
                )
                for i in range(n)
            ]
        )
    streams.append([Observation("event", float(ev["time_s"]), dict(ev)) for ev in events])
    streams.append([Observation("day", float(t), dict(d)) for t, d in days])
    return list(heapq.merge(*streams, key=lambda o: o.time_s))


def shipped_rule_classes() -> dict[str, type]:
    return {type(r).name: type(r) for r in rules_mod.default_rules()}


def make_rules(spec) -> list:
    """Rule objects of a settings' `rules`: None = the shipped ones; names are looked up."""
    if spec is None:
        return rules_mod.default_rules()
    classes = shipped_rule_classes()
    out = []
    for r in spec:
        if isinstance(r, str):
            if r not in classes:
                raise KinetrackError(f"unknown rule {r!r} (shipped: {', '.join(classes)})")
            out.append(classes[r]())
        elif isinstance(r, rules_mod.Rule):
            out.append(r)
        else:
            raise KinetrackError(f"a rule is a Rule object or a shipped rule's name; got {r!r}")
    return out
