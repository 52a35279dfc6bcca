//! Quaternion conventions exposed to Python (for converters and tests).

use kinetrack_core::quat as q;
use numpy::PyArray2;
use pyo3::prelude::*;

use crate::arrays::{rows, to_array2};

/// Hamilton [w,x,y,z] (N,4) → scipy scalar-last [x,y,z,w].
#[pyfunction]
fn quat_to_scalar_last<'py>(
    py: Python<'py>,
    quat: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let r = rows::<4>("quat", quat)?;
    let out: Vec<[f64; 4]> = r.iter().map(q::to_scalar_last).collect();
    Ok(to_array2(py, &out))
}

/// scipy scalar-last [x,y,z,w] (N,4) → Hamilton [w,x,y,z].
#[pyfunction]
fn quat_from_scalar_last<'py>(
    py: Python<'py>,
    quat: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let r = rows::<4>("quat", quat)?;
    let out: Vec<[f64; 4]> = r.iter().map(q::from_scalar_last).collect();
    Ok(to_array2(py, &out))
}

/// Sensor-to-ENU (N,4) → sensor-to-NED.
#[pyfunction]
fn quat_enu_to_ned<'py>(
    py: Python<'py>,
    quat: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let r = rows::<4>("quat", quat)?;
    let out: Vec<[f64; 4]> = r.iter().map(q::enu_to_ned).collect();
    Ok(to_array2(py, &out))
}

/// Sensor-to-NED (N,4) → sensor-to-ENU.
#[pyfunction]
fn quat_ned_to_enu<'py>(
    py: Python<'py>,
    quat: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let r = rows::<4>("quat", quat)?;
    let out: Vec<[f64; 4]> = r.iter().map(q::ned_to_enu).collect();
    Ok(to_array2(py, &out))
}

/// Rotate sensor-frame vectors (N,3) to earth by quaternions (N,4).
#[pyfunction]
fn quat_rotate<'py>(
    py: Python<'py>,
    quat: &Bound<'py, PyAny>,
    vec: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let qs = rows::<4>("quat", quat)?;
    let vs = rows::<3>("vec", vec)?;
    kinetrack_core::error::check::same_len("quat", qs.len(), "vec", vs.len())
        .map_err(crate::errors::to_py)?;
    let out: Vec<[f64; 3]> = qs.iter().zip(&vs).map(|(a, b)| q::rotate(a, b)).collect();
    Ok(to_array2(py, &out))
}

/// Orientation (heading zero) from accelerometer rows measured at rest.
#[pyfunction]
fn quat_from_gravity<'py>(
    py: Python<'py>,
    acc: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let r = rows::<3>("acc", acc)?;
    let out = q::from_gravity_checked(&r).map_err(crate::errors::to_py)?;
    Ok(to_array2(py, &out))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(quat_to_scalar_last, m)?)?;
    m.add_function(wrap_pyfunction!(quat_from_scalar_last, m)?)?;
    m.add_function(wrap_pyfunction!(quat_enu_to_ned, m)?)?;
    m.add_function(wrap_pyfunction!(quat_ned_to_enu, m)?)?;
    m.add_function(wrap_pyfunction!(quat_rotate, m)?)?;
    m.add_function(wrap_pyfunction!(quat_from_gravity, m)?)?;
    Ok(())
}
