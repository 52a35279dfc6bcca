"""Sensor and firmware models: counts decode to the truth, C.1 timing, saturation, ticks."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kinetrack import _core
from kinetrack.errors import FormatError, KinetrackError, ProfileError
from kinetrack.sim import firmware, load_truth, sample, scenario, simulate

G = 9.80665
THESIS_RAD_PER_COUNT = -0.07324 / 180.0 * np.pi / 2.0  # process_data.m


@pytest.fixture(scope="module")
def walk():
    return simulate("walking", "thesis-nelson2005", seed=11, scenario_options=dict(walk_s=30.0))


@pytest.fixture(scope="module")
def fall():
    return simulate("fall", "thesis-nelson2005", seed=2)


@pytest.fixture(scope="module")
def modern():
    return simulate("walking", "modern-imu", seed=5, scenario_options=dict(walk_s=20.0))


# --- oracles: the C.3 conversion written out, with a profile's numbers --------------------------


def decode_acc_g(p, data):
    a, ch = p["acc"], p["channels"]["acc"]
    u = np.stack(
        [((data[:, k] - 4096.0) * a["counts_to_g"] + a["offset_g"][i]) / a["scale"][i] for i, k in enumerate(ch)],
        axis=1,
    )
    return u @ np.asarray(a["misalignment"]).T


def decode_temp_c(p, data):
    t = p["temp"]
    return np.stack(
        [t["ref_c"] + (data[:, k] - t["counts_at_ref"]) / t["counts_per_c"] for k in p["channels"]["temp"]], axis=1
    )


def decode_gyr(p, data):
    g, ch = p["gyr"], p["channels"]["gyr"]
    temp = decode_temp_c(p, data)
    temp = np.repeat(temp, 3, axis=1) if temp.shape[1] == 1 else temp
    dt = temp - g["temp_ref_c"]
    b = (
        np.asarray(g["bias_counts"])
        + np.asarray(g["temp_bias_counts_per_c"]) * dt
        + np.asarray(g.get("temp_bias_counts_per_c2", [0, 0, 0])) * dt**2
    )
    v = (data[:, ch] - b) * g["counts_to_rad_s"]
    return v @ np.asarray(g["misalignment"]).T


def truth_at_fields(s, fields, key):
    """Truth `key` for each axis at its own field's sample instant."""
    return np.stack([sample(s.motion, s.sample_time_s[:, k])[key][:, i] for i, k in enumerate(fields)], axis=1)


# --- thesis firmware timing (Appendix C.1) ------------------------------------------------------


def test_thesis_packet_rate_about_30_hz_and_irregular(walk):
    dt = np.diff(walk.time_s)
    rate = 1.0 / dt.mean()
    assert 28.5 < rate < 31.5
    assert len(np.unique(np.diff(walk.ticks.astype(np.int64)) % 65536)) >= 2
    period = np.diff(walk.send_time_s)
    assert period.std() > 1e-5  # the conversion time follows the input level
    assert period.max() - period.min() > 1e-4


def test_c1_channel_pairs_order_and_direct_input(walk):
    st = walk.sample_time_s
    for j in range(4):
        np.testing.assert_array_equal(st[:, j], st[:, 4 + j])  # mux 1 and mux 2 simultaneous
    np.testing.assert_array_equal(st[:, 8], st[:, 3])  # the direct input keeps the last conversion
    assert np.all(np.diff(st[:, :4], axis=1) > 0)  # four conversions one after the other
    assert np.all(walk.send_time_s > st.max(axis=1))
    assert np.all(st[1:, 0] > walk.send_time_s[:-1])  # the next packet starts after the send
    timing = firmware.ThesisTiming()
    conv_gap = np.diff(st[:, :4], axis=1)
    lo = timing.integration_s + timing.loop_cycles / timing.cpu_hz
    hi = lo + timing.rundown_full_s + timing.jitter_cycles / timing.cpu_hz
    assert conv_gap.min() >= lo - 1e-12 and conv_gap.max() <= hi + 1e-12
    bytes_s = walk.send_end_s - walk.send_time_s
    np.testing.assert_allclose(bytes_s, 22 * 10 / 115200)


