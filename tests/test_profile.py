"""Device profiles: loading, errors, the thesis's C.3 conversion, apply ∘ inverse, clipping."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from kinetrack import _core
from kinetrack.calibrate import builtin_profiles, load_profile
from kinetrack.errors import ProfileError
from kinetrack.formats import FORMATS

G0 = 9.80665


def thesis_doc() -> dict:
    return load_profile("thesis-nelson2005").to_dict()


def test_thesis_c3_hand_computed_values():
    p = load_profile("thesis-nelson2005")
    # Data fields (Table 5.1 without tick/sync): 0 yaw, 1 z-acc, 2 y-acc, 3 pitch T, 4 roll,
    # 5 roll T, 6 x-acc, 7 pitch, 8 yaw T.
    row = np.array([[4000, 5800, 4096, 4096, 4196, 4096, 5839, 4106, 4096]], dtype=np.uint16)
    c = p.apply(row)
    # process_data.m: g = (v − 4096)·0.0012207, g = (g + offset)./scale; by hand:
    # x: 1743·0.0012207 = 2.1276801 → 2.1276801/2.1280 = 0.99984967 g
    # y: (0 − 0.0575)/2.1045 = −0.02732240 g
    # z: 1704·0.0012207 = 2.0800728 → (2.0800728 − 0.04)/2.09 = 0.97611139 g
    np.testing.assert_allclose(c.acc_m_s2[0] / G0, [0.99984967, -0.02732240, 0.97611139], atol=1e-7)
    # w = (counts − 4096)·(−0.07324/180·π/2): roll = x = field 4 (+100), pitch = y = field 7
    # (+10), yaw = z = field 0 (−96). 0.07324/180·π/2 = 6.3913957e-4 rad/s per count.
    np.testing.assert_allclose(c.gyr_rad_s[0], [-0.063913957, -0.0063913957, 0.061357399], rtol=1e-7)
    np.testing.assert_allclose(c.temp_c[0], [25.0, 25.0, 25.0])
    assert not c.clipped.any()


def inverse_counts(p, acc_m_s2, gyr_rad_s, temp_c):
    """Oracle: the profile model inverted with numpy (continuous counts, not rounded)."""
    d = p.to_dict()
    a, g, t, mid = d["acc"], d["gyr"], d["temp"], d["adc"]["mid_scale_counts"]
    counts = np.zeros((len(acc_m_s2), 9))
    u = np.linalg.solve(np.array(a["misalignment"]), (acc_m_s2 / G0).T).T
    counts[:, d["channels"]["acc"]] = (u * a["scale"] - a["offset_g"]) / a["counts_to_g"] + mid
    tch = d["channels"]["temp"]
    counts[:, tch] = (temp_c[:, : len(tch)] - t["ref_c"]) * t["counts_per_c"] + t["counts_at_ref"]
    dt = temp_c - g["temp_ref_c"]
    bias = (
        np.array(g["bias_counts"])
        + np.array(g["temp_bias_counts_per_c"]) * dt
        + np.array(g["temp_bias_counts_per_c2"]) * dt**2
    )
    v = np.linalg.solve(np.array(g["misalignment"]), gyr_rad_s.T).T
    counts[:, d["channels"]["gyr"]] = v / g["counts_to_rad_s"] + bias
    return counts


def test_apply_of_inverse_is_identity_with_misalignment_and_temperature_model():
    p = load_profile("thesis-nelson2005").with_updates(
        acc={"misalignment": [[1.0, 0.01, -0.02], [0.005, 1.0, 0.015], [0.0, -0.01, 1.0]]},
        gyr={
            "misalignment": [[1.0, 0.02, 0.0], [-0.01, 1.0, 0.03], [0.0, 0.0, 1.0]],
            "temp_bias_counts_per_c": [1.5, -0.8, 0.3],
            "temp_bias_counts_per_c2": [0.01, 0.0, -0.02],
            "bias_counts": [4100.0, 4080.0, 4111.0],
        },
    )
    rng = np.random.default_rng(1)
    n = 200
    acc = rng.uniform(-1.5, 1.5, (n, 3)) * G0
    gyr = rng.uniform(-2.0, 2.0, (n, 3))
    temp = np.repeat(rng.uniform(20, 40, (n, 1)), 3, axis=1) + rng.uniform(-1, 1, (n, 3))
    counts = inverse_counts(p, acc, gyr, temp)
    # Temperatures are integer counts on the wire: quantise them, then derive the others with
    # the quantised temperature, and keep only exactly integral rows by construction.
    tch = p.channels["temp"]
    counts[:, tch] = np.round(counts[:, tch])
    temp_q = (counts[:, tch] - 4096.0) / 13.76 + 25.0
    counts = inverse_counts(p, acc, gyr, temp_q)
    rounded = np.round(counts)
    c = p.apply(rounded.astype(np.uint16))
    # Half a count of rounding: ≤ 0.5·0.0012207/2.09 g per axis (×(1+misalignment)).
    assert np.max(np.abs(c.acc_m_s2 - acc)) < 0.5 * 0.0012207 / 2.09 * G0 * 1.05
    assert np.max(np.abs(c.gyr_rad_s - gyr)) < 0.5 * 6.3914e-4 * 1.05
    np.testing.assert_allclose(c.temp_c, temp_q, atol=1e-9)


def test_clipping_flags_rails_and_range():
    p = load_profile("thesis-nelson2005")
    rows = np.full((4, 9), 4096, dtype=np.uint16)
    rows[0, 6] = 8191  # x-acc upper rail
    rows[1, 7] = 0  # pitch gyro lower rail
    rows[2, 1] = 4096 + 3000  # z-acc: (3000·0.0012207 − 0.04)/2.09 = 1.733 g > 1.7 g
    rows[3, 1] = 4096 + 2900  # 1.675 g: inside
    c = p.apply(rows)
    assert [tuple(np.flatnonzero(r)) for r in c.clipped] == [(6,), (7,), (1,), ()]
    assert c.acc_clipped[0].tolist() == [True, False, False]
    assert c.gyr_clipped[1].tolist() == [False, True, False]
    assert c.acc_clipped[2].tolist() == [False, False, True]


def test_bad_counts_are_errors():
    p = load_profile("thesis-nelson2005")
    with pytest.raises(_core.CoreError, match="ADC maximum"):
        p.apply(np.full((1, 9), 9000))
    with pytest.raises(_core.CoreError, match=r"shape \(N, 9\)"):
        p.apply(np.zeros((3, 8)))
    with pytest.raises(_core.CoreError, match="integers"):
        p.apply(np.full((1, 9), 4096.5))


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(ProfileError) as e:
        load_profile("no-such-device")
    assert "thesis-nelson2005" in str(e.value)
    assert "thesis-nelson2005" in builtin_profiles()


def test_missing_file_and_bad_json(tmp_path):
    with pytest.raises(ProfileError, match="does not exist"):
        load_profile(tmp_path / "absent.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": ')
    with pytest.raises(ProfileError, match="not valid JSON"):
        load_profile(bad)


@pytest.mark.parametrize(
    "edit, field, words",
    [
        (lambda d: d["acc"].update(misalignment=[[1, 0], [0, 1]]), "acc.misalignment", "3×3"),
        (lambda d: d["acc"]["scale"].__setitem__(2, 0.0), "acc.scale[2]", "zero"),
        (lambda d: d.update(wire_format="mavlink"), "wire_format", "unknown wire format"),
        (lambda d: d["gyr"].pop("counts_to_rad_s"), "gyr.counts_to_rad_s", "missing"),
        (lambda d: d["gyr"]["bias_counts"].__setitem__(0, "4096"), "gyr.bias_counts[0]", "number"),
        (lambda d: d["channels"].update(acc=[6, 2, 11]), "channels.acc[2]", "0..8"),
        (lambda d: d["temp"].update(counts_per_c=0), "temp.counts_per_c", "zero"),
        (lambda d: d.update(version=7), "version", "version 1"),
    ],
)
def test_malformed_profile_names_the_field(tmp_path, edit, field, words):
    d = thesis_doc()
    edit(d)
    path = tmp_path / "p.json"
    path.write_text(json.dumps(d))
    with pytest.raises(ProfileError) as e:
        load_profile(path)
    assert field in str(e.value) and words in str(e.value), str(e.value)


def test_non_finite_value_is_refused():
    d = thesis_doc()
    d["acc"]["offset_g"][0] = math.nan
    with pytest.raises(ProfileError, match=r"'acc.offset_g\[0\]' is not finite"):
        load_profile(d)


def test_save_load_round_trip_keeps_unknown_fields(tmp_path):
    p = load_profile("thesis-nelson2005").with_updates({"acc": {"range_g": 2.0}}, name="mine")
    path = p.save(tmp_path / "mine.json")
    q = load_profile(path)
    assert q == p and q.name == "mine" and q["acc"]["range_g"] == 2.0
    assert "noise_density_ug_sqrt_hz" in q["acc"] and "_doc" in q["channels"]


def test_single_temperature_sensor_feeds_all_gyro_axes():
    p = load_profile("thesis-nelson2005").with_updates(channels={"temp": [3]})
    rows = np.full((1, 9), 4096, dtype=np.uint16)
    rows[0, 3] = 4096 + 138
    np.testing.assert_allclose(p.apply(rows).temp_c[0], [25 + 138 / 13.76] * 3)


@pytest.mark.parametrize("name", builtin_profiles())
def test_every_builtin_profile_validates_and_applies(name):
    p = load_profile(name)
    mid = p["adc"]["mid_scale_counts"]
    c = p.apply(np.full((2, 9), int(mid), dtype=np.uint16))
    assert c.acc_m_s2.shape == (2, 3) and np.isfinite(c.acc_m_s2).all()
    assert p.wire_format in FORMATS
