"""The running state of an `ActivityAnalyzer` as plain data: a flat dict of numpy arrays
(scalars and JSON text as 0-d arrays, no objects), written by `get_state` and checked in
full by `set_state` before any of it is taken over."""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from .. import _core
from ..errors import KinetrackError

STATE_FORMAT = "kinetrack.ActivityAnalyzer/1"
SAMPLE_COLS = {"t": 1, "a": 3, "g": 3, "q": 4}  # columns per sample buffer key (1: a vector)
SAMPLE_NAMES = {"t": "time_s", "a": "acc_m_s2", "g": "gyr_rad_s", "q": "quat"}
# The column of each kept series that increases strictly (a resumed state must keep it so).
_ORDERED = {"enmo": "index", "posture": "index", "fine": "index", "ics": "t", "steps": "step_end_s", "turns": "start_s"}


def _plain(o: Any) -> Any:
    return o.tolist() if hasattr(o, "tolist") else str(o)


def get_state(an) -> dict[str, np.ndarray]:
    """The running state as a flat dict of numpy arrays (scalars and JSON text as 0-d
    arrays, no objects), so `np.savez(path, **state)` holds it and `set_state(np.load(path))`
    resumes: adding the rest of the recording then equals one run. It carries the open
    epoch's samples, the samples of the gait window not yet decided (from GAIT_OVERLAP_S
    before it), the epochs, contacts, steps and
    turns so far and the non-wear blocks; the parameters are not part of it (only their
    fingerprint, checked on restore)."""
    st: dict[str, np.ndarray] = {
        "format": np.array(STATE_FORMAT),
        "params_json": np.array(json.dumps(an._fingerprint(), sort_keys=True, default=_plain)),
        "nonwear_json": np.array(json.dumps(an._nonwear.get_state())),
        "last_t": np.array(an._last_t),
        "ic_done_s": np.array(an._ic_done_s),
    }
    for name, buf in (("epoch_tail", an._epoch_tail), ("gait_ctx", an._gait_join())):
        st[f"{name}.present"] = np.array(buf is not None)
        for k in SAMPLE_COLS:
            st[f"{name}.{k}"] = (
                np.array(buf[k], np.float64) if buf is not None else np.zeros((0,) if k == "t" else (0, SAMPLE_COLS[k]))
            )
    parts = {
        "enmo": an._enmo,
        "posture": an._posture,
        "steps": an._steps,
        "turns": an._turns,
        "fine": [{"index": i, "inclination_deg": x} for i, x in an._fine],
        "ics": [{"t": x} for x in an._ics],
    }
    for name, lst in parts.items():
        st[f"{name}.parts"] = np.array(len(lst), np.int64)
        if lst:  # the parts joined: finish() and the steps only see them concatenated
            for k in lst[0]:
                st[f"{name}.{k}"] = np.concatenate([p[k] for p in lst])
    return st


