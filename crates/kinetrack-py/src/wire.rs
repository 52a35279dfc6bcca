//! Binding of kinetrack_core::wire::thesis: `encode_thesis`, `decode_thesis` and the streaming
//! `ThesisDecoder`. Frames cross as a dict of numpy arrays, statistics as a dict of ints, state
//! as a plain dict (through JSON, so it can be stored and restored exactly).

use kinetrack_core::wire::thesis::{
    self as thesis, DecoderParams, DecoderState, Frame, N_DATA, TICK_HZ,
};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use crate::arrays::{as_bytes, int_array};
use crate::decoders::{counters_dict, wire_decoder_class};
use crate::errors::{to_py, CoreError};
use crate::json::{encode_err, from_json};

/// Packets for samples: `ticks` (N,) integers 0..65535, `data` (N, 9) integers 0..8191.
#[pyfunction]
fn encode_thesis<'py>(
    py: Python<'py>,
    ticks: &Bound<'py, PyAny>,
    data: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyBytes>> {
    let t = int_array(ticks, "ticks", 1)?;
    let d = int_array(data, "data", 2)?;
    let (tv, tshape) = t;
    let (dv, dshape) = d;
    if dshape[1] != N_DATA {
        return Err(CoreError::new_err(format!(
            "data must have shape (N, {N_DATA}) (the packet's nine fields); got {dshape:?}"
        )));
    }
    kinetrack_core::error::check::same_len("ticks", tshape[0], "data", dshape[0]).map_err(to_py)?;
    let ticks_u16 = tv
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            u16::try_from(v).map_err(|_| {
                CoreError::new_err(format!(
                    "ticks[{i}] is {v}; a tick is a 16-bit count 0..65535"
                ))
            })
        })
        .collect::<PyResult<Vec<u16>>>()?;
    let mut rows = Vec::with_capacity(dshape[0]);
    for (i, r) in dv.chunks_exact(N_DATA).enumerate() {
        let mut row = [0u16; N_DATA];
        for (k, (&v, o)) in r.iter().zip(row.iter_mut()).enumerate() {
            // Negative or huge values fail here; 8192..65535 fail in the core with the field name.
            *o = u16::try_from(v).map_err(|_| {
                CoreError::new_err(format!(
                    "data[{i}, {k}] is {v}; data fields are 13-bit counts 0..8191"
                ))
            })?;
        }
        rows.push(row);
    }
    let bytes = thesis::encode(&ticks_u16, &rows).map_err(to_py)?;
    Ok(PyBytes::new(py, &bytes))
}

/// Decode a whole recording: returns `(frames, stats)`.
#[pyfunction]
#[pyo3(signature = (data, **params))]
fn decode_thesis<'py>(
    py: Python<'py>,
    data: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let params = parse_params(params)?;
    let bytes = as_bytes(data)?;
    let mut dec = thesis::ThesisDecoder::new(params).map_err(to_py)?;
    // The same streaming decoder, fed in cache-sized pieces straight into the output columns
    // (a Vec<Frame> of the whole file first would double the memory traffic).
    let cols = py.detach(|| {
        let mut cols = Columns::with_capacity(bytes.len() / thesis::FRAME_LEN + 1);
        let mut buf = Vec::with_capacity(BATCH_PIECE_BYTES / thesis::FRAME_LEN + 2);
        for piece in bytes.chunks(BATCH_PIECE_BYTES) {
            dec.feed(piece, &mut buf);
            cols.extend(&buf);
            buf.clear();
        }
        dec.finish(&mut buf);
        cols.extend(&buf);
        cols
    });
    Ok((
        cols.into_dict(py)?,
        counters_dict(py, serde_json::to_value(dec.stats()))?,
    ))
}

const BATCH_PIECE_BYTES: usize = 64 * 1024;