def test_conversion_time_grows_with_input_level():
    timing = firmware.ThesisTiming(jitter_cycles=0.0)
    rng = np.random.default_rng(0)

    def period_at(level):
        def avg(a, b):
            return np.full((len(a), 9), level * 8192.0)

        s = firmware.thesis_schedule(avg, 10.0, 13, timing, rng)
        return np.diff(s.send_time_s).mean()

    conv = lambda cycles: cycles * 16 / 24e6 + 300 / 24e6  # noqa: E731 (ADC clock = CPU/16)
    send = 21 * 10 / 115200
    assert period_at(0.0) == pytest.approx(4 * conv(7868) + send, rel=1e-9)
    assert period_at(1.0) == pytest.approx(4 * conv(14972) + send, rel=1e-9)
    assert 1 / period_at(0.5) == pytest.approx(30.0, abs=1.0)


def test_tick_is_512_hz_counter_latched_at_send(walk):
    clock = walk.params["clock"]
    f = 512.0 * (1 + 1e-6 * clock["tick_error_ppm"])
    expect = np.floor((walk.send_time_s - clock["tick_reset_s"]) * f + clock["tick_phase"])
    np.testing.assert_array_equal(walk.ticks, (expect % 65536).astype(np.uint16))
    # the host's tick/512 is the true send time since reset, to one tick and the clock error
    since_reset = walk.send_time_s - clock["tick_reset_s"]
    err = walk.time_s - since_reset
    assert np.abs(err).max() < 1 / 512 + abs(clock["tick_error_ppm"]) * 1e-6 * since_reset.max() + 1e-12


def test_tick_wraps_after_128_s():
    s = simulate("rest", seed=1, scenario_options=dict(duration_s=140.0))
    d = np.diff(s.ticks.astype(np.int64))
    wraps = np.flatnonzero(d < 0)
    assert len(wraps) == 1
    assert s.time_s[wraps[0] + 1] == pytest.approx(128.0, abs=0.1)
    assert np.all(np.diff(s.time_s) > 0)  # the host's unwrapped time keeps increasing
    assert s.ticks.dtype == np.uint16 and s.data.dtype == np.uint16


# --- counts decode to the truth -----------------------------------------------------------------


def test_counts_decode_with_true_profile_to_truth_within_noise(walk):
    p = walk.params["true_profile"]
    acc = decode_acc_g(p, walk.data.astype(float)) * G
    true_acc = truth_at_fields(walk, p["channels"]["acc"], "acc_m_s2")
    err = acc - true_acc
    sensor = walk.params["sensor"]
    q_g = 0.0012207 / 2.09  # one count, in g
    sigma = np.hypot(sensor["acc_noise_g"], q_g / np.sqrt(12)) * G
    assert 0.05 < sensor["acc_noise_g"] * 1e3 < 2.0  # 110 µg/√Hz over tens of Hz: about a mg
    assert np.abs(err.mean(axis=0)).max() < 0.2 * sigma
    np.testing.assert_allclose(err.std(axis=0), sigma, rtol=0.15)

    gyr = decode_gyr(p, walk.data.astype(float))
    true_gyr = truth_at_fields(walk, p["channels"]["gyr"], "gyr_rad_s")
    err = gyr - true_gyr
    sigma = np.hypot(sensor["gyr_noise_rad_s"], abs(THESIS_RAD_PER_COUNT) / np.sqrt(12))
    assert np.abs(err.mean(axis=0)).max() < 0.2 * sigma
    np.testing.assert_allclose(err.std(axis=0), sigma, rtol=0.15)

    temp = decode_temp_c(p, walk.data.astype(float))
    np.testing.assert_allclose(temp, walk.truth["temp_c"], atol=0.3)


