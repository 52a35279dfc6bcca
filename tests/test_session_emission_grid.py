"""A session's outputs do not depend on its emission grid: the same samples give the same
tables (epochs, posture, transitions, contacts, bouts, steps, turns, non-wear blocks), days,
events and alerts — bit for bit — whether rows are emitted every 60, 300, 900 or 3600 s of
device time, whatever the input chunking, and across a save/restore in the middle.

The recording is the simulator's patient day compressed to 3 h (walks of 20–200 s that cross
emission checkpoints), at 100 Hz with an Axivity-like clock: each block of 80 samples starts
at a time stamp rounded to 1/65536 s and its samples are spread evenly to the next block's
(so sample intervals vary by a few µs, as `kinetrack`'s CWA reader gives them). The session
settings are the study defaults (settle 75 min, context 60 min)."""

from __future__ import annotations

import json
from functools import cache

import numpy as np
import pytest

from kinetrack.session import Session, SessionOutput, SessionSettings, dump_state, load_state
from kinetrack.sim.patient import plan_days, render_day

DAY_FRACTION = 0.125  # a 3-h day
RATE_HZ = 100.0
BLOCK = 80  # samples per time-stamped block
TABLES = ("enmo", "posture", "transitions", "bouts", "steps", "turns", "nonwear_blocks")

pytestmark = pytest.mark.slow  # about 10 s: seven 3-h sessions


@cache
def recording() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    plan = plan_days(1, seed=5, day_fraction=DAY_FRACTION)[0]
    d = render_day(plan, rate_hz=RATE_HZ, seed=5, day_length_s=86400.0 * DAY_FRACTION)
    n = len(d.time_s)
    stamps = (
        np.round((np.arange(0, n + BLOCK, BLOCK) / RATE_HZ + 1e-4 * np.sin(np.arange(0, n + BLOCK, BLOCK))) * 65536)
        / 65536
    )
    k = np.arange(n)
    b, j = k // BLOCK, k % BLOCK
    t = stamps[b] + (stamps[b + 1] - stamps[b]) * j / BLOCK
    assert np.all(np.diff(t) > 0) and np.ptp(np.diff(t)) > 1e-6  # irregular, increasing
    return t, d.acc_m_s2, d.gyr_rad_s


def settings(every_s: float) -> SessionSettings:
    return SessionSettings(placement="lower_back", tz="UTC", position=False, emit_every_s=every_s)


def _plain(x):
    return json.loads(json.dumps(x, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))


def _joined_runs(obs) -> list:
    """Posture runs with consecutive runs of the same posture and wear joined: a run is cut
    where an emission ends (each emission reports the runs of its own rows), which is the
    only thing the grid may change in the observation stream."""
    out: list[list] = []
    for o in obs:
        if o.kind != "posture_epoch":
            continue
        d = o.data
        if out and out[-1][1:3] == [d["posture"], d["nonwear"]] and abs(out[-1][0] + out[-1][3] - o.time_s) < 1e-9:
            out[-1][3] += d["epoch_s"]
        else:
            out.append([o.time_s, d["posture"], d["nonwear"], d["epoch_s"]])
    return out


def summary(out: SessionOutput) -> dict:
    act = out.activity
    tables = {name: {k: np.asarray(v).tobytes() for k, v in sorted(getattr(act, name).items())} for name in TABLES}
    tables["ic_time_s"] = np.asarray(act.ic_time_s).tobytes()
    return {
        "tables": tables,
        "days": json.dumps(_plain(out.days)),
        "events": json.dumps(_plain(out.events)),
        "alerts": json.dumps(_plain([a.to_dict() for a in out.alerts])),
        "observations": json.dumps(
            _plain([(o.kind, o.time_s, o.data) for o in out.observations if o.kind != "posture_epoch"])
        ),
        "posture_runs": json.dumps(_plain(_joined_runs(out.observations))),
    }


def run(every_s: float, chunks: list[int] | None = None, restore_at: int | None = None) -> dict:
    t, a, g = recording()
    cuts = np.cumsum(chunks or [60_000] * (len(t) // 60_000 + 1))
    cuts = [0] + [int(c) for c in cuts if c < len(t)] + [len(t)]
    s = Session("modern-imu", settings(every_s))
    outs = []
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        outs.append(s.feed_samples(t[lo:hi], a[lo:hi], g[lo:hi]))
        if restore_at is not None and lo < restore_at <= hi:
            s = Session.from_state(load_state(dump_state(s.get_state())))
    outs.append(s.finish())
    return summary(SessionOutput.merge(outs))


@cache
def reference() -> dict:
    return run(900.0)


def assert_same(got: dict, want: dict, label: str) -> None:
    for name in want["tables"]:
        for k in want["tables"][name] if isinstance(want["tables"][name], dict) else [None]:
            a = got["tables"][name] if k is None else got["tables"][name].get(k)
            b = want["tables"][name] if k is None else want["tables"][name][k]
            assert a == b, f"{label}: table {name}{'' if k is None else '.' + k} differs"
    for key in ("days", "events", "alerts", "observations", "posture_runs"):
        assert got[key] == want[key], f"{label}: {key} differ"


def test_the_recording_walks_across_emission_checkpoints():
    ref = reference()
    bouts = {k: np.frombuffer(v) for k, v in ref["tables"]["bouts"].items() if k in ("start_s", "end_s")}
    assert len(bouts["start_s"]) >= 5
    # Some bouts span a 60-s checkpoint (the finest grid below).
    assert np.any(np.floor(bouts["start_s"] / 60.0) != np.floor(bouts["end_s"] / 60.0))
    assert json.loads(ref["days"])


@pytest.mark.parametrize("every_s", [60.0, 300.0, 3600.0])
def test_every_emission_grid_gives_the_same_outputs(every_s):
    assert_same(run(every_s), reference(), f"emit_every_s={every_s}")


def test_any_chunking_and_a_restore_give_the_same_outputs():
    rng = np.random.default_rng(3)
    chunks = [int(x) for x in rng.integers(1, 150_000, 40)]
    t, _, _ = recording()
    assert_same(run(900.0, chunks, restore_at=len(t) // 2), reference(), "random chunks + restore")
    assert_same(run(3600.0, [7_777] * (len(t) // 7_777 + 1), restore_at=len(t) // 3), reference(), "3600 s + restore")