wire_decoder_class!(
    "ThesisDecoder",
    PyThesisDecoder,
    thesis::ThesisDecoder,
    DecoderState,
    |py, rows: &[Frame], _: &thesis::ThesisDecoder| frames_dict(py, rows),
    {
        /// `ThesisDecoder(**params)`: gap detector settings (`gap_factor`, `gap_warmup_intervals`).
        #[new]
        #[pyo3(signature = (**params))]
        fn new(params: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
            let params = parse_params(params)?;
            Ok(PyThesisDecoder {
                inner: thesis::ThesisDecoder::new(params).map_err(to_py)?,
            })
        }

        fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
            from_json(
                py,
                &serde_json::to_string(self.inner.params()).map_err(encode_err)?,
            )
        }

        fn __repr__(&self) -> String {
            let s = self.inner.stats();
            format!(
                "ThesisDecoder(frames={}, framing_errors={}, pending_bytes={})",
                s.frames, s.framing_errors, s.pending_bytes
            )
        }
    }
);

fn parse_params(params: Option<&Bound<'_, PyDict>>) -> PyResult<DecoderParams> {
    let Some(kw) = params else {
        return Ok(DecoderParams::default());
    };
    let mut map = match serde_json::to_value(DecoderParams::default()).map_err(encode_err)? {
        serde_json::Value::Object(m) => m,
        _ => return Err(CoreError::new_err("parameters are not a mapping")),
    };
    for (key, value) in kw.iter() {
        let key: String = key.extract()?;
        if !map.contains_key(&key) {
            let known: Vec<&String> = map.keys().collect();
            return Err(CoreError::new_err(format!(
                "unknown ThesisDecoder parameter {key:?}; known: {known:?}"
            )));
        }
        let text: String = kw
            .py()
            .import("json")?
            .call_method1("dumps", (value,))?
            .extract()?;
        let v: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| CoreError::new_err(format!("parameter {key:?}: {e}")))?;
        map.insert(key, v);
    }
    serde_json::from_value(serde_json::Value::Object(map))
        .map_err(|e| CoreError::new_err(format!("bad ThesisDecoder parameter: {e}")))
}

/// Frames as columns, ready to become numpy arrays without another copy.
struct Columns {
    tick: Vec<i64>,
    unwrapped: Vec<i64>,
    time_s: Vec<f64>,
    data: Vec<u16>,
    offset: Vec<i64>,
}

impl Columns {
    fn with_capacity(n: usize) -> Self {
        Columns {
            tick: Vec::with_capacity(n),
            unwrapped: Vec::with_capacity(n),
            time_s: Vec::with_capacity(n),
            data: Vec::with_capacity(n * N_DATA),
            offset: Vec::with_capacity(n),
        }
    }

    fn extend(&mut self, frames: &[Frame]) {
        for f in frames {
            self.tick.push(f.tick as i64);
            self.unwrapped.push(f.tick_unwrapped);
            self.time_s.push(f.tick_unwrapped as f64 / TICK_HZ);
            self.data.extend_from_slice(&f.data);
            self.offset.push(f.byte_offset as i64);
        }
    }

    fn into_dict(self, py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        let n = self.tick.len();
        let d = PyDict::new(py);
        d.set_item("tick", PyArray1::from_vec(py, self.tick))?;
        d.set_item("tick_unwrapped", PyArray1::from_vec(py, self.unwrapped))?;
        d.set_item("time_s", PyArray1::from_vec(py, self.time_s))?;
        d.set_item(
            "data",
            PyArray1::from_vec(py, self.data).reshape([n, N_DATA])?,
        )?;
        d.set_item("byte_offset", PyArray1::from_vec(py, self.offset))?;
        Ok(d)
    }
}

fn frames_dict<'py>(py: Python<'py>, frames: &[Frame]) -> PyResult<Bound<'py, PyDict>> {
    let mut cols = Columns::with_capacity(frames.len());
    cols.extend(frames);
    cols.into_dict(py)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("THESIS_FRAME_LEN", thesis::FRAME_LEN)?;
    m.add("THESIS_SYNC", thesis::SYNC)?;
    m.add("THESIS_DATA_MAX", thesis::DATA_MAX)?;
    m.add("THESIS_TICK_HZ", TICK_HZ)?;
    m.add(
        "THESIS_DATA_FIELDS",
        pyo3::types::PyTuple::new(m.py(), thesis::DATA_FIELDS)?,
    )?;
    m.add_function(wrap_pyfunction!(encode_thesis, m)?)?;
    m.add_function(wrap_pyfunction!(decode_thesis, m)?)?;
    m.add_class::<PyThesisDecoder>()?;
    Ok(())
}