def test_nominal_profile_misses_what_calibration_should_find(walk):
    # decoding with the thesis's published constants leaves real offsets for calibration
    nominal = walk.profile
    rest = walk.truth["labels"] == "standing"
    gyr_nom = decode_gyr(nominal, walk.data[rest].astype(float))
    bias = gyr_nom.mean(axis=0) - walk.truth["gyr_rad_s"][rest].mean(axis=0)
    np.testing.assert_allclose(bias, walk.truth["gyr_bias_rad_s"][rest].mean(axis=0), atol=0.003)
    assert np.abs(bias).max() > np.radians(0.1)
    acc_nom = decode_acc_g(nominal, walk.data[rest].astype(float)) * G
    assert np.abs(acc_nom.mean(0) - walk.truth["acc_m_s2"][rest].mean(0)).max() > 0.02


@pytest.mark.slow
def test_temperature_warms_slowly_and_the_gyro_bias_follows_it():
    s = simulate("rest", seed=3, scenario_options=dict(duration_s=600.0))
    temp = s.truth["temp_c"]
    assert np.all(np.diff(temp, axis=0) >= 0) and 2.0 < (temp[-1] - temp[0]).min() < 10.0
    counts_per_c = s.profile["temp"]["counts_per_c"]
    assert counts_per_c == pytest.approx(8.4e-3 / (5.0 / 8192), rel=0.01)  # 8.4 mV/K on a 5 V 13-bit ADC
    # from the counts alone: the nominal decode's gyro offset against the decoded temperature
    # follows the device's true bias(T) (what a temperature calibration must find)
    p_true = s.params["true_profile"]
    t_dec = decode_temp_c(p_true, s.data.astype(float))
    offset_counts = s.data[:, s.profile["channels"]["gyr"]].astype(float)
    g = p_true["gyr"]
    for i in range(3):
        dt = t_dec[:, i] - g["temp_ref_c"]
        fit = np.polynomial.polynomial.polyfit(dt, offset_counts[:, i], 1)
        mid = dt.mean()
        true_slope = g["temp_bias_counts_per_c"][i] + 2 * g["temp_bias_counts_per_c2"][i] * mid
        assert fit[1] == pytest.approx(true_slope, abs=0.25)
    assert np.ptp(s.truth["gyr_bias_rad_s"], axis=0).max() > np.radians(0.05)


def test_ideal_device_decodes_with_its_own_profile():
    s = simulate("four-rotations", seed=4, ideal=True, scenario_options=dict(rest_s=3.0, final_rest_s=2.0))
    assert s.params["clock"]["tick_error_ppm"] == 0.0
    acc = decode_acc_g(s.profile, s.data.astype(float)) * G
    err = acc - truth_at_fields(s, s.profile["channels"]["acc"], "acc_m_s2")
    assert np.abs(err).max() < 6 * (s.params["sensor"]["acc_noise_g"] * G) + 0.01


def test_core_calib_apply_peer_agrees(walk):
    p = walk.params["true_profile"]
    out = _core.calib_apply(json.dumps(p), walk.data)
    np.testing.assert_allclose(out["acc_m_s2"], decode_acc_g(p, walk.data.astype(float)) * G, atol=1e-9)
    np.testing.assert_allclose(out["gyr_rad_s"], decode_gyr(p, walk.data.astype(float)), atol=1e-9)


# --- saturation in the fall ---------------------------------------------------------------------


def test_fall_saturates_at_1_7_g_and_150_deg_s(fall):
    p = fall.profile
    impact = next(e for e in fall.events if e["type"] == "impact")
    assert impact["peak_acc_m_s2"] > 3 * G
    acc = decode_acc_g(p, fall.data.astype(float))  # nominal = ideal scale for saturation levels
    assert np.abs(acc).max() <= 1.7 * 1.05 + 0.005
    near = np.abs(fall.send_time_s - impact["time_s"]) < 0.3
    assert np.abs(acc[near]).max() > 1.6
    gyr_counts = fall.data[:, p["channels"]["gyr"]]
    true_rate = np.abs(truth_at_fields(fall, p["channels"]["gyr"], "gyr_rad_s"))
    over = true_rate > np.radians(150) * 1.1
    assert over.any()
    assert np.all((gyr_counts[over] == 0) | (gyr_counts[over] == 8191) | (np.abs(gyr_counts[over] - 4096.0) > 3900))
    assert fall.data.max() <= 8191


