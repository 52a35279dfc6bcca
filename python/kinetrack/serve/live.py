"""What a live server session is: the shipped and user rules it runs, its settings (settle and
emission grid shortened for live use), JSON-safe outputs, and the provisional posture/ENMO of
the latest samples for a patient watched live."""

from __future__ import annotations

import math
from datetime import datetime, timezone

import numpy as np

from ..session import SessionSettings

# The server's sessions emit observations this soon after their moment (device time); the
# session's default (75 min, what the non-wear decision needs to equal batch) is for files.
LIVE_SETTLE_S = 30.0
LIVE_EMIT_EVERY_S = 5.0
LIVE_CONTEXT_S = 900.0
POSTURES = ("lying", "sitting", "standing", "walking", "transition")


def plain(x):
    """JSON-safe: numpy scalars/arrays to Python, NaN/inf to None."""
    if isinstance(x, dict):
        return {str(k): plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    if hasattr(x, "tolist"):
        return plain(x.tolist())
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def now_values(time_s: np.ndarray, acc_m_s2: np.ndarray, upright_axis) -> dict:
    """Provisional posture and ENMO of the latest samples (for a patient watched live): the
    analyzer's own epoch classifiers (kinetrack core) on the last posture epoch and the last
    ENMO epoch the block reaches, unsmoothed and before non-wear — what the settled `posture`
    and `enmo_mg` (LIVE_SETTLE_S later) will usually say, seconds after the samples."""
    from .. import _core
    from ..analyse.activity import ENMO_EPOCH_S, POSTURE_EPOCH_S

    out: dict = {"posture_now": None, "enmo_mg_now": None}
    if len(time_s) < 2:
        return out
    p = _core.classify_posture(time_s, acc_m_s2, epoch_s=POSTURE_EPOCH_S, upright_axis=[float(v) for v in upright_axis])
    if len(p["index"]):
        k = int(np.argmax(np.asarray(p["n_samples"])[::-1]))  # the latest of the fullest epochs
        code = int(np.asarray(p["posture"])[::-1][k])
        out["posture_now"] = POSTURES[code] if 0 <= code < len(POSTURES) else None
    e = _core.enmo_epochs(time_s, acc_m_s2, ENMO_EPOCH_S)
    if len(e["index"]):
        v = float(np.asarray(e["enmo_mg"])[-1])
        out["enmo_mg_now"] = v if math.isfinite(v) else None
    return out


def load_rules(spec: str | None) -> list:
    """The shipped rules plus the user rules of `spec` ("module:factory", the factory returning
    `analyse.rules.Rule` objects), fresh objects on every call (one set per session)."""
    from ..analyse.rules import Rule, default_rules

    rules = default_rules()
    if not spec:
        return rules
    import importlib

    from ..errors import KinetrackError

    mod, _, name = spec.partition(":")
    try:
        factory = getattr(importlib.import_module(mod), name or "rules")
    except (ImportError, AttributeError) as exc:
        raise KinetrackError(f"--rules {spec!r}: {exc}") from None
    extra = list(factory())
    bad = [r for r in extra if not isinstance(r, Rule)]
    if bad:
        raise KinetrackError(f"--rules {spec!r} returned non-Rule objects: {bad!r}")
    names = [r.name for r in rules + extra]
    if len(set(names)) != len(names):
        raise KinetrackError(f"--rules {spec!r}: rule names must be unique, got {names}")
    return rules + extra


def session_settings(patient: dict, start_utc: float | None, rules: list | None = None) -> SessionSettings:
    return SessionSettings(
        rules=rules,
        placement=patient.get("placement") or "lower_back",
        tz=patient.get("tz") or "UTC",
        start_utc=None if start_utc is None else datetime.fromtimestamp(start_utc, timezone.utc),
        settle_s=LIVE_SETTLE_S,
        emit_every_s=LIVE_EMIT_EVERY_S,
        context_s=LIVE_CONTEXT_S,
    )
