//! Turning numpy arrays into row slices and back. Non-contiguous or non-float64 input is
//! copied instead of rejected (a weak spot of other bindings); wrong shapes get a clear error.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::errors::CoreError;

/// Rows of an (N, K) float array, copied into fixed-size rows.
pub fn rows<const K: usize>(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<[f64; K]>> {
    let arr = as_f64_array(obj)?;
    let shape = arr.shape().to_vec();
    if shape.len() != 2 || shape[1] != K {
        return Err(CoreError::new_err(format!(
            "{name} must have shape (N, {K}); got {shape:?}"
        )));
    }
    let arr2 = arr.cast_into::<numpy::PyArray2<f64>>().map_err(|_| {
        CoreError::new_err(format!("{name} must be a 2-D float array"))
    })?;
    let ro = arr2.readonly();
    // as_float64 made it C-contiguous, so one flat copy is enough (no per-element indexing).
    if let Ok(flat) = ro.as_slice() {
        return Ok(flat
            .chunks_exact(K)
            .map(|c| {
                let mut out = [0.0; K];
                out.copy_from_slice(c);
                out
            })
            .collect());
    }
    let view = ro.as_array();
    Ok(view
        .rows()
        .into_iter()
        .map(|r| {
            let mut out = [0.0; K];
            for (o, v) in out.iter_mut().zip(r.iter()) {
                *o = *v;
            }
            out
        })
        .collect())
}

/// A 1-D float array as a Vec.
pub fn vector(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    let arr = as_f64_array(obj)?;
    if arr.ndim() != 1 {
        return Err(CoreError::new_err(format!(
            "{name} must be 1-D; got shape {:?}",
            arr.shape()
        )));
    }
    let arr1 = arr
        .cast_into::<numpy::PyArray1<f64>>()
        .map_err(|_| CoreError::new_err(format!("{name} must be a 1-D float array")))?;
    let ro = arr1.readonly();
    if let Ok(flat) = ro.as_slice() {
        return Ok(flat.to_vec());
    }
    Ok(ro.as_array().iter().copied().collect())
}

fn as_f64_array<'py>(obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, numpy::PyUntypedArray>> {
    let py = obj.py();
    let np = py.import("numpy")?;
    let arr = np
        .call_method1("ascontiguousarray", (obj, "float64"))
        .map_err(|e| CoreError::new_err(format!("not a numeric array: {e}")))?;
    Ok(arr.cast_into::<numpy::PyUntypedArray>()?)
}

/// (N, K) numpy array from rows.
pub fn to_array2<'py, const K: usize>(py: Python<'py>, rows: &[[f64; K]]) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = rows.iter().flat_map(|r| r.iter().copied()).collect();
    let arr = PyArray1::from_vec(py, flat);
    arr.reshape([rows.len(), K]).expect("row count times K equals the flat length")
}

pub fn to_array1<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, v)
}
