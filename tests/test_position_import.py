"""Importers of native dataset files into the reference-trial format."""

from __future__ import annotations

import numpy as np
import pytest

from kinetrack.errors import FormatError
from kinetrack.io.import_xio import read_xio_csv
from kinetrack.io.reference_trial import read_reference_trial, write_reference_trial

HEADER = (
    "Time (s),Gyroscope X (deg/s),Gyroscope Y (deg/s),Gyroscope Z (deg/s),Accelerometer X (g),"
    "Accelerometer Y (g),Accelerometer Z (g)\n"
)


def test_xio_csv_units_duplicates_and_gaps(tmp_path):
    rows = [
        "0,0,0,180,0,0,1",
        "0.0025,0,0,180,0,0,1",
        "0.0025,0,0,180,0,0,1",
        "0.005,0,90,0,1,0,0",
        "0.0125,0,0,0,0,0,1",
    ]
    p = tmp_path / "walk.csv"
    p.write_text(HEADER + "\n".join(rows) + "\n")
    trial = read_xio_csv(p)
    np.testing.assert_allclose(trial.time_s, [0, 0.0025, 0.005, 0.0125])
    np.testing.assert_allclose(trial.gyr_rad_s[0], [0, 0, np.pi])
    np.testing.assert_allclose(trial.acc_m_s2[2], [9.80665, 0, 0])
    assert trial.loop_closed and "1 exact duplicate" in trial.source and "1 gaps" in trial.source
    back = read_reference_trial(write_reference_trial(tmp_path / "xio__walk.h5", trial))
    np.testing.assert_array_equal(back.acc_m_s2, trial.acc_m_s2)


def test_xio_csv_errors_are_named(tmp_path):
    p = tmp_path / "other.csv"
    p.write_text("a,b,c\n1,2,3\n")
    with pytest.raises(FormatError, match="not an x-io"):
        read_xio_csv(p)
    p.write_text(HEADER + "0.01,0,0,0,0,0,1\n0.005,0,0,0,0,0,1\n")
    with pytest.raises(FormatError, match="does not increase"):
        read_xio_csv(p)


@pytest.mark.slow
def test_xio_import_equals_the_shared_reference_trial(data_root):
    src = data_root / "xio-gait-tracking" / "short_walk.csv"
    ref = read_reference_trial(data_root / "reference-trials" / "xio-gait-tracking__short_walk.h5")
    mine = read_xio_csv(src)
    np.testing.assert_allclose(mine.time_s, ref.time_s, atol=1e-9)
    np.testing.assert_allclose(mine.gyr_rad_s, ref.gyr_rad_s, atol=1e-12)
    np.testing.assert_allclose(mine.acc_m_s2, ref.acc_m_s2, atol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("side", ["left", "right"])
def test_gaitmap_import_equals_the_shared_reference_trial(data_root, side):
    from kinetrack.io.import_gaitmap import read_gaitmap_example

    mine = read_gaitmap_example(data_root / "gaitmap-example", side)
    ref = read_reference_trial(data_root / "reference-trials" / f"gaitmap-example__{side}.h5")
    np.testing.assert_allclose(mine.time_s, ref.time_s, atol=1e-12)
    np.testing.assert_allclose(mine.gyr_rad_s, ref.gyr_rad_s, atol=1e-12)
    np.testing.assert_allclose(mine.acc_m_s2, ref.acc_m_s2, atol=1e-12)
    assert set(mine.ref) == set(ref.ref)
    for k in ref.ref:
        np.testing.assert_allclose(mine.ref[k], ref.ref[k], atol=1e-9, err_msg=k)


def test_gaitmap_import_refuses_an_unknown_side(tmp_path):
    from kinetrack.io.import_gaitmap import read_gaitmap_example

    with pytest.raises(FormatError, match="side must be"):
        read_gaitmap_example(tmp_path, "middle")
