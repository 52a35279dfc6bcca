//! Binding of kinetrack_core::analyse::sleep: epoch angles, nights (sleep period and sleep /
//! wake within it) and the rest-activity rhythm. Parameters are keyword arguments over the
//! core's serde defaults.

use kinetrack_core::analyse::sleep::{self, SleepParams};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{into_array2, rows, to_array1, vector, RowsView};
use crate::errors::to_py;
use crate::json::{to_py_obj, typed_params};

/// Samples → per-epoch {angle_z_deg (E,), gravity (E, 3)} on origin_s + k·epoch_s.
#[pyfunction]
fn sleep_epoch_angles<'py>(
    py: Python<'py>,
    time_s: &Bound<'py, PyAny>,
    acc_m_s2: &Bound<'py, PyAny>,
    origin_s: f64,
    epoch_s: f64,
    n_epochs: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let t = vector("time_s", time_s)?;
    let a = RowsView::<3>::new("acc_m_s2", acc_m_s2)?;
    let ar = a.rows();
    let out = py
        .detach(|| sleep::epoch_angles(&t, ar, origin_s, epoch_s, n_epochs))
        .map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("angle_z_deg", to_array1(py, out.angle_z_deg))?;
    d.set_item("gravity", into_array2(py, out.gravity))?;
    Ok(d)
}

/// HDCZA rest flags of one window's angle-z and its threshold (degrees).
#[pyfunction]
#[pyo3(signature = (angle_z_deg, **params))]
fn hdcza_rest<'py>(
    angle_z_deg: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<(Vec<bool>, f64)> {
    let p = typed_params!("SleepParams", SleepParams, params);
    let az = vector("angle_z_deg", angle_z_deg)?;
    sleep::hdcza_rest(&az, &p).map_err(to_py)
}

/// Nights of the windows ((W, 2) epoch positions [a, b)): a list of dicts (see the core's
/// `Night`). `lying` (E,) 1 / 0 / NaN selects the trunk rule; without it HDCZA on angle-z.
#[pyfunction]
#[pyo3(signature = (angle_z_deg, windows, gravity=None, lying=None, **params))]
fn sleep_nights<'py>(
    py: Python<'py>,
    angle_z_deg: &Bound<'py, PyAny>,
    windows: Vec<(usize, usize)>,
    gravity: Option<&Bound<'py, PyAny>>,
    lying: Option<&Bound<'py, PyAny>>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    let p = typed_params!("SleepParams", SleepParams, params);
    let az = vector("angle_z_deg", angle_z_deg)?;
    let g = gravity.map(|g| rows::<3>("gravity", g)).transpose()?;
    let l = lying.map(|l| vector("lying", l)).transpose()?;
    let out = py
        .detach(|| sleep::nights(&az, g.as_deref(), l.as_deref(), &windows, &p))
        .map_err(to_py)?;
    to_py_obj(py, serde_json::to_string(&out))
}

/// IS, IV, RA, L5, M10 (+ starts in hours, n_values) of values with `per_day` values a day.
#[pyfunction]
fn rest_activity<'py>(
    py: Python<'py>,
    values: &Bound<'py, PyAny>,
    per_day: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let v = vector("values", values)?;
    let r = sleep::rest_activity(&v, per_day).map_err(to_py)?;
    to_py_obj(py, serde_json::to_string(&r))
}

/// The core's default sleep parameters.
#[pyfunction]
fn sleep_params<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
    to_py_obj(py, serde_json::to_string(&SleepParams::default()))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(sleep_epoch_angles, m)?)?;
    m.add_function(wrap_pyfunction!(hdcza_rest, m)?)?;
    m.add_function(wrap_pyfunction!(sleep_nights, m)?)?;
    m.add_function(wrap_pyfunction!(rest_activity, m)?)?;
    m.add_function(wrap_pyfunction!(sleep_params, m)?)?;
    Ok(())
}
