//! Binding of the gait, posture, activity-intensity and baseline analyses of kinetrack_core::analyse.
//! Parameters are keyword arguments over the core's serde defaults; unknown names are an error.

use kinetrack_core::analyse::gait_ic::{self, IcParams};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{rows, vector};
use crate::errors::{to_py, CoreError};

/// Core defaults overridden by keyword arguments (through JSON, f64 exact).
fn params_from_kwargs(
    what: &str,
    defaults: serde_json::Result<serde_json::Value>,
    kw: Option<&Bound<'_, PyDict>>,
) -> PyResult<serde_json::Value> {
    let defaults = defaults.map_err(|e| CoreError::new_err(format!("cannot encode parameters: {e}")))?;
    let serde_json::Value::Object(mut map) = defaults else {
        return Err(CoreError::new_err("parameters are not a mapping"));
    };
    if let Some(kw) = kw {
        for (key, value) in kw.iter() {
            let key: String = key.extract()?;
            let Some(slot) = map.get_mut(&key) else {
                let mut known: Vec<&String> = map.keys().collect();
                known.sort();
                return Err(CoreError::new_err(format!("unknown {what} parameter {key:?}; known: {known:?}")));
            };
            let plain = if value.hasattr("tolist")? { value.call_method0("tolist")? } else { value.clone() };
            let text: String = value.py().import("json")?.call_method1("dumps", (plain,))?.extract()?;
            *slot = serde_json::from_str(&text)
                .map_err(|e| CoreError::new_err(format!("parameter {key:?}: not a JSON value: {e}")))?;
        }
    }
    Ok(serde_json::Value::Object(map))
}

fn bad_param(what: &str, e: serde_json::Error) -> PyErr {
    CoreError::new_err(format!("bad {what} parameter: {e}"))
}

/// Initial contacts (sample indices, int64, increasing) of a trunk / lower-back sensor.
#[pyfunction]
#[pyo3(signature = (time_s, acc, gyr, quat, **params))]
fn detect_initial_contacts<'py>(
    py: Python<'py>,
    time_s: &Bound<'py, PyAny>,
    acc: &Bound<'py, PyAny>,
    gyr: &Bound<'py, PyAny>,
    quat: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let v = params_from_kwargs("initial-contact", serde_json::to_value(IcParams::default()), params)?;
    let p: IcParams = serde_json::from_value(v).map_err(|e| bad_param("initial-contact", e))?;
    let t = vector("time_s", time_s)?;
    let a = rows::<3>("acc", acc)?;
    let g = rows::<3>("gyr", gyr)?;
    let q = rows::<4>("quat", quat)?;
    let ics = py
        .detach(|| gait_ic::detect_initial_contacts(&t, &a, &g, &q, &p))
        .map_err(to_py)?;
    Ok(PyArray1::from_vec(py, ics.into_iter().map(|i| i as i64).collect()))
}

/// Default initial-contact parameters as a dict.
#[pyfunction]
fn ic_default_params(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    let text = serde_json::to_string(&IcParams::default()).map_err(|e| CoreError::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(detect_initial_contacts, m)?)?;
    m.add_function(wrap_pyfunction!(ic_default_params, m)?)?;
    Ok(())
}
