"""The simulator's modern IMU streams the framed imu28 format: µs timestamps from its own clock at
the sample instant, a link sequence counter, a sensor id, and its native 16-bit counts (checked
against the motion truth at the sample instants, not against the simulator's own formulas)."""

from __future__ import annotations

import numpy as np
import pytest

from kinetrack.calibrate import load_profile
from kinetrack.sim import load_truth, sample, simulate

G = 9.80665


@pytest.fixture(scope="module")
def modern():
    return simulate("walking", "modern-imu", seed=5, scenario_options=dict(walk_s=20.0))


def test_profile_is_the_framed_format_at_native_16_bit_scale():
    p = load_profile("modern-imu")
    assert p.wire_format == "imu28" and p.tick_hz == 1e6
    # a word of +2048 on acc x is 1 g (±16 g on int16), +16.384 on gyr x is 1 °/s (±2000 °/s)
    counts = np.full((1, 9), 32768, dtype=np.uint16)
    counts[0, 0] = 32768 + 2048
    counts[0, 3] = 32768 + 16384
    c = p.apply(counts)
    np.testing.assert_allclose(c.acc_m_s2[0], [G, 0, 0], rtol=1e-12)
    np.testing.assert_allclose(c.gyr_rad_s[0], [np.radians(1000.0), 0, 0], rtol=1e-12)
    np.testing.assert_allclose(c.temp_c[0], [25.0] * 3)
    # the sensor's saturation codes are the rails: flagged, in the word's own field
    counts[0, 1] = 0  # word −32768
    assert np.flatnonzero(p.apply(counts).clipped[0]).tolist() == [1]


def test_frames_carry_seq_sensor_id_and_a_microsecond_clock(modern):
    assert modern.wire_format == "imu28" and modern.sensor_id == 0
    assert modern.ticks.dtype == np.uint32
    np.testing.assert_array_equal(modern.seq, np.arange(len(modern)) % 65536)
    # µs counts of the device clock, latched at each sample instant: the steps are the IMU's
    # period seen by a clock running `tick_error_ppm` fast, to within the 1 µs quantisation
    clock = modern.params["clock"]
    period_s = np.diff(modern.sample_time_s[:, 0])
    expected_us = period_s * 1e6 * (1 + 1e-6 * clock["tick_error_ppm"])
    steps = np.diff(modern.ticks.astype(np.int64))
    assert np.all(np.abs(steps - expected_us) <= 1.0)
    np.testing.assert_array_equal(modern.time_s, modern.ticks.astype(np.int64) / 1e6)
    # the stamp is the sample's, not the send time's: 0.2 ms read latency is not in it
    lag_s = modern.send_time_s - modern.sample_time_s[:, 0]
    np.testing.assert_allclose(lag_s, 2e-4, atol=1e-12)
    offset_s = modern.time_s - modern.sample_time_s[:, 0]
    drift_s = abs(clock["tick_error_ppm"]) * 1e-6 * np.ptp(modern.sample_time_s[:, 0])
    assert np.ptp(offset_s) <= drift_s + 2e-6  # only the clock's own rate error, and 1 µs steps


def test_words_are_the_int16_counts_of_the_offset_binary_fields(modern):
    w = modern.words
    assert w.dtype == np.int16 and w.shape == (len(modern), 7)
    np.testing.assert_array_equal(w.astype(np.int64), modern.data[:, :7].astype(np.int64) - 32768)
    assert np.all(modern.data[:, 7:] == 32768)  # not carried by the frame


def test_native_16_bit_resolution_against_truth_at_the_sample_instants(modern):
    p = load_profile(modern.params["true_profile"])
    cal = p.apply(modern.data)
    truth = sample(modern.motion, modern.sample_time_s[:, 0])
    q_acc = 16.0 / 32768 * G  # 0.49 mg per count
    sigma_acc = modern.params["sensor"]["acc_noise_g"] * G
    assert sigma_acc > 2 * q_acc  # now the sensor's noise, not the transport, limits it
    err = np.asarray(cal.acc_m_s2) - truth["acc_m_s2"]
    assert np.abs(err).max() < q_acc / 2 + 5 * sigma_acc
    np.testing.assert_allclose(err.std(axis=0), np.sqrt(sigma_acc**2 + q_acc**2 / 12), rtol=0.1)
    q_gyr = np.radians(2000.0 / 32768)
    sigma_gyr = modern.params["sensor"]["gyr_noise_rad_s"]
    gerr = np.asarray(cal.gyr_rad_s) - truth["gyr_rad_s"]
    assert np.abs(gerr).max() < q_gyr / 2 + 5 * sigma_gyr
    np.testing.assert_allclose(gerr.std(axis=0), np.sqrt(sigma_gyr**2 + q_gyr**2 / 12), rtol=0.1)


def test_saved_truth_keeps_the_frame_fields(modern, tmp_path):
    modern.save_truth(tmp_path / "t")
    back = load_truth(tmp_path / "t")
    assert back.wire_format == "imu28" and back.meta["sensor_id"] == 0
    np.testing.assert_array_equal(back.seq, modern.seq)
    np.testing.assert_array_equal(back.ticks, modern.ticks)


def test_thesis_device_is_unchanged():
    s = simulate("rest", seed=0, scenario_options=dict(duration_s=3.0))
    assert s.wire_format == "thesis22" and s.seq is None and s.ticks.dtype == np.uint16
    np.testing.assert_array_equal(s.words, s.data)
    # the thesis tick is latched at send start, 512 Hz
    np.testing.assert_array_equal(s.time_s * 512.0, np.round(s.time_s * 512.0))
