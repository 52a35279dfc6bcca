"""The thesis figures: files written, and what they show checked against independent truth
(numpy rotation matrices, closed-form errors, the filter run directly, the simulator's truth)."""

from __future__ import annotations

import struct
import subprocess
import sys

import numpy as np
import pytest

from kinetrack.cli import main
from kinetrack.estimate.tracks import Tracks
from kinetrack.present import figures

G = 9.80665


def rot_matrix(q: np.ndarray) -> np.ndarray:
    """Oracle: sensor→earth rotation matrices of Hamilton [w,x,y,z] quaternions (N,3,3)."""
    w, x, y, z = (q / np.linalg.norm(q, axis=1, keepdims=True)).T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        1,
    )


def axis_angle_quat(axis, angle_rad) -> np.ndarray:
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    angle_rad = np.atleast_1d(angle_rad)
    return np.column_stack([np.cos(angle_rad / 2), np.outer(np.sin(angle_rad / 2), axis)])


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        -1,
    )


def synthetic_rotations(rate_hz: float = 30.0, seed: int = 0):
    """Four smooth ~90° rotations about tilted axes with rests between; irregular sample times.
    Orientation by exact composition of per-step axis-angle increments (constant axis per move)."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(1 / rate_hz + rng.uniform(-0.004, 0.004, 1200))
    t = t[t < 26.0]
    gyr = np.zeros((t.size, 3))
    moves = [((0, 0, 1), 1.5), ((1, 0.1, 0), 1.6), ((0.1, 1, 0), -1.5), ((0, 0.1, 1), -1.4)]
    for k, (axis, angle) in enumerate(moves):
        t0, dur = 4.0 + 4.5 * k, 2.0
        m = (t >= t0) & (t < t0 + dur)
        rate = angle / dur * (1 - np.cos(2 * np.pi * (t[m] - t0) / dur))
        gyr[m] = np.outer(rate, np.asarray(axis) / np.linalg.norm(axis))
    quat = np.zeros((t.size, 4))
    quat[0] = [1, 0, 0, 0]
    for i in range(1, t.size):
        w = gyr[i] * (t[i] - t[i - 1])
        a = np.linalg.norm(w)
        dq = np.r_[1.0, 0, 0, 0] if a == 0 else np.r_[np.cos(a / 2), np.sin(a / 2) * w / a]
        quat[i] = qmul(quat[i - 1], dq)
    down = rot_matrix(quat).transpose(0, 2, 1) @ np.array([0, 0, -1.0])
    acc = -G * down + rng.normal(0, 0.03, down.shape)
    return t, quat, gyr, acc


def tracks_from(t, quat, rest=None) -> Tracks:
    n = t.size
    down = rot_matrix(quat).transpose(0, 2, 1) @ np.array([0, 0, -1.0])
    return Tracks(
        time_s=t,
        quat=quat,
        gyr_bias_rad_s=np.zeros((n, 3)),
        rest=np.zeros(n, bool) if rest is None else rest,
        vel_m_s=np.zeros((n, 3)),
        pos_m=np.zeros((n, 3)),
        down_sensor=down,
        method={"orientation": "test-oracle"},
    )


def png_size(path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    return struct.unpack(">II", data[16:24])


@pytest.fixture(scope="module")
def synthetic():
    t, quat, gyr, acc = synthetic_rotations()
    return t, quat, gyr, acc


def test_down_vector_figure_shows_the_estimate_and_the_truth(synthetic, tmp_path):
    t, quat, gyr, acc = synthetic
    # The estimate is the truth tilted by 3° about a horizontal earth axis: a constant error.
    est = qmul(axis_angle_quat((1, 0, 0), np.radians(3.0)), quat)
    src = figures.Source("synthetic", t, acc, gyr, tracks_from(t, est), truth_quat=quat)
    out = figures.down_vector(src, tmp_path / "d.png")
    w, h = png_size(out.path)
    assert w > 600 and h > 300 and out.path.stat().st_size > 20_000
    oracle_est = rot_matrix(est).transpose(0, 2, 1) @ np.array([0, 0, -1.0])
    oracle_truth = rot_matrix(quat).transpose(0, 2, 1) @ np.array([0, 0, -1.0])
    sample = out.data["sample"]
    # Shown: 2 s before the first rotation (4.0 s) to 4 s after the last (ends 19.5 s), give or
    # take the ramps of the rate below the motion threshold.
    assert 2.0 <= t[sample[0]] < 2.4 and 23.1 < t[sample[-1]] <= 23.55
    np.testing.assert_allclose(out.data["down"], oracle_est[sample], atol=1e-12)
    np.testing.assert_allclose(out.data["down_truth"], oracle_truth[sample], atol=1e-12)
    angle = np.degrees(np.arccos(np.clip(np.sum(out.data["down"] * out.data["down_truth"], 1), -1, 1)))
    np.testing.assert_allclose(angle, 3.0, atol=1e-5)


def test_error_plot_reports_a_known_constant_tilt(synthetic, tmp_path):
    t, quat, gyr, acc = synthetic
    est = qmul(axis_angle_quat((0.3, 1, 0), np.radians(4.0)), quat)
    # A heading offset (about earth z) is not an inclination error.
    est = qmul(axis_angle_quat((0, 0, 1), np.radians(25.0)), est)
    src = figures.Source("synthetic", t, acc, gyr, tracks_from(t, est), truth_quat=quat)
    out = figures.orientation_error(src, tmp_path / "e.png")
    np.testing.assert_allclose(out.data["inclination_error_deg"], 4.0, atol=1e-5)
    assert out.path.stat().st_size > 10_000


def test_raw_traces_remove_gravity_and_keep_the_rates(synthetic, tmp_path):
    t, quat, gyr, acc = synthetic
    src = figures.Source("synthetic", t, acc, gyr, tracks_from(t, quat))
    out = figures.raw_traces(src, tmp_path / "r.png")
    sample = out.data["sample"].astype(int)
    # Window starts just before the first motion (first rotation at 4 s).
    assert 3.0 < t[sample[0]] < 4.0 and sample.size > 100
    np.testing.assert_allclose(out.data["gyr_rad_s"], gyr[sample])
    # Perfect orientation: what is left is the sensor noise (0.03 m/s²), not 9.81 m/s².
    free = out.data["acc_free_m_s2"]
    assert np.abs(free.mean(axis=0)).max() < 0.02
    assert free.std(axis=0).max() < 0.05
    png_size(out.path)


def test_orientation_arrows_one_series_per_rotation(synthetic, tmp_path):
    t, quat, gyr, acc = synthetic
    src = figures.Source("synthetic", t, acc, gyr, tracks_from(t, quat), truth_quat=quat)
    out = figures.orientation_arrows(src, tmp_path / "a.png")
    assert sorted(set(out.data["series"].tolist())) == [0, 1, 2, 3]
    facing = out.data["facing"]
    np.testing.assert_allclose(np.linalg.norm(facing, axis=1), 1.0, atol=1e-12)
    # Each drawn tip is the device's x axis in the earth frame at a sample of a rotation.
    x_earth = rot_matrix(quat)[:, :, 0]
    moving = np.linalg.norm(gyr, axis=1) > figures.MOTION_RAD_S
    matches = np.abs(facing[:, None, :] - x_earth[None, moving, :]).max(axis=2).min(axis=1)
    assert matches.max() < 1e-12
    # The second point of each arrow leans toward the device's top (its z axis).
    z_earth = rot_matrix(quat)[:, :, 2]
    idx = np.abs(x_earth[None, :, :] - facing[:, None, :]).max(axis=2).argmin(axis=1)
    lean = np.sum((out.data["top_point"] - facing) * z_earth[idx], axis=1)
    assert (lean > 0).all()
    assert out.path.stat().st_size > 30_000


def test_motion_segments_merges_short_pauses_and_drops_twitches():
    t = np.arange(0, 10, 0.05)
    gyr = np.zeros((t.size, 3))
    gyr[(t > 1) & (t < 2), 0] = 1.0
    gyr[(t > 2.1) & (t < 3), 0] = 1.0  # 0.1 s pause: same series
    gyr[(t > 5) & (t < 5.1), 1] = 1.0  # twitch: dropped
    gyr[(t > 7) & (t < 8), 2] = -1.0
    segs = figures.motion_segments(t, gyr)
    assert [(round(t[a], 2), round(t[b - 1], 2)) for a, b in segs] == [(1.05, 2.95), (7.05, 7.95)]


def test_source_rejects_mismatched_arrays(synthetic):
    t, quat, gyr, acc = synthetic
    with pytest.raises(ValueError, match="acc_m_s2 has shape"):
        figures.Source("x", t, acc[:-1], gyr, tracks_from(t, quat))


# --- from the simulator, through the command ---------------------------------------------------


@pytest.mark.slow
def test_plot_scenario_all_figures(tmp_path, capsys):
    assert main(["plot", "--scenario", "four-rotations", "--figure", "all", "-o", str(tmp_path)]) == 0
    printed = capsys.readouterr().out.split()
    names = sorted(p.rsplit("/", 1)[-1] for p in printed)
    assert names == sorted(f for f, _ in figures.FIGURES.values())
    for p in printed:
        w, h = png_size(__import__("pathlib").Path(p))
        assert w > 500 and h > 300


def test_scenario_down_vector_equals_the_filter_output(tmp_path):
    """The figure's data is the thesis filter's own output, rotated by the core."""
    from kinetrack import _core
    from kinetrack.calibrate import load_profile
    from kinetrack.present import sources
    from kinetrack.sim import simulate

    src = sources.from_scenario("four-rotations")
    out = figures.down_vector(src, tmp_path / "d.png")
    stream = simulate("four-rotations", device="thesis-nelson2005", seed=0)
    cal = load_profile("thesis-nelson2005").apply(stream.data)
    from kinetrack.calibrate import startup_calibration

    st = startup_calibration(stream.time_s, cal.acc_m_s2, cal.gyr_rad_s)  # the scenario starts at rest
    flt = _core.ThesisFilter(
        variant="fixed", initial_gyr_bias_rad_s=list(st.gyr_bias_rad_s), initial_quat=list(st.quat)
    )
    ref = flt.run(stream.time_s, cal.acc_m_s2, cal.gyr_rad_s)
    down = rot_matrix(np.asarray(ref["quat"])).transpose(0, 2, 1) @ np.array([0, 0, -1.0])
    sample = out.data["sample"]
    np.testing.assert_allclose(out.data["down"], down[sample], atol=1e-12)
    truth_down = rot_matrix(np.asarray(stream.truth["quat"])).transpose(0, 2, 1) @ np.array([0, 0, -1.0])
    np.testing.assert_allclose(out.data["down_truth"], truth_down[sample], atol=1e-12)
    # The four rotations are inside the window.
    labels = [e for e in getattr(stream, "events", None) or [] if e.get("type") == "rotation"]
    for e in labels:
        assert src.time_s[sample[0]] < e["time_s"] < src.time_s[sample[-1]]


def test_walking_raw_traces_gravity_removed(tmp_path):
    from kinetrack.present import sources
    from kinetrack.present.truth import inclination_error_rad

    src = sources.from_scenario("walking")
    out = figures.raw_traces(src, tmp_path / "r.png")
    free = out.data["acc_free_m_s2"]
    sample = out.data["sample"]
    # Gravity is 9.81 m/s² on the vertical axis; what is left is the walk's own acceleration,
    # which averages out over whole steps, plus the residue of the filter's tilt error.
    assert np.abs(free.mean(axis=0)).max() < 2.0, free.mean(axis=0)
    # Removing gravity with the true orientation instead differs by at most g·sin(tilt error).
    true_down = rot_matrix(src.truth_quat[sample]).transpose(0, 2, 1) @ np.array([0, 0, -1.0])
    free_true = src.acc_m_s2[sample] + G * true_down
    tilt = inclination_error_rad(src.tracks.quat[sample], src.truth_quat[sample])
    assert np.abs(free - free_true).max(axis=0).max() <= G * np.sin(tilt.max()) + 1e-9
    # The steps are there: a vertical bounce of order 1 m/s² at about 1/1.1 s.
    assert free[:, 2].std() > 0.3


# --- bad input: one line on stderr, exit code 2 --------------------------------------------------


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "kinetrack", *args], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize(
    "args, message",
    [
        (["/nonexistent/recording"], "no such recording"),
        (["--scenario", "no-such-scenario"], "unknown scenario"),
        (["--scenario", "rest", "--figure", "6-9"], "unknown figure"),
        ([], "give either a RECORDING"),
    ],
)
def test_plot_bad_input_is_one_line(tmp_path, args, message):
    r = run_cli("plot", *args, "-o", str(tmp_path / "out"))
    assert r.returncode == 2
    assert message in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "Traceback" not in r.stderr


def test_plot_not_a_recording(tmp_path):
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "x.txt").write_text("hello")
    r = run_cli("plot", str(tmp_path / "junk"), "-o", str(tmp_path / "out"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "not a kinetrack recording" in r.stderr


@pytest.mark.slow
def test_plot_a_recording_with_and_without_truth(tmp_path, capsys):
    from kinetrack.sim import simulate
    from test_process import write_recording

    stream = simulate("four-rotations", device="thesis-nelson2005", seed=1)
    rec = tmp_path / "rec"
    write_recording(rec, stream)
    assert main(["plot", str(rec), "-o", str(tmp_path / "a")]) == 0
    names = sorted(p.rsplit("/", 1)[-1] for p in capsys.readouterr().out.split())
    assert names == ["fig6-1-raw-traces.png", "fig6-2-orientation-arrows.png", "fig6-3-down-vector.png"]
    assert not (rec / "tracks.parquet").exists()  # plotting does not write into the recording
    (tmp_path / "truth").mkdir()
    stream.save_truth(tmp_path / "truth" / "truth.npz")
    assert (
        main(["plot", str(rec), "--truth", str(tmp_path / "truth"), "--figure", "error", "-o", str(tmp_path / "b")])
        == 0
    )
    (path,) = capsys.readouterr().out.split()
    assert path.endswith("orientation-error.png") and png_size(__import__("pathlib").Path(path))[0] > 500
    r = run_cli("plot", str(rec), "--figure", "error", "-o", str(tmp_path / "c"))
    assert r.returncode == 2 and "needs ground truth" in r.stderr and len(r.stderr.strip().splitlines()) == 1
