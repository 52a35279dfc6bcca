//! Binding of the orientation filters beyond the thesis filter (Mahony, Madgwick, kinetrack's
//! own causal filter and offline smoother) and the orientation error metrics.

use pyo3::prelude::*;

pub fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
