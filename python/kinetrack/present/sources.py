"""Build the figures' `Source` from a recording directory or straight from a simulation."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import KinetrackError
from ..estimate.methods import DEFAULT_STREAM_ORIENTATION, DEFAULT_THESIS_VARIANT
from ..estimate.pipeline import estimate_tracks, process_recording
from ..estimate.recording_arrays import open_recording, recording_arrays
from .figures import Source
from .recording import recording_label
from .truth import aligned_truth_quat, load_truth, truth_from_stream

DEFAULT_DEVICE = "thesis-nelson2005"


def from_recording(
    path: str | Path,
    variant: str = DEFAULT_THESIS_VARIANT,
    profile: str | None = None,
    truth: str | Path | None = None,
    write: bool = False,
    orientation: str = DEFAULT_STREAM_ORIENTATION,
) -> Source:
    """Samples of a recording, its tracks (estimated now) and, with `truth`, the aligned truth."""
    path = Path(path)
    arrays = recording_arrays(open_recording(path), profile)
    tracks = process_recording(path, variant=variant, write=write, orientation=orientation, arrays=arrays)
    truth_quat = None
    if truth is not None:
        truth_quat = aligned_truth_quat(load_truth(truth), arrays.tick, arrays.time_s, arrays.raw)
    return Source(
        label=recording_label(path, arrays.meta),
        time_s=arrays.time_s,
        acc_m_s2=arrays.acc_m_s2,
        gyr_rad_s=arrays.gyr_rad_s,
        tracks=tracks,
        truth_quat=truth_quat,
    )


def simulate_stream(scenario: str, device: str = DEFAULT_DEVICE, seed: int = 0):
    """The simulator's device stream, with an unknown scenario reported by name."""
    from .. import sim

    known = getattr(sim, "SCENARIOS", None)
    if known is not None and scenario not in known:
        raise KinetrackError(f"unknown scenario {scenario!r}; choose one of {', '.join(sorted(known))}")
    return sim.simulate(scenario, device=device, seed=seed)


def from_scenario(
    scenario: str,
    device: str = DEFAULT_DEVICE,
    seed: int = 0,
    variant: str = DEFAULT_THESIS_VARIANT,
    orientation: str = DEFAULT_STREAM_ORIENTATION,
) -> Source:
    """A simulated device stream decoded with its profile, estimated, with its truth."""
    stream = simulate_stream(scenario, device, seed)
    from ..calibrate import load_profile

    cal = load_profile(device).apply(np.asarray(stream.data))
    time_s = np.asarray(stream.time_s, dtype=np.float64)
    acc = np.asarray(cal.acc_m_s2, dtype=np.float64)
    gyr = np.asarray(cal.gyr_rad_s, dtype=np.float64)
    tracks = estimate_tracks(time_s, acc, gyr, variant=variant, orientation=orientation)
    truth = truth_from_stream(stream)
    return Source(
        label=f"simulated {scenario} ({device}, seed {seed})",
        time_s=time_s,
        acc_m_s2=acc,
        gyr_rad_s=gyr,
        tracks=tracks,
        truth_quat=aligned_truth_quat(truth, truth.tick, time_s),
    )
