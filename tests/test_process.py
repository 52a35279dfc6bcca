"""`kinetrack process`: a simulated recording (the simulator's frames encoded on the wire and
written by the real recording writer) gives tracks whose inclination matches the simulator's
ground truth; chunking does not change the result; bad input is a one-line error."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from kinetrack.cli import main
from kinetrack.estimate import pipeline
from kinetrack.estimate.recording_arrays import open_recording, recording_arrays
from kinetrack.estimate.tracks import Tracks, read_tracks
from kinetrack.present import truth as truth_mod

DEVICE = "thesis-nelson2005"


def rot_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = (q / np.linalg.norm(q, axis=1, keepdims=True)).T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        1,
    )


def inclination_deg(q_est: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """Oracle: angle between the two up axes seen from the sensor (rotation matrices)."""
    up_est = rot_matrix(q_est)[:, 2, :]
    up_ref = rot_matrix(q_ref)[:, 2, :]
    return np.degrees(np.arccos(np.clip(np.sum(up_est * up_ref, axis=1), -1.0, 1.0)))


def write_recording(path, stream, drop_frames: slice | None = None):
    """Encode the stream on the thesis wire and record it with the real writer (no pty)."""
    from kinetrack import _core
    from kinetrack.calibrate import load_profile
    from kinetrack.io.recording_writer import RecordingWriter

    ticks = np.asarray(stream.ticks)
    data = np.asarray(stream.data)
    keep = np.ones(ticks.size, bool)
    if drop_frames is not None:
        keep[drop_frames] = False
    wire = _core.encode_thesis(ticks[keep], data[keep])
    writer = RecordingWriter(path, load_profile(DEVICE), port="test://simulated", placement="lower_back")
    for i in range(0, len(wire), 4096):
        writer.write(wire[i : i + 4096])
    writer.finalise()
    return keep


@pytest.fixture(scope="module")
def rotations_stream():
    from kinetrack.sim import simulate

    return simulate("four-rotations", device=DEVICE, seed=3)


@pytest.fixture(scope="module")
def rotations_recording(tmp_path_factory, rotations_stream):
    path = tmp_path_factory.mktemp("rec") / "four-rotations"
    write_recording(path, rotations_stream)
    return path


def test_process_gives_inclination_close_to_truth(rotations_recording, rotations_stream, capsys):
    assert main(["process", str(rotations_recording)]) == 0
    printed = capsys.readouterr().out.split()
    assert printed == [str(rotations_recording / "tracks.parquet"), str(rotations_recording / "qc.json")]
    tracks = read_tracks(rotations_recording)
    assert len(tracks) == rotations_stream.ticks.size
    assert tracks.method["orientation"] == "thesis-fixed"
    err = inclination_deg(tracks.quat, np.asarray(rotations_stream.truth["quat"]))
    rmse = float(np.sqrt(np.mean(err**2)))
    # Measured 2026-12: see the report; the bound leaves room for seeds but fails a broken filter
    # (an unrotated estimate is off by ~90° during the rotations).
    assert rmse < 5.0, rmse
    assert err.max() < 15.0, err.max()
    qc = json.loads((rotations_recording / "qc.json").read_text())
    assert qc["decoder"]["frames"] == rotations_stream.ticks.size
    assert qc["decoder"]["framing_errors"] == 0
    dt = np.diff(np.asarray(rotations_stream.time_s))
    assert qc["timing"]["rate_mean_hz"] == pytest.approx(1 / dt.mean(), rel=1e-9)
    assert qc["timing"]["dt_jitter_s"] == pytest.approx(dt.std(), rel=1e-9)


def test_down_vector_is_earth_down_in_the_sensor_frame(rotations_recording):
    tracks = pipeline.process_recording(rotations_recording, write=False)
    oracle = rot_matrix(tracks.quat).transpose(0, 2, 1) @ np.array([0.0, 0.0, -1.0])
    np.testing.assert_allclose(tracks.down_sensor, oracle, atol=1e-12)


def test_chunked_processing_equals_one_run(rotations_recording, tmp_path):
    whole = pipeline.process_recording(rotations_recording, write=False, chunk_rows=10**9)
    chunked = pipeline.process_recording(rotations_recording, write=True, chunk_rows=97)
    on_disk = read_tracks(rotations_recording)
    for name in ("time_s", "quat", "gyr_bias_rad_s", "rest", "vel_m_s", "pos_m", "down_sensor"):
        np.testing.assert_array_equal(getattr(chunked, name), getattr(whole, name), err_msg=name)
        np.testing.assert_array_equal(getattr(on_disk, name), getattr(whole, name), err_msg=name)
    import pyarrow.parquet as pq

    assert pq.ParquetFile(rotations_recording / "tracks.parquet").num_row_groups > 1


def test_recalibrating_with_the_recorded_profile_changes_nothing(rotations_recording):
    plain = pipeline.process_recording(rotations_recording, write=False)
    assert main(["process", str(rotations_recording), "--profile", DEVICE]) == 0
    recal = read_tracks(rotations_recording)
    np.testing.assert_array_equal(recal.quat, plain.quat)
    assert json.loads((rotations_recording / "qc.json").read_text())["profile"] == DEVICE


def test_kinetrack_orientation_chunked_and_named(rotations_recording, rotations_stream):
    whole = pipeline.process_recording(rotations_recording, write=False, orientation="kinetrack")
    chunked = pipeline.process_recording(rotations_recording, write=False, orientation="kinetrack", chunk_rows=101)
    for name in ("quat", "gyr_bias_rad_s", "rest", "vel_m_s", "pos_m"):
        np.testing.assert_array_equal(getattr(chunked, name), getattr(whole, name), err_msg=name)
    assert whole.method["orientation"] == "kinetrack" and whole.method["position"] == "thesis-fixed"
    thesis = pipeline.process_recording(rotations_recording, write=False)
    # Position is the thesis filter's either way; orientation is the other filter's own.
    np.testing.assert_array_equal(whole.pos_m, thesis.pos_m)
    assert not np.array_equal(whole.quat, thesis.quat)
    err = inclination_deg(whole.quat, np.asarray(rotations_stream.truth["quat"]))
    assert np.sqrt(np.mean(err**2)) < 5.0


def test_lost_frames_are_matched_to_truth_by_tick(tmp_path, rotations_stream):
    path = tmp_path / "lossy"
    keep = write_recording(path, rotations_stream, drop_frames=slice(300, 340))
    arrays = recording_arrays(open_recording(path))
    t = truth_mod.truth_from_stream(rotations_stream)
    # Discard the first frames too, as when the recorder starts late.
    idx = truth_mod.match_by_tick(t, arrays.tick[5:], arrays.time_s[5:])
    np.testing.assert_array_equal(idx, np.flatnonzero(keep)[5:])
    qc = json.loads((path / "meta.json").read_text())["qc"]
    assert qc["gaps"] >= 1


def test_process_with_truth_and_published_variant(tmp_path, rotations_stream):
    path = tmp_path / "rec"
    write_recording(path, rotations_stream)
    truth_dir = tmp_path / "truth"
    truth_dir.mkdir()
    rotations_stream.save_truth(truth_dir / "truth.npz")
    assert main(["process", str(path), "--truth", str(truth_dir)]) == 0
    fixed = json.loads((path / "qc.json").read_text())
    err = inclination_deg(read_tracks(path).quat, np.asarray(rotations_stream.truth["quat"]))
    assert fixed["inclination_error"]["rmse_deg"] == pytest.approx(np.sqrt(np.mean(err**2)), rel=1e-6)
    assert fixed["inclination_error"]["max_deg"] == pytest.approx(err.max(), rel=1e-6)
    assert fixed["startup"]["used"] is True and fixed["startup"]["at_rest"] is True
    assert main(["process", str(path), "--variant", "published"]) == 0
    published = read_tracks(path)
    assert published.method["orientation"] == "thesis-published"
    # The published variant keeps the MATLAB's own start-up (no start-up calibration given).
    assert json.loads((path / "qc.json").read_text())["startup"] is None


def test_start_in_motion_is_reported_not_fatal(tmp_path, rotations_stream):
    from kinetrack.sim import scenario

    # Cut the recording so it starts one second before the first rotation.
    first = min(e["time_s"] for e in scenario("four-rotations", seed=3).events if e.get("type") == "rotation")
    t = np.asarray(rotations_stream.time_s)
    start = int(np.searchsorted(t - t[0], first - 1.0))
    path = tmp_path / "late"
    write_recording(path, rotations_stream, drop_frames=slice(0, start))
    pipeline.process_recording(path)
    qc = json.loads((path / "qc.json").read_text())
    assert qc["startup"]["used"] is False and qc["startup"]["reasons"]


def test_process_bad_truth_is_one_line(tmp_path):
    r = run_cli("process", str(tmp_path / "nothing"), "--truth", str(tmp_path / "nothing-either"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_match_by_tick_across_a_wrap():
    ticks = (np.arange(0, 3000) * 17 + 65000) % 65536  # wraps after ~31 packets
    t = truth_mod.Truth(time_s=np.arange(3000) * 17 / 512, quat=np.tile([1.0, 0, 0, 0], (3000, 1)), tick=ticks)
    rec = np.r_[np.arange(10, 100), np.arange(150, 2000)]
    idx = truth_mod.match_by_tick(t, ticks[rec], t.time_s[rec] - t.time_s[10])
    np.testing.assert_array_equal(idx, rec)
    # A tick that never occurs in the truth has no partner.
    assert (truth_mod.match_by_tick(t, np.array([5]), np.array([0.0])) == -1).all()


def test_tracks_table_round_trip():
    rng = np.random.default_rng(1)
    n = 50
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    tr = Tracks(
        time_s=np.cumsum(rng.uniform(0.02, 0.04, n)),
        quat=q,
        gyr_bias_rad_s=rng.normal(size=(n, 3)),
        rest=rng.random(n) > 0.5,
        vel_m_s=rng.normal(size=(n, 3)),
        pos_m=rng.normal(size=(n, 3)),
        down_sensor=rng.normal(size=(n, 3)),
        method={"orientation": "thesis-fixed", "position": "thesis-fixed"},
    )
    back = Tracks.from_table(tr.to_table())
    for name in ("time_s", "quat", "gyr_bias_rad_s", "rest", "vel_m_s", "pos_m", "down_sensor"):
        np.testing.assert_array_equal(getattr(back, name), getattr(tr, name))
    assert back.method == tr.method
    assert "vel_x_m_s" in tr.to_table().column_names and "gyr_bias_z_rad_s" in tr.to_table().column_names


def test_choose_method_names_the_filter():
    assert pipeline.choose_method("foot", "published")["orientation"] == "thesis-published"
    with pytest.raises(ValueError, match="unknown thesis-filter variant"):
        pipeline.choose_method(None, "nonsense")
    with pytest.raises(ValueError, match="unknown orientation filter"):
        pipeline.choose_method(None, "fixed", "vqf")


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "kinetrack", *args], capture_output=True, text=True, timeout=120)


def test_process_not_a_recording(tmp_path):
    (tmp_path / "notes.txt").write_text("not a recording")
    for target, message in (
        (tmp_path, "not a kinetrack recording"),
        (tmp_path / "missing", "no such recording"),
        (tmp_path / "notes.txt", "not a recording"),
    ):
        r = run_cli("process", str(target))
        assert r.returncode == 2, r.stderr
        assert message in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not (tmp_path / "tracks.parquet").exists()


def test_read_tracks_before_processing(tmp_path):
    with pytest.raises(ValueError, match="run `kinetrack process`"):
        read_tracks(tmp_path)


def test_truth_of_another_run_is_refused(tmp_path, rotations_recording):
    from kinetrack.sim import simulate

    other = tmp_path / "truth"
    other.mkdir()
    simulate("four-rotations", device=DEVICE, seed=4).save_truth(other / "truth.npz")
    r = run_cli("process", str(rotations_recording), "--truth", str(other))
    assert r.returncode == 2 and "does not belong to this recording" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
