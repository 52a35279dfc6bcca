//! Parameters and states cross the boundary as JSON (through Python's `json`, so f64 values
//! survive exactly). One set of helpers for every binding file.

use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::CoreError;

/// Core defaults overridden by keyword arguments; an unknown name is an error listing the known
/// ones; nested groups (e.g. `rest={...}`) override only the keys given.
pub fn params_from_kwargs(
    what: &str,
    defaults: serde_json::Result<serde_json::Value>,
    kw: Option<&Bound<'_, PyDict>>,
) -> PyResult<serde_json::Value> {
    let defaults =
        defaults.map_err(|e| CoreError::new_err(format!("cannot encode parameters: {e}")))?;
    let serde_json::Value::Object(mut map) = defaults else {
        return Err(CoreError::new_err("parameters are not a mapping"));
    };
    if let Some(kw) = kw {
        for (key, value) in kw.iter() {
            let key: String = key.extract()?;
            let Some(slot) = map.get_mut(&key) else {
                let mut known: Vec<&String> = map.keys().collect();
                known.sort();
                return Err(CoreError::new_err(format!(
                    "unknown {what} parameter {key:?}; known: {known:?}"
                )));
            };
            let v = to_json(&value)
                .map_err(|e| CoreError::new_err(format!("parameter {key:?}: {e}")))?;
            merge(slot, v);
        }
    }
    Ok(serde_json::Value::Object(map))
}

fn merge(slot: &mut serde_json::Value, v: serde_json::Value) {
    match (slot, v) {
        (serde_json::Value::Object(a), serde_json::Value::Object(b)) => {
            for (k, x) in b {
                a.insert(k, x);
            }
        }
        (s, v) => *s = v,
    }
}

pub fn bad_param(what: &str, e: serde_json::Error) -> PyErr {
    CoreError::new_err(format!("bad {what} parameter: {e}"))
}

pub fn encode_err(e: serde_json::Error) -> PyErr {
    CoreError::new_err(format!("cannot encode: {e}"))
}

/// A Python value (numbers, lists, dicts, None, numpy arrays) as JSON.
pub fn to_json(value: &Bound<'_, PyAny>) -> PyResult<serde_json::Value> {
    let plain = if value.hasattr("tolist")? {
        value.call_method0("tolist")?
    } else {
        value.clone()
    };
    let text: String = value
        .py()
        .import("json")?
        .call_method1("dumps", (plain,))?
        .extract()?;
    serde_json::from_str(&text).map_err(|e| CoreError::new_err(format!("not a JSON value: {e}")))
}

/// JSON text as a Python object.
pub fn from_json<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

/// A serialised core value as a Python object.
pub fn to_py_obj<'py>(
    py: Python<'py>,
    text: serde_json::Result<String>,
) -> PyResult<Bound<'py, PyAny>> {
    from_json(py, &text.map_err(encode_err)?)
}

/// A Python dict (e.g. from `get_state()`) as JSON text.
pub fn json_text(what: &str, obj: &Bound<'_, PyAny>) -> PyResult<String> {
    obj.py()
        .import("json")?
        .call_method1("dumps", (obj,))
        .map_err(|e| CoreError::new_err(format!("{what} must be a dict from get_state(): {e}")))?
        .extract()
}

/// Every binding's `set_state` argument: a dict from `get_state()` as the core's state type
/// (`$what` names the class in the error); the core's own `set_state` then checks that the state
/// is consistent. Every `get_state` is `to_py_obj(py, serde_json::to_string(&self.inner.state()))`.
macro_rules! state_from {
    ($ty:ty, $what:expr, $state:expr) => {{
        let text = $crate::json::json_text(&format!("{} state", $what), $state)?;
        serde_json::from_str::<$ty>(&text).map_err(|e| {
            $crate::errors::CoreError::new_err(format!(
                "state does not fit {} (pass the dict from get_state()): {e}",
                $what
            ))
        })?
    }};
}
pub(crate) use state_from;

/// Typed core parameters from keyword arguments over the type's serde defaults (unknown keys
/// are an error naming the key).
macro_rules! typed_params {
    ($what:expr, $ty:ty, $kw:expr) => {{
        let v =
            crate::json::params_from_kwargs($what, serde_json::to_value(<$ty>::default()), $kw)?;
        serde_json::from_value::<$ty>(v).map_err(|e| crate::json::bad_param($what, e))?
    }};
}
pub(crate) use typed_params;
