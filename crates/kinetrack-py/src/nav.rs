//! Binding of kinetrack_core::nav (strapdown + ZUPT, smoothing, step-and-heading).

use pyo3::prelude::*;

pub fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
