//! Binding of the framed wire format for modern digital IMUs (length, sequence counter, CRC).

use pyo3::prelude::*;

pub fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