# --- modern IMU ---------------------------------------------------------------------------------


def test_modern_imu_regular_200_hz_simultaneous(modern):
    st = modern.sample_time_s
    assert np.all(st == st[:, :1])
    period = np.diff(st[:, 0])
    assert np.ptp(period) < 1e-9
    rate = modern.params["timing"]["rate_hz"] * (1 + 1e-6 * modern.params["timing"]["rate_error_ppm"])
    assert 1 / period.mean() == pytest.approx(rate, rel=1e-9)
    assert abs(1 / period.mean() - 200.0) < 200.0 * 0.002
    assert 190 < 1 / np.diff(modern.time_s).mean() < 210


# --- determinism, files, frames, errors ---------------------------------------------------------


def test_deterministic_with_seed():
    opts = dict(walk_s=6.0)
    a = simulate("walking", seed=9, scenario_options=opts)
    b = simulate("walking", seed=9, scenario_options=opts)
    c = simulate("walking", seed=10, scenario_options=opts)
    np.testing.assert_array_equal(a.data, b.data)
    np.testing.assert_array_equal(a.ticks, b.ticks)
    np.testing.assert_array_equal(a.sample_time_s, b.sample_time_s)
    assert a.params == b.params
    assert len(a) != len(c) or not np.array_equal(a.data, c.data)


def test_save_truth_and_frames(tmp_path, walk):
    npz, meta = walk.save_truth(tmp_path / "walk")
    back = load_truth(npz)
    doc = back.meta
    np.testing.assert_array_equal(back.data, walk.data)
    np.testing.assert_array_equal(back.ticks, walk.ticks)
    assert set(back.truth) == set(walk.truth)
    np.testing.assert_array_equal(back.truth["quat"], walk.truth["quat"])
    np.testing.assert_array_equal(back.truth["labels"], walk.truth["labels"])
    # a directory holding truth.npz/truth.json (as `kinetrack emulate --truth DIR` writes it)
    (tmp_path / "dir").mkdir()
    walk.save_truth(tmp_path / "dir" / "truth.npz")
    np.testing.assert_array_equal(load_truth(tmp_path / "dir").time_s, walk.time_s)
    meta.write_text("{")
    with pytest.raises(FormatError, match="not valid JSON"):
        load_truth(npz)
    assert doc["device"] == "thesis-nelson2005" and doc["scenario"] == "walking" and doc["seed"] == 11
    assert doc["params"]["true_profile"]["gyr"]["bias_counts"] == walk.params["true_profile"]["gyr"]["bias_counts"]
    assert [e["time_s"] for e in doc["events"]] == [e["time_s"] for e in walk.events]
    frames = list(walk.iter_frames())
    assert len(frames) == len(walk)
    assert frames[5][0] == int(walk.ticks[5]) and np.array_equal(frames[5][1], walk.data[5])


def test_unknown_device():
    with pytest.raises(ProfileError, match="unknown device 'imu9000'.*modern-imu.*thesis-nelson2005"):
        simulate("rest", device="imu9000")


def test_noise_bandwidth_closed_form_matches_numeric_integral():
    # ENBW = ∫ |H_pole(f)|² |H_box(f)|² df, one-pole −3 dB at fc, then the mean over T
    for fc, T in [(50.0, 7868 * 16 / 24e6), (40.0, 0.002), (10.0, 0.05)]:
        f = np.linspace(0.0, 2000.0 * fc, 4_000_001)
        integrand = np.sinc(f * T) ** 2 / (1.0 + (f / fc) ** 2)
        numeric = np.sum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(f))
        assert firmware.noise_bandwidth_hz(fc, T) == pytest.approx(numeric, rel=2e-3)
    assert firmware.noise_bandwidth_hz(50.0, 0.0) == pytest.approx(np.pi / 2 * 50.0)


def test_bad_simulate_input():
    with pytest.raises(KinetrackError, match="too short"):
        simulate("rest", scenario_options=dict(duration_s=0.01))
    with pytest.raises(KinetrackError, match="scenario_options"):
        simulate(scenario("rest", duration_s=1.0), scenario_options=dict(duration_s=2.0))
