"""`process --navigation` in bounded memory: the recording's navigation runs segment by segment
(estimate.nav_segments), cut at the orientation filter's rest flags, and joins to what one run over
the whole array gives."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kinetrack.estimate.nav_segments import SegmentedNavigation
from kinetrack.estimate.pipeline import estimate_tracks
from kinetrack.estimate.position import estimate_position


@pytest.fixture(scope="module")
def three_walks():
    """Three simulated walks (modern IMU, lower back), each between rests, back to back."""
    from kinetrack.present.sources import from_scenario

    src = from_scenario("walking", device="modern-imu", seed=4)
    span = src.time_s[-1] - src.time_s[0] + float(np.median(np.diff(src.time_s)))
    t = np.concatenate([src.time_s + k * span for k in range(3)])
    a = np.concatenate([src.acc_m_s2] * 3)
    g = np.concatenate([src.gyr_rad_s] * 3)
    return t, a, g, span


def feed(nav, t, a, g, block=997):
    """Blocks with the rest flags of the stream's orientation filter (the core's, as in `process`)."""
    rest = estimate_tracks(t, a, g).rest
    for i in range(0, len(t), block):
        nav.add(t[i : i + block], a[i : i + block], g[i : i + block], rest[i : i + block])
    return nav.finish()


def test_segments_cut_at_rest_join_to_the_whole_run(three_walks):
    t, a, g, span = three_walks
    whole = estimate_position(t, a, g, "lower_back")
    assert whole.ok, whole.qc
    whole_m = float(np.sum(np.linalg.norm(np.diff(whole.pos_m[:, :2], axis=0), axis=1)))
    nav = SegmentedNavigation("lower_back", max_segment_s=0.8 * span)
    qc = feed(nav, t, a, g)
    assert qc["status"] == "ok" and qc["method"] == "step-heading", qc
    assert qc["segments"] >= 3 and qc["cuts_in_motion"] == 0
    assert abs(qc["steps"] - whole.qc["steps"]) <= 3
    assert qc["distance_walked_m"] == pytest.approx(whole_m, rel=0.05)
    # bounded: never more than the hard limit of samples buffered (rate ~100 Hz)
    rate = (len(t) - 1) / (t[-1] - t[0])
    assert nav.peak_samples <= 2.0 * 0.8 * span * rate + 997
    # the end position chains across the cuts (heading carried over at rest): within 0.5 m of
    # the whole run's end after 73 m walked
    assert np.hypot(*(np.asarray(qc["final_pos_m"][:2]) - whole.pos_m[-1, :2])) < 0.5


def test_a_walk_without_rest_is_cut_and_says_so(three_walks):
    t, a, g, span = three_walks
    nav = SegmentedNavigation("lower_back", max_segment_s=3.0, min_rest_s=30.0)  # no rest is that long
    qc = feed(nav, t, a, g)
    assert qc["cuts_in_motion"] >= 5 and qc["segments"] == qc["cuts_in_motion"] + 1
    rate = (len(t) - 1) / (t[-1] - t[0])
    assert nav.peak_samples <= 2.0 * 3.0 * rate + 997


def test_bad_segment_lengths_are_refused():
    with pytest.raises(ValueError):
        SegmentedNavigation("foot", max_segment_s=0.0)
    with pytest.raises(ValueError):
        SegmentedNavigation("foot", min_rest_s=float("nan"))
    with pytest.raises(ValueError, match="rest flags"):
        SegmentedNavigation("foot").add(np.arange(3.0), np.zeros((3, 3)), np.zeros((3, 3)), [True])


@pytest.mark.slow
def test_process_navigation_writes_the_segmented_qc(tmp_path):
    from faults_tally import invoke
    from kinetrack import wire_imu
    from kinetrack.calibrate import load_profile
    from kinetrack.estimate.qc import QC_FILE
    from kinetrack.io.recording_writer import RecordingWriter
    from kinetrack.sim import simulate

    s = simulate("walking", "modern-imu", seed=2, scenario_options=dict(walk_s=30.0))
    data = wire_imu.encode(np.asarray(s.ticks), np.zeros(len(s.ticks), int), np.asarray(s.words))
    w = RecordingWriter(tmp_path / "rec", load_profile("modern-imu"), port="test://nav", placement="lower_back")
    for i in range(0, len(data), 4096):
        w.write(data[i : i + 4096])
    w.finalise()
    rc, err, exc = invoke("process", tmp_path / "rec", "--navigation")
    assert rc == 0 and exc is None, err
    nav = json.loads((tmp_path / "rec" / QC_FILE).read_text())["navigation"]
    assert nav["method"] == "step-heading" and nav["status"] == "ok", nav
    assert nav["segments"] == 1 and nav["steps"] > 10 and nav["distance_walked_m"] > 10.0
