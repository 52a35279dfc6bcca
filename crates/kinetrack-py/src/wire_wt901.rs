//! Binding of the WitMotion WT901 serial protocol: `decode_wt901` and the streaming
//! `Wt901Decoder` over kinetrack_core::wire::wt901. Samples cross as a dict of numpy arrays
//! (the same keys as the other decoders' frames: time_s, tick, tick_unwrapped, data,
//! byte_offset, plus the angle words), statistics as a dict of ints, state as a plain dict.

use kinetrack_core::wire::wt901::{
    self, Sample, Wt901Decoder, Wt901DecoderState, Wt901Params, N_WORDS,
};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::as_bytes;
use crate::decoders::{counters_dict, wire_decoder_class};
use crate::errors::to_py;

/// Decode a whole recording: returns `(samples, stats)`.
#[pyfunction]
#[pyo3(signature = (data, rate_hz = 100.0))]
fn decode_wt901<'py>(
    py: Python<'py>,
    data: &Bound<'py, PyAny>,
    rate_hz: f64,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let bytes = as_bytes(data)?;
    let params = Wt901Params { rate_hz };
    let (samples, stats) = py.detach(|| wt901::decode(params, &bytes)).map_err(to_py)?;
    Ok((
        samples_dict(py, &samples, rate_hz)?,
        counters_dict(py, serde_json::to_value(stats))?,
    ))
}

wire_decoder_class!(
    "Wt901Decoder",
    PyWt901Decoder,
    Wt901Decoder,
    Wt901DecoderState,
    |py, rows: &[Sample], d: &Wt901Decoder| samples_dict(py, rows, d.params().rate_hz),
    {
        /// `Wt901Decoder(rate_hz=100.0)`: the device's output rate gives the sample times.
        #[new]
        #[pyo3(signature = (rate_hz = 100.0))]
        fn new(rate_hz: f64) -> PyResult<Self> {
            Ok(PyWt901Decoder {
                inner: Wt901Decoder::new(Wt901Params { rate_hz }).map_err(to_py)?,
            })
        }

        fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
            let d = PyDict::new(py);
            d.set_item("rate_hz", self.inner.params().rate_hz)?;
            Ok(d)
        }

        fn __repr__(&self) -> String {
            let s = self.inner.stats();
            format!(
                "Wt901Decoder(rate_hz={}, frames={}, checksum_errors={}, incomplete_samples={}, bytes_skipped={})",
                self.inner.params().rate_hz, s.frames, s.checksum_errors, s.incomplete_samples, s.bytes_skipped
            )
        }
    }
);

fn samples_dict<'py>(
    py: Python<'py>,
    samples: &[Sample],
    rate_hz: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let n = samples.len();
    let index: Vec<i64> = samples.iter().map(|s| s.index).collect();
    let time_s: Vec<f64> = index.iter().map(|&i| i as f64 / rate_hz).collect();
    let offset: Vec<i64> = samples.iter().map(|s| s.byte_offset as i64).collect();
    let data: Vec<i64> = samples
        .iter()
        .flat_map(|s| s.data.iter().map(|&v| i64::from(v)))
        .collect();
    let d = PyDict::new(py);
    d.set_item("tick", PyArray1::from_vec(py, index.clone()))?;
    d.set_item("tick_unwrapped", PyArray1::from_vec(py, index))?;
    d.set_item("time_s", PyArray1::from_vec(py, time_s))?;
    d.set_item("data", PyArray1::from_vec(py, data).reshape([n, N_WORDS])?)?;
    for (k, name) in ["angle_roll", "angle_pitch", "angle_yaw"]
        .iter()
        .enumerate()
    {
        let col: Vec<i64> = samples.iter().map(|s| i64::from(s.angle[k])).collect();
        d.set_item(*name, PyArray1::from_vec(py, col))?;
    }
    d.set_item("byte_offset", PyArray1::from_vec(py, offset))?;
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(decode_wt901, m)?)?;
    m.add_class::<PyWt901Decoder>()?;
    m.add("WT901_PACKET_LEN", wt901::PACKET_LEN)?;
    m.add("WT901_DATA_FIELDS", wt901::DATA_FIELDS.to_vec())?;
    Ok(())
}
