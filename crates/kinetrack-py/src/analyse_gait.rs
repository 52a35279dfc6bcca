//! Binding of the gait, posture, activity-intensity and baseline analyses of kinetrack_core::analyse.

use pyo3::prelude::*;

pub fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
