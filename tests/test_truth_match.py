"""Matching recorded frames to simulator truth by device tick, per wire format's clock width."""

import numpy as np
import pytest

from kinetrack.errors import FormatError
from kinetrack.present import truth as truth_mod
from kinetrack.sim import simulate


@pytest.fixture(scope="module")
def modern():
    return simulate("rest", "modern-imu", seed=2, scenario_options=dict(duration_s=4.0))


def test_imu28_truth_unwraps_the_32_bit_microsecond_clock(modern):
    assert modern.wire_format == "imu28"
    assert truth_mod.truth_from_stream(modern).tick_modulus == 1 << 32


def test_imu28_frames_more_than_65_5_ms_apart_still_match(modern, tmp_path):
    t = truth_mod.truth_from_stream(modern)
    # Every 20th frame at 200 Hz (100 ms apart), the first few lost, and a long gap of ~1 s.
    rec = np.r_[np.arange(7, 300, 20), np.arange(500, len(t), 23)]
    steps_us = np.diff(np.asarray(modern.ticks, dtype=np.int64)[rec])
    assert steps_us.min() > 65536  # each step is more than one wrap of a 16-bit tick
    idx = truth_mod.match_by_tick(t, np.asarray(modern.ticks)[rec], t.time_s[rec])
    np.testing.assert_array_equal(idx, rec)
    # The same through the saved truth (`kinetrack emulate --truth DIR`), which carries the format.
    modern.save_truth(tmp_path / "truth.npz")
    saved = truth_mod.load_truth(tmp_path)
    assert saved.tick_modulus == 1 << 32
    np.testing.assert_array_equal(truth_mod.match_by_tick(saved, np.asarray(modern.ticks)[rec], t.time_s[rec]), rec)


def test_imu28_match_across_the_32_bit_wrap():
    step_us = 100_000  # 10 Hz of frames: 100 ms apart, wraps the 32-bit clock after ~20 frames
    ticks = (np.arange(400, dtype=np.int64) * step_us + (1 << 32) - 2_000_000) % (1 << 32)
    t = truth_mod.Truth(
        time_s=np.arange(400) * 0.1,
        quat=np.tile([1.0, 0, 0, 0], (400, 1)),
        tick=ticks,
        tick_modulus=truth_mod.tick_modulus("imu28"),
    )
    rec = np.r_[np.arange(3, 15), np.arange(40, 390, 3)]
    np.testing.assert_array_equal(truth_mod.match_by_tick(t, ticks[rec], t.time_s[rec]), rec)
    # A tick the truth never had has no partner.
    assert (truth_mod.match_by_tick(t, np.array([12345]), np.array([0.0])) == -1).all()


def test_thesis_truth_keeps_the_16_bit_tick():
    s = simulate("rest", seed=2, scenario_options=dict(duration_s=2.0))
    assert truth_mod.truth_from_stream(s).tick_modulus == 1 << 16
    with pytest.raises(FormatError, match="unknown wire format"):
        truth_mod.tick_modulus("nope")
