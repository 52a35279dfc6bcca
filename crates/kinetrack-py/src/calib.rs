//! Binding of kinetrack_core::calib. Profiles cross as JSON text (the Python `Profile` keeps the
//! document); results come back as dicts of numpy arrays and floats.

use kinetrack_core::calib::{
    apply, profile::Profile, segments, six_position, startup, temperature,
};
use kinetrack_core::error::check;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{into_array2, rows, to_array1, to_array2, vec3, vector};
use crate::errors::{to_py, CoreError};

fn parse(profile_json: &str) -> PyResult<Profile> {
    Profile::from_json(profile_json).map_err(to_py)
}

fn vec3_or_zero(name: &str, obj: Option<&Bound<'_, PyAny>>) -> PyResult<[f64; 3]> {
    obj.map_or(Ok([0.0; 3]), |o| vec3(name, o))
}

fn bool_array2<'py>(py: Python<'py>, rows: &[[bool; 9]]) -> Bound<'py, PyArray2<bool>> {
    let flat: Vec<bool> = rows.iter().flat_map(|r| r.iter().copied()).collect();
    PyArray1::from_vec(py, flat)
        .reshape([rows.len(), 9])
        .expect("row count times 9 equals the flat length")
}

/// Counts (N, 9) as u16: integer values 0..65535 only (a float with a fraction is not a count).
/// A uint16 array (what the decoders return) is read as it is, without the float round trip.
fn counts_rows(obj: &Bound<'_, PyAny>) -> PyResult<Vec<[u16; 9]>> {
    if let Ok(arr) = obj.extract::<numpy::PyReadonlyArray2<'_, u16>>() {
        let v = arr.as_array();
        if v.ncols() != 9 {
            return Err(CoreError::new_err(format!(
                "counts must have shape (N, 9); got {:?}",
                v.shape()
            )));
        }
        return Ok(v
            .outer_iter()
            .map(|r| std::array::from_fn(|f| r[f]))
            .collect());
    }
    let r = rows::<9>("counts", obj)?;
    r.iter()
        .enumerate()
        .map(|(n, row)| {
            let mut out = [0u16; 9];
            for (f, v) in row.iter().enumerate() {
                if !(v.is_finite() && v.fract() == 0.0 && (0.0..=65535.0).contains(v)) {
                    return Err(CoreError::new_err(format!(
                        "counts row {n} field {f} is {v}: counts are integers 0..65535"
                    )));
                }
                out[f] = *v as u16;
            }
            Ok(out)
        })
        .collect()
}

/// Validate a profile and return it with defaults filled in (JSON text).
#[pyfunction]
fn calib_profile_normalize(profile_json: &str) -> PyResult<String> {
    Ok(parse(profile_json)?.to_json())
}

/// Counts (N, 9) → dict(acc_m_s2 (N,3), gyr_rad_s (N,3), temp_c (N,3), clipped (N,9) bool).
#[pyfunction]
fn calib_apply<'py>(
    py: Python<'py>,
    profile_json: &str,
    counts: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = parse(profile_json)?;
    let c = counts_rows(counts)?;
    let out = py.detach(|| apply::apply(&p, &c)).map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("clipped", bool_array2(py, &out.clipped))?;
    d.set_item("acc_m_s2", into_array2(py, out.acc_m_s2))?;
    d.set_item("gyr_rad_s", into_array2(py, out.gyr_rad_s))?;
    d.set_item("temp_c", into_array2(py, out.temp_c))?;
    Ok(d)
}

/// `matrix · (acc − offset_m_s2)` for samples already in m/s² (N, 3).
#[pyfunction]
fn calib_correct_acc<'py>(
    py: Python<'py>,
    acc_m_s2: &Bound<'py, PyAny>,
    offset_m_s2: &Bound<'py, PyAny>,
    matrix: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let a = rows::<3>("acc_m_s2", acc_m_s2)?;
    let b = vec3("offset_m_s2", offset_m_s2)?;
    let m = rows::<3>("matrix", matrix)?;
    let m: [[f64; 3]; 3] = m.try_into().map_err(|m: Vec<_>| {
        CoreError::new_err(format!("matrix must be 3×3; got {} rows", m.len()))
    })?;
    let out = py
        .detach(|| apply::correct_acc(&a, &b, &m))
        .map_err(to_py)?;
    Ok(into_array2(py, out))
}

/// Fold `acc_true = matrix · (acc − offset_m_s2)` into the profile; returns the new JSON.
#[pyfunction]
fn calib_profile_with_acc_correction(
    profile_json: &str,
    offset_m_s2: &Bound<'_, PyAny>,
    matrix: &Bound<'_, PyAny>,
) -> PyResult<String> {
    let p = parse(profile_json)?;
    let b = vec3("offset_m_s2", offset_m_s2)?;
    let m = rows::<3>("matrix", matrix)?;
    let m: [[f64; 3]; 3] = m.try_into().map_err(|m: Vec<_>| {
        CoreError::new_err(format!("matrix must be 3×3; got {} rows", m.len()))
    })?;
    Ok(p.with_acc_correction(&b, &m).map_err(to_py)?.to_json())
}