def set_state(an, state) -> None:
    """Resume from `get_state()` (a dict or the mapping `np.load` gives). A state saved
    under other parameters, or one that is incomplete or inconsistent, is a KinetrackError
    and leaves this analyzer as it was."""
    try:
        get = {k: state[k] for k in state}
    except Exception as e:
        raise KinetrackError(f"ActivityAnalyzer state must be a mapping from get_state(): {e}") from None

    def item(key: str) -> np.ndarray:
        if key not in get:
            raise KinetrackError(f"ActivityAnalyzer state has no {key!r} (not a state from get_state())")
        return np.asarray(get[key])

    if item("format").shape != () or str(item("format")) != STATE_FORMAT:
        raise KinetrackError(f"not an ActivityAnalyzer state: format {get.get('format')!r}, expected {STATE_FORMAT!r}")
    mine, theirs = an._fingerprint(), json.loads(str(item("params_json")))
    mine = json.loads(json.dumps(mine, sort_keys=True, default=_plain))
    # States from before gait windows: the next window starts where their contacts end.
    theirs.setdefault("gait_window_s", mine["gait_window_s"])
    if mine != theirs:
        diff = sorted(k for k in set(mine) | set(theirs) if mine.get(k) != theirs.get(k))
        raise KinetrackError(
            f"ActivityAnalyzer state was saved with different parameters ({', '.join(diff)}); "
            "resume with the parameters it was saved with"
        )
    nonwear = _core.NonwearAccumulator(**mine["nonwear"])
    try:
        nonwear.set_state(json.loads(str(item("nonwear_json"))))
    except (ValueError, TypeError) as e:
        raise KinetrackError(f"ActivityAnalyzer state: bad non-wear state: {e}") from None

    def scalar(key: str) -> float:
        v = item(key)
        if v.shape != () or not np.issubdtype(v.dtype, np.floating) or np.isnan(v):
            raise KinetrackError(f"ActivityAnalyzer state {key!r} must be a float; got {v!r}")
        return float(v)

    last_t, ic_done_s = scalar("last_t"), scalar("ic_done_s")
    for key, v in (("last_t", last_t), ("ic_done_s", ic_done_s)):
        if v == np.inf:
            raise KinetrackError(f"ActivityAnalyzer state {key!r} is +inf; expected a time or -inf (nothing yet)")
    bufs = {}
    for name in ("epoch_tail", "gait_ctx"):
        if not bool(item(f"{name}.present")):
            bufs[name] = None
            continue
        b = {k: np.asarray(item(f"{name}.{k}"), np.float64) for k in SAMPLE_COLS}
        n = len(b["t"])
        for k, c in SAMPLE_COLS.items():
            if b[k].shape != ((n,) if c == 1 else (n, c)) or not np.all(np.isfinite(b[k])):
                raise KinetrackError(
                    f"ActivityAnalyzer state {name}.{k} has shape {b[k].shape} or non-finite "
                    f"values; expected {n} finite rows of {c}"
                )
        if n and (np.any(np.diff(b["t"]) <= 0) or b["t"][-1] > last_t):
            raise KinetrackError(f"ActivityAnalyzer state {name}.t is not increasing up to last_t")
        bufs[name] = b
    keys = {
        "enmo": ("index", "enmo_mg", "n_samples"),  # the columns finish() needs
        "posture": ("index", "posture", "inclination_deg", "acc_std_m_s2", "n_samples"),
        "steps": ("step_start_s", "step_end_s", "step_length_m", "clipped"),
        "turns": ("start_s", "end_s", "duration_s", "angle_deg", "peak_rate_deg_s"),
        "fine": ("index", "inclination_deg"),
        "ics": ("t",),
    }
    lists = {}
    for name, ks in keys.items():
        n_parts = item(f"{name}.parts")
        if n_parts.shape != () or not np.issubdtype(n_parts.dtype, np.integer) or n_parts < 0:
            raise KinetrackError(f"ActivityAnalyzer state {name}.parts must be a count; got {n_parts!r}")
        if n_parts == 0:
            lists[name] = []
            continue
        for k in ks:
            item(f"{name}.{k}")  # required
        cols = {
            k[len(name) + 1 :]: np.asarray(v)
            for k, v in get.items()
            if k.startswith(f"{name}.") and k != f"{name}.parts"
        }
        if len({v.shape for v in cols.values()}) != 1 or any(v.ndim != 1 for v in cols.values()):
            raise KinetrackError(f"ActivityAnalyzer state {name}: columns {ks} must be vectors of one length")
        for k, v in cols.items():
            if np.issubdtype(v.dtype, np.number) and not np.all(np.isfinite(v)):
                raise KinetrackError(f"ActivityAnalyzer state {name}.{k} has non-finite values")
        order_key = _ORDERED.get(name)
        if order_key is not None and np.any(np.diff(cols[order_key]) <= 0):
            raise KinetrackError(f"ActivityAnalyzer state {name}.{order_key} is not increasing")
        lists[name] = [cols]
    # All checked: take it over.
    an._nonwear, an._last_t, an._ic_done_s = nonwear, last_t, ic_done_s
    an._epoch_tail = bufs["epoch_tail"]
    an._gait_parts = [] if bufs["gait_ctx"] is None else [bufs["gait_ctx"]]
    an._enmo, an._posture, an._steps, an._turns = (
        lists["enmo"],
        lists["posture"],
        lists["steps"],
        lists["turns"],
    )
    an._fine = [(f["index"], f["inclination_deg"]) for f in lists["fine"]]
    an._ics = [f["t"] for f in lists["ics"]]
