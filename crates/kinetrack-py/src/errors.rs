use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

create_exception!(
    _core,
    CoreError,
    PyValueError,
    "An input the core cannot use: wrong shape, non-finite values, bad units, time going backwards, a bad state."
);

pub fn to_py(e: kinetrack_core::Error) -> PyErr {
    CoreError::new_err(e.message)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("CoreError", m.py().get_type::<CoreError>())?;
    Ok(())
}
