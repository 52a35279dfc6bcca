//! Reading a device profile's JSON by hand: each helper names the field it failed on
//! (`acc.misalignment[1]`), and `merge` writes members back keeping the rest of the document.

use serde_json::{Map, Value};

use super::linalg::{inv3, Mat3};
use crate::error::{Error, Result};

pub(super) fn malformed(path: &str, what: impl std::fmt::Display) -> Error {
    Error::format(format!("device profile field '{path}' {what}"))
}

pub(super) fn field<'a>(obj: &'a Map<String, Value>, parent: &str, key: &str) -> Result<&'a Value> {
    let path = join(parent, key);
    obj.get(key).ok_or_else(|| malformed(&path, "is missing"))
}

pub(super) fn join(parent: &str, key: &str) -> String {
    if parent.is_empty() {
        key.to_string()
    } else {
        format!("{parent}.{key}")
    }
}

pub(super) fn object<'a>(v: &'a Value, path: &str) -> Result<&'a Map<String, Value>> {
    v.as_object()
        .ok_or_else(|| malformed(path, format!("must be an object; got {v}")))
}

pub(super) fn number(v: &Value, path: &str) -> Result<f64> {
    let x = v
        .as_f64()
        .ok_or_else(|| malformed(path, format!("must be a number; got {v}")))?;
    if !x.is_finite() {
        return Err(malformed(path, "is not finite"));
    }
    Ok(x)
}

pub(super) fn num_field(obj: &Map<String, Value>, parent: &str, key: &str) -> Result<f64> {
    number(field(obj, parent, key)?, &join(parent, key))
}

pub(super) fn vec3(v: &Value, path: &str) -> Result<[f64; 3]> {
    let arr = v
        .as_array()
        .ok_or_else(|| malformed(path, format!("must be a list of 3 numbers; got {v}")))?;
    if arr.len() != 3 {
        return Err(malformed(
            path,
            format!("must have 3 entries (x, y, z); got {}", arr.len()),
        ));
    }
    let mut out = [0.0; 3];
    for (i, x) in arr.iter().enumerate() {
        out[i] = number(x, &format!("{path}[{i}]"))?;
    }
    Ok(out)
}

pub(super) fn vec3_field(
    obj: &Map<String, Value>,
    parent: &str,
    key: &str,
    default: Option<[f64; 3]>,
) -> Result<[f64; 3]> {
    match (obj.get(key), default) {
        (None, Some(d)) => Ok(d),
        _ => vec3(field(obj, parent, key)?, &join(parent, key)),
    }
}

pub(super) fn mat3(v: &Value, path: &str) -> Result<Mat3> {
    let rows = v
        .as_array()
        .ok_or_else(|| malformed(path, format!("must be a 3×3 list of lists; got {v}")))?;
    if rows.len() != 3 {
        return Err(malformed(
            path,
            format!("must be 3×3; got {} rows", rows.len()),
        ));
    }
    let mut out = [[0.0; 3]; 3];
    for (i, r) in rows.iter().enumerate() {
        let rp = format!("{path}[{i}]");
        let cols = r
            .as_array()
            .ok_or_else(|| malformed(&rp, format!("must be a row of 3 numbers; got {r}")))?;
        if cols.len() != 3 {
            return Err(malformed(
                path,
                format!("must be 3×3; row {i} has {} entries", cols.len()),
            ));
        }
        for (j, x) in cols.iter().enumerate() {
            out[i][j] = number(x, &format!("{path}[{i}][{j}]"))?;
        }
    }
    if inv3(&out).is_none() {
        return Err(Error::value(format!(
            "device profile field '{path}' is singular: {out:?}"
        )));
    }
    Ok(out)
}

pub(super) fn indices(v: &Value, path: &str, n_fields: usize, wire: &str) -> Result<Vec<usize>> {
    let last = n_fields - 1;
    let arr = v.as_array().ok_or_else(|| {
        malformed(
            path,
            format!("must be a list of data-field indices; got {v}"),
        )
    })?;
    arr.iter()
        .enumerate()
        .map(|(i, x)| {
            let k = x.as_u64().ok_or_else(|| {
                malformed(
                    &format!("{path}[{i}]"),
                    format!("must be an index 0..{last}; got {x}"),
                )
            })?;
            if k as usize >= n_fields {
                return Err(malformed(
                    &format!("{path}[{i}]"),
                    format!("is {k}; {wire} data-field indices are 0..{last}"),
                ));
            }
            Ok(k as usize)
        })
        .collect()
}

pub(super) fn three(v: Vec<usize>, path: &str) -> Result<[usize; 3]> {
    <[usize; 3]>::try_from(v.as_slice()).map_err(|_| {
        malformed(
            path,
            format!("must list 3 indices (x, y, z); got {}", v.len()),
        )
    })
}

pub(super) fn nonzero(x: f64, path: &str) -> Result<f64> {
    if x == 0.0 {
        return Err(Error::value(format!(
            "device profile field '{path}' is zero; it divides or scales every sample"
        )));
    }
    Ok(x)
}

pub(super) fn positive(x: f64, path: &str) -> Result<f64> {
    if !(x > 0.0) {
        return Err(Error::value(format!(
            "device profile field '{path}' must be positive; got {x}"
        )));
    }
    Ok(x)
}

pub(super) fn mat_value(m: &Mat3) -> Value {
    Value::from(
        m.iter()
            .map(|r| Value::from(r.to_vec()))
            .collect::<Vec<_>>(),
    )
}

/// Write `entries` into the object at `key` of `doc`, keeping its other members.
pub(super) fn merge(doc: &mut Map<String, Value>, key: &str, entries: Vec<(&str, Value)>) {
    let slot = doc
        .entry(key.to_string())
        .or_insert_with(|| Value::Object(Map::new()));
    if !slot.is_object() {
        *slot = Value::Object(Map::new());
    }
    let obj = slot.as_object_mut().expect("made an object above");
    for (k, v) in entries {
        obj.insert(k.to_string(), v);
    }
}
