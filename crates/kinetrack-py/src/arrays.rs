//! Turning numpy arrays into row slices and back. Non-contiguous or non-float64 input is
//! copied instead of rejected (a weak spot of other bindings); wrong shapes get a clear error.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::pybacked::PyBackedBytes;

use crate::errors::CoreError;

/// A contiguous (N, K) float64 numpy array borrowed read-only (copied only when the input is
/// not already contiguous float64). Borrowing instead of copying matters: at a million
/// samples, copies and fresh pages were most of a batch call's time.
pub struct RowsView<'py, const K: usize> {
    arr: numpy::PyReadonlyArray2<'py, f64>,
}

impl<'py, const K: usize> RowsView<'py, K> {
    pub fn new(name: &str, obj: &Bound<'py, PyAny>) -> PyResult<Self> {
        let arr = as_f64_array(obj).map_err(|e| CoreError::new_err(format!("{name}: {e}")))?;
        let shape = arr.shape().to_vec();
        if shape.len() != 2 || shape[1] != K {
            return Err(CoreError::new_err(format!(
                "{name} must have shape (N, {K}); got {shape:?}"
            )));
        }
        let arr = arr
            .cast_into::<numpy::PyArray2<f64>>()
            .map_err(|_| CoreError::new_err(format!("{name} must be a 2-D float array")))?
            .readonly();
        arr.as_slice()
            .map_err(|e| CoreError::new_err(format!("{name}: {e}")))?;
        Ok(RowsView { arr })
    }

    pub fn rows(&self) -> &[[f64; K]] {
        let flat = self.arr.as_slice().expect("checked contiguous in new");
        // SAFETY: [f64; K] has the size of K f64 and the alignment of f64, and the buffer
        // holds a whole number of rows (shape checked), so the cast reinterprets it exactly.
        unsafe { std::slice::from_raw_parts(flat.as_ptr() as *const [f64; K], flat.len() / K) }
    }
}

/// Rows of an (N, K) float array, copied into fixed-size rows (for callers that keep them).
pub fn rows<const K: usize>(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<[f64; K]>> {
    Ok(RowsView::<K>::new(name, obj)?.rows().to_vec())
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
pub fn to_array2<'py, const K: usize>(
    py: Python<'py>,
    rows: &[[f64; K]],
) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = rows.iter().flat_map(|r| r.iter().copied()).collect();
    let arr = PyArray1::from_vec(py, flat);
    arr.reshape([rows.len(), K])
        .expect("row count times K equals the flat length")
}

/// (N, K) numpy array that takes over the rows' buffer (no copy).
pub fn into_array2<'py, const K: usize>(
    py: Python<'py>,
    rows: Vec<[f64; K]>,
) -> Bound<'py, PyArray2<f64>> {
    let n = rows.len();
    let mut rows = std::mem::ManuallyDrop::new(rows);
    // SAFETY: a Vec<[f64; K]> allocation is a Vec<f64> allocation of K times the length and
    // capacity with the same alignment, so ownership can move over unchanged.
    let flat =
        unsafe { Vec::from_raw_parts(rows.as_mut_ptr() as *mut f64, n * K, rows.capacity() * K) };
    PyArray1::from_vec(py, flat)
        .reshape([n, K])
        .expect("row count times K equals the flat length")
}

pub fn to_array1<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, v)
}

/// bytes / bytearray directly; anything else with the buffer protocol through `memoryview`
/// (not `bytes(obj)`, which turns an int n into n zero bytes).
pub fn as_bytes(obj: &Bound<'_, PyAny>) -> PyResult<PyBackedBytes> {
    if let Ok(b) = obj.extract::<PyBackedBytes>() {
        return Ok(b);
    }
    if obj.is_instance_of::<pyo3::types::PyString>() {
        return Err(CoreError::new_err(
            "data must be bytes, not str (read the file in binary mode)",
        ));
    }
    let converted = obj
        .py()
        .import("builtins")?
        .getattr("memoryview")?
        .call1((obj,))
        .and_then(|view| view.call_method0("tobytes"))
        .map_err(|_| {
            CoreError::new_err(format!(
                "data must be bytes-like (bytes, bytearray, memoryview); got {}",
                obj.get_type()
                    .name()
                    .map(|n| n.to_string())
                    .unwrap_or_default()
            ))
        })?;
    Ok(converted.extract::<PyBackedBytes>()?)
}

/// An integer array of `ndim` dimensions as int64 values with its shape; floats are refused
/// (a tick, count or timestamp is never fractional;
/// silently truncating one would hide a bug).
pub fn int_array(
    obj: &Bound<'_, PyAny>,
    name: &str,
    ndim: usize,
) -> PyResult<(Vec<i64>, Vec<usize>)> {
    let np = obj.py().import("numpy")?;
    let arr = np.call_method1("asarray", (obj,))?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    if kind != "i" && kind != "u" {
        return Err(CoreError::new_err(format!(
            "{name} must be integers (counts); got dtype {}",
            arr.getattr("dtype")?.str()?
        )));
    }
    let untyped = arr.cast_into::<numpy::PyUntypedArray>()?;
    let shape = untyped.shape().to_vec();
    if shape.len() != ndim {
        return Err(CoreError::new_err(format!(
            "{name} must be {ndim}-D; got shape {shape:?}"
        )));
    }
    if shape[0] == 0 {
        return Ok((Vec::new(), shape));
    }
    // uint64 beyond i64 would wrap in the cast: refuse before casting.
    let max: f64 = np
        .call_method1("max", (&untyped,))?
        .call_method0("__float__")?
        .extract()?;
    if max > i64::MAX as f64 {
        return Err(CoreError::new_err(format!(
            "{name} has a value {max} out of range"
        )));
    }
    let as_i64 = np.call_method1("ascontiguousarray", (&untyped, "int64"))?;
    let flat = as_i64.call_method0("ravel")?.cast_into::<PyArray1<i64>>()?;
    let values = flat.readonly().as_slice()?.to_vec();
    Ok((values, shape))
}

/// A 3-vector from any numeric sequence.
pub fn vec3(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<[f64; 3]> {
    let v = vector(name, obj)?;
    <[f64; 3]>::try_from(v.as_slice())
        .map_err(|_| CoreError::new_err(format!("{name} must have 3 values; got {}", v.len())))
}