/// Add a gyro bias model (rad/s, about the profile's gyr.temp_ref_c) to the profile.
#[pyfunction]
#[pyo3(signature = (profile_json, bias_rad_s, slope_rad_s_per_c=None, curvature_rad_s_per_c2=None))]
fn calib_profile_with_gyro_bias(
    profile_json: &str,
    bias_rad_s: &Bound<'_, PyAny>,
    slope_rad_s_per_c: Option<&Bound<'_, PyAny>>,
    curvature_rad_s_per_c2: Option<&Bound<'_, PyAny>>,
) -> PyResult<String> {
    let p = parse(profile_json)?;
    let b = vec3("bias_rad_s", bias_rad_s)?;
    let s = vec3_or_zero("slope_rad_s_per_c", slope_rad_s_per_c)?;
    let c = vec3_or_zero("curvature_rad_s_per_c2", curvature_rad_s_per_c2)?;
    Ok(p.with_gyro_bias_model(&b, &s, &c).map_err(to_py)?.to_json())
}

/// Accelerometer fit from per-pose means (K, 3) m/s²; model "auto" | "diagonal" | "full".
#[pyfunction]
#[pyo3(signature = (mean_acc_m_s2, model="auto"))]
fn calib_fit_six_position<'py>(
    py: Python<'py>,
    mean_acc_m_s2: &Bound<'py, PyAny>,
    model: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let a = rows::<3>("mean_acc_m_s2", mean_acc_m_s2)?;
    let m = six_position::Model::parse(model).map_err(to_py)?;
    let f = six_position::fit(&a, m).map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("model", f.model.name())?;
    d.set_item("offset_m_s2", to_array1(py, f.offset_m_s2.to_vec()))?;
    d.set_item("matrix", to_array2(py, &f.matrix))?;
    d.set_item("residual_m_s2", to_array1(py, f.residual_m_s2))?;
    d.set_item("residual_rms_m_s2", f.residual_rms_m_s2)?;
    d.set_item("residual_max_m_s2", f.residual_max_m_s2)?;
    d.set_item("initial_rms_m_s2", f.initial_rms_m_s2)?;
    d.set_item("condition", f.condition)?;
    d.set_item("iterations", f.iterations)?;
    d.set_item("n_poses", a.len())?;
    d.set_item("max_condition", six_position::MAX_CONDITION)?;
    Ok(d)
}

/// Per-axis gyro bias polynomial of temperature from rest samples: temp_c (N,3), gyr (N,3).
#[pyfunction]
#[pyo3(signature = (temp_c, gyr_rad_s, degree=1, ref_c=25.0))]
fn calib_fit_temperature<'py>(
    py: Python<'py>,
    temp_c: &Bound<'py, PyAny>,
    gyr_rad_s: &Bound<'py, PyAny>,
    degree: usize,
    ref_c: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let t = rows::<3>("temp_c", temp_c)?;
    let g = rows::<3>("gyr_rad_s", gyr_rad_s)?;
    let f = temperature::fit(&t, &g, degree, ref_c).map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("degree", f.degree)?;
    d.set_item("ref_c", f.ref_c)?;
    d.set_item("bias_rad_s", to_array1(py, f.bias_rad_s.to_vec()))?;
    d.set_item(
        "slope_rad_s_per_c",
        to_array1(py, f.slope_rad_s_per_c.to_vec()),
    )?;
    d.set_item(
        "curvature_rad_s_per_c2",
        to_array1(py, f.curvature_rad_s_per_c2.to_vec()),
    )?;
    d.set_item(
        "residual_rms_rad_s",
        to_array1(py, f.residual_rms_rad_s.to_vec()),
    )?;
    d.set_item(
        "initial_rms_rad_s",
        to_array1(py, f.initial_rms_rad_s.to_vec()),
    )?;
    d.set_item("temp_min_c", to_array1(py, f.temp_min_c.to_vec()))?;
    d.set_item("temp_max_c", to_array1(py, f.temp_max_c.to_vec()))?;
    d.set_item("n", f.n)?;
    Ok(d)
}

