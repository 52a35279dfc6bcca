//! Binding of kinetrack_core::nav::pdr: step-and-heading dead reckoning for a trunk / lower-back
//! sensor. Parameters are keyword arguments over the core's serde defaults.

use kinetrack_core::nav::pdr;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{rows, to_array1, to_array2, vector};
use crate::errors::to_py;
use crate::json::typed_params;

/// `nav_step_heading(time_s, quat, acc_m_s2, ic_time_s, **params) -> dict` with per-step
/// `step_start_s`, `step_end_s`, `step_length_m`, `heading_rad`, `excursion_m`, QC per step
/// `n_samples`, `clipped` (with `acc_range_m_s2`), the counts of contact pairs not taken as a
/// step `skipped_pauses`, `skipped_short`, and the per-sample horizontal track `pos_m`.
#[pyfunction]
#[pyo3(signature = (time_s, quat, acc_m_s2, ic_time_s, **kw))]
fn nav_step_heading<'py>(
    py: Python<'py>,
    time_s: &Bound<'py, PyAny>,
    quat: &Bound<'py, PyAny>,
    acc_m_s2: &Bound<'py, PyAny>,
    ic_time_s: &Bound<'py, PyAny>,
    kw: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = typed_params!("step-and-heading", pdr::PdrParams, kw);
    let t = vector("time_s", time_s)?;
    let q = rows::<4>("quat", quat)?;
    let a = rows::<3>("acc_m_s2", acc_m_s2)?;
    let ic = vector("ic_time_s", ic_time_s)?;
    let s = pdr::step_and_heading(&t, &q, &a, &ic, &p).map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("step_start_s", to_array1(py, s.start_s))?;
    d.set_item("step_end_s", to_array1(py, s.end_s))?;
    d.set_item("step_length_m", to_array1(py, s.length_m))?;
    d.set_item("heading_rad", to_array1(py, s.heading_rad))?;
    d.set_item("excursion_m", to_array1(py, s.excursion_m))?;
    d.set_item(
        "n_samples",
        PyArray1::from_vec(
            py,
            s.n_samples.iter().map(|&n| n as i64).collect::<Vec<i64>>(),
        ),
    )?;
    d.set_item("clipped", PyArray1::from_vec(py, s.clipped))?;
    d.set_item("skipped_pauses", s.skipped_pauses)?;
    d.set_item("skipped_short", s.skipped_short)?;
    d.set_item("pos_m", to_array2(py, &s.pos_m))?;
    Ok(d)
}

/// Default step-and-heading parameters as a dict (the core's `PdrParams::default()`).
#[pyfunction]
fn pdr_default_params(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    let text = serde_json::to_string(&pdr::PdrParams::default())
        .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(nav_step_heading, m)?)?;
    m.add_function(wrap_pyfunction!(pdr_default_params, m)?)?;
    Ok(())
}
