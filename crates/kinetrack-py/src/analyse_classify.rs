//! Binding of the learned classifiers of kinetrack_core::analyse (falls, activities).

use pyo3::prelude::*;

pub fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