/// Start-up window statistics and rest test; unset limits take the core's defaults.
#[pyfunction]
#[pyo3(signature = (time_s, acc_m_s2, gyr_rad_s, window_s=None, gyr_std_max_rad_s=None, acc_std_max_m_s2=None, acc_norm_tol_m_s2=None))]
#[allow(clippy::too_many_arguments)]
fn calib_startup<'py>(
    py: Python<'py>,
    time_s: &Bound<'py, PyAny>,
    acc_m_s2: &Bound<'py, PyAny>,
    gyr_rad_s: &Bound<'py, PyAny>,
    window_s: Option<f64>,
    gyr_std_max_rad_s: Option<f64>,
    acc_std_max_m_s2: Option<f64>,
    acc_norm_tol_m_s2: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let t = vector("time_s", time_s)?;
    let g = rows::<3>("gyr_rad_s", gyr_rad_s)?;
    let a = rows::<3>("acc_m_s2", acc_m_s2)?;
    let def = startup::StartupParams::default();
    let p = startup::StartupParams {
        window_s: window_s.unwrap_or(def.window_s),
        gyr_std_max_rad_s: gyr_std_max_rad_s.unwrap_or(def.gyr_std_max_rad_s),
        acc_std_max_m_s2: acc_std_max_m_s2.unwrap_or(def.acc_std_max_m_s2),
        acc_norm_tol_m_s2: acc_norm_tol_m_s2.unwrap_or(def.acc_norm_tol_m_s2),
    };
    let s = startup::startup(&t, &g, &a, &p).map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("n", s.n)?;
    d.set_item("window_s", s.window_s)?;
    d.set_item("gyr_mean_rad_s", to_array1(py, s.gyr_mean_rad_s.to_vec()))?;
    d.set_item("gyr_std_rad_s", to_array1(py, s.gyr_std_rad_s.to_vec()))?;
    d.set_item("acc_mean_m_s2", to_array1(py, s.acc_mean_m_s2.to_vec()))?;
    d.set_item("acc_std_m_s2", to_array1(py, s.acc_std_m_s2.to_vec()))?;
    d.set_item("acc_norm_m_s2", s.acc_norm_m_s2)?;
    d.set_item("down", to_array1(py, s.down.to_vec()))?;
    d.set_item("quat", to_array1(py, s.quat.to_vec()))?;
    d.set_item("at_rest", s.at_rest)?;
    d.set_item("reasons", s.reasons)?;
    d.set_item("limits", {
        let l = PyDict::new(py);
        l.set_item("gyr_std_max_rad_s", p.gyr_std_max_rad_s)?;
        l.set_item("acc_std_max_m_s2", p.acc_std_max_m_s2)?;
        l.set_item("acc_norm_tol_m_s2", p.acc_norm_tol_m_s2)?;
        l
    })?;
    Ok(d)
}

/// Static segments of a continuous recording (the poses of a six-position calibration).
#[pyfunction]
#[pyo3(signature = (time_s, acc_m_s2, gyr_rad_s, window_s=None, min_duration_s=None, gyr_std_max_rad_s=None, acc_std_max_m_s2=None))]
#[allow(clippy::too_many_arguments)]
fn calib_static_segments<'py>(
    py: Python<'py>,
    time_s: &Bound<'py, PyAny>,
    acc_m_s2: &Bound<'py, PyAny>,
    gyr_rad_s: &Bound<'py, PyAny>,
    window_s: Option<f64>,
    min_duration_s: Option<f64>,
    gyr_std_max_rad_s: Option<f64>,
    acc_std_max_m_s2: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let t = vector("time_s", time_s)?;
    let g = rows::<3>("gyr_rad_s", gyr_rad_s)?;
    let a = rows::<3>("acc_m_s2", acc_m_s2)?;
    let def = segments::SegmentParams::default();
    let p = segments::SegmentParams {
        window_s: window_s.unwrap_or(def.window_s),
        min_duration_s: min_duration_s.unwrap_or(def.min_duration_s),
        gyr_std_max_rad_s: gyr_std_max_rad_s.unwrap_or(def.gyr_std_max_rad_s),
        acc_std_max_m_s2: acc_std_max_m_s2.unwrap_or(def.acc_std_max_m_s2),
    };
    check::same_len("time_s", t.len(), "acc_m_s2", a.len()).map_err(to_py)?;
    let segs = segments::static_segments(&t, &g, &a, &p).map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("start", segs.iter().map(|s| s.start).collect::<Vec<_>>())?;
    d.set_item("stop", segs.iter().map(|s| s.stop).collect::<Vec<_>>())?;
    d.set_item(
        "duration_s",
        to_array1(py, segs.iter().map(|s| s.duration_s).collect()),
    )?;
    d.set_item(
        "mean_acc_m_s2",
        to_array2(
            py,
            &segs.iter().map(|s| s.mean_acc_m_s2).collect::<Vec<_>>(),
        ),
    )?;
    d.set_item(
        "mean_gyr_rad_s",
        to_array2(
            py,
            &segs.iter().map(|s| s.mean_gyr_rad_s).collect::<Vec<_>>(),
        ),
    )?;
    d.set_item(
        "std_acc_m_s2",
        to_array2(py, &segs.iter().map(|s| s.std_acc_m_s2).collect::<Vec<_>>()),
    )?;
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(calib_profile_normalize, m)?)?;
    m.add_function(wrap_pyfunction!(calib_apply, m)?)?;
    m.add_function(wrap_pyfunction!(calib_correct_acc, m)?)?;
    m.add_function(wrap_pyfunction!(calib_profile_with_acc_correction, m)?)?;
    m.add_function(wrap_pyfunction!(calib_profile_with_gyro_bias, m)?)?;
    m.add_function(wrap_pyfunction!(calib_fit_six_position, m)?)?;
    m.add_function(wrap_pyfunction!(calib_fit_temperature, m)?)?;
    m.add_function(wrap_pyfunction!(calib_startup, m)?)?;
    m.add_function(wrap_pyfunction!(calib_static_segments, m)?)?;
    Ok(())
}
