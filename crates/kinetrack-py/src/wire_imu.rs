//! Binding of the framed wire format for modern digital IMUs (length, sequence counter, CRC):
//! `encode_imu`, `decode_imu` and the streaming `ImuDecoder` over kinetrack_core::wire::imu.
//! Frames cross as a dict of numpy arrays, statistics as a dict of ints, state as a plain dict
//! (through JSON, so it can be stored and restored exactly).

use kinetrack_core::wire::imu::{
    self, Frame, ImuDecoder, ImuDecoderState, ImuStats, N_WORDS, TIME_HZ,
};
use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::pybacked::PyBackedBytes;
use pyo3::types::{PyBytes, PyDict};

use crate::errors::{to_py, CoreError};

/// Frames for samples: `time_us` (N,) integers 0..2^32-1, `sensor_id` (N,) 0..255, `data`
/// (N, 7) int16 counts (acc xyz, gyr xyz, temperature); `first_seq` starts the counter.
#[pyfunction]
#[pyo3(signature = (time_us, sensor_id, data, first_seq = 0))]
fn encode_imu<'py>(
    py: Python<'py>,
    time_us: &Bound<'py, PyAny>,
    sensor_id: &Bound<'py, PyAny>,
    data: &Bound<'py, PyAny>,
    first_seq: u16,
) -> PyResult<Bound<'py, PyBytes>> {
    let (t, _) = int_array(time_us, "time_us", 1)?;
    let (s, _) = int_array(sensor_id, "sensor_id", 1)?;
    let (d, dshape) = int_array(data, "data", 2)?;
    if dshape[1] != N_WORDS {
        return Err(CoreError::new_err(format!(
            "data must have shape (N, {N_WORDS}) (acc xyz, gyr xyz, temperature); got {dshape:?}"
        )));
    }
    let t = t
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            u32::try_from(v).map_err(|_| {
                CoreError::new_err(format!(
                    "time_us[{i}] is {v}; the timestamp is a 32-bit count 0..4294967295"
                ))
            })
        })
        .collect::<PyResult<Vec<u32>>>()?;
    let s = s
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            u8::try_from(v).map_err(|_| {
                CoreError::new_err(format!("sensor_id[{i}] is {v}; a sensor id is 0..255"))
            })
        })
        .collect::<PyResult<Vec<u8>>>()?;
    let mut rows = Vec::with_capacity(dshape[0]);
    for (i, r) in d.chunks_exact(N_WORDS).enumerate() {
        let mut row = [0i16; N_WORDS];
        for (k, (&v, o)) in r.iter().zip(row.iter_mut()).enumerate() {
            *o = i16::try_from(v).map_err(|_| {
                CoreError::new_err(format!(
                    "data[{i}, {k}] ({}) is {v}; samples are signed 16-bit counts -32768..32767",
                    imu::DATA_FIELDS[k]
                ))
            })?;
        }
        rows.push(row);
    }
    let bytes = imu::encode(first_seq, &t, &s, &rows).map_err(to_py)?;
    Ok(PyBytes::new(py, &bytes))
}

/// Decode a whole recording: returns `(frames, stats)`.
#[pyfunction]
fn decode_imu<'py>(
    py: Python<'py>,
    data: &Bound<'py, PyAny>,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let bytes = as_bytes(data)?;
    let (frames, stats) = py.detach(|| imu::decode(&bytes));
    Ok((frames_dict(py, &frames)?, stats_dict(py, &stats)?))
}

#[pyclass(module = "kinetrack._core", name = "ImuDecoder")]
struct PyImuDecoder {
    inner: ImuDecoder,
}

#[pymethods]
impl PyImuDecoder {
    #[new]
    fn new() -> Self {
        PyImuDecoder {
            inner: ImuDecoder::new(),
        }
    }

    /// Decode the frames completed by these bytes (any chunk size); returns a frames dict.
    fn feed<'py>(
        &mut self,
        py: Python<'py>,
        data: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let bytes = as_bytes(data)?;
        let mut frames = Vec::new();
        self.inner.feed(&bytes, &mut frames);
        frames_dict(py, &frames)
    }

    /// The stream ended: frames still complete in the pending bytes; the rest is truncated.
    fn finish<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let mut frames = Vec::new();
        self.inner.finish(&mut frames);
        frames_dict(py, &frames)
    }

    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        stats_dict(py, &self.inner.stats())
    }

    /// The running state as a dict of plain numbers and lists (JSON-serialisable).
    fn get_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(self.inner.state())
            .map_err(|e| CoreError::new_err(format!("cannot encode state: {e}")))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    fn set_state(&mut self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        let text: String = state
            .py()
            .import("json")?
            .call_method1("dumps", (state,))?
            .extract()?;
        let st: ImuDecoderState = serde_json::from_str(&text).map_err(|e| {
            CoreError::new_err(format!("state must be a dict from get_state(): {e}"))
        })?;
        self.inner.set_state(st).map_err(to_py)
    }

    fn __repr__(&self) -> String {
        let s = self.inner.stats();
        format!(
            "ImuDecoder(frames={}, crc_errors={}, lost_frames={}, bytes_skipped={}, pending_bytes={})",
            s.frames, s.crc_errors, s.lost_frames, s.bytes_skipped, s.pending_bytes
        )
    }
}

/// bytes / bytearray directly; anything else with the buffer protocol through `bytes(obj)`.
fn as_bytes(obj: &Bound<'_, PyAny>) -> PyResult<PyBackedBytes> {
    if let Ok(b) = obj.extract::<PyBackedBytes>() {
        return Ok(b);
    }
    if obj.is_instance_of::<pyo3::types::PyString>() {
        return Err(CoreError::new_err(
            "data must be bytes, not str (read the file in binary mode)",
        ));
    }
    let converted = obj
        .py()
        .import("builtins")?
        .getattr("bytes")?
        .call1((obj,))
        .map_err(|_| {
            CoreError::new_err(format!(
                "data must be bytes-like (bytes, bytearray, memoryview); got {}",
                obj.get_type()
                    .name()
                    .map(|n| n.to_string())
                    .unwrap_or_default()
            ))
        })?;
    Ok(converted.extract::<PyBackedBytes>()?)
}

/// An integer array of `ndim` dimensions as int64 values with its shape; floats are refused
/// (a count or timestamp is never fractional).
fn int_array(obj: &Bound<'_, PyAny>, name: &str, ndim: usize) -> PyResult<(Vec<i64>, Vec<usize>)> {
    let np = obj.py().import("numpy")?;
    let arr = np.call_method1("asarray", (obj,))?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    if kind != "i" && kind != "u" {
        return Err(CoreError::new_err(format!(
            "{name} must be integers (counts); got dtype {}",
            arr.getattr("dtype")?.str()?
        )));
    }
    let untyped = arr.cast_into::<numpy::PyUntypedArray>()?;
    let shape = untyped.shape().to_vec();
    if shape.len() != ndim {
        return Err(CoreError::new_err(format!(
            "{name} must be {ndim}-D; got shape {shape:?}"
        )));
    }
    if shape[0] == 0 {
        return Ok((Vec::new(), shape));
    }
    // uint64 beyond i64 would wrap in the cast: refuse before casting.
    let max: f64 = np
        .call_method1("max", (&untyped,))?
        .call_method0("__float__")?
        .extract()?;
    if max > i64::MAX as f64 {
        return Err(CoreError::new_err(format!(
            "{name} has a value {max} out of range"
        )));
    }
    let as_i64 = np.call_method1("ascontiguousarray", (&untyped, "int64"))?;
    let flat = as_i64.call_method0("ravel")?.cast_into::<PyArray1<i64>>()?;
    let values = flat.readonly().as_slice()?.to_vec();
    Ok((values, shape))
}

fn frames_dict<'py>(py: Python<'py>, frames: &[Frame]) -> PyResult<Bound<'py, PyDict>> {
    let n = frames.len();
    let (mut seq, mut t, mut tu, mut ts, mut sid, mut off) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    let mut data: Vec<i64> = Vec::with_capacity(n * N_WORDS);
    for f in frames {
        seq.push(f.seq as i64);
        t.push(f.time_us as i64);
        tu.push(f.time_us_unwrapped);
        ts.push(f.time_us_unwrapped as f64 / TIME_HZ);
        sid.push(f.sensor_id as i64);
        off.push(f.byte_offset as i64);
        data.extend(f.data.iter().map(|&v| v as i64));
    }
    let d = PyDict::new(py);
    d.set_item("seq", PyArray1::from_vec(py, seq))?;
    d.set_item("time_us", PyArray1::from_vec(py, t))?;
    d.set_item("time_us_unwrapped", PyArray1::from_vec(py, tu))?;
    d.set_item("time_s", PyArray1::from_vec(py, ts))?;
    d.set_item("sensor_id", PyArray1::from_vec(py, sid))?;
    d.set_item("data", PyArray1::from_vec(py, data).reshape([n, N_WORDS])?)?;
    d.set_item("byte_offset", PyArray1::from_vec(py, off))?;
    Ok(d)
}

fn stats_dict<'py>(py: Python<'py>, s: &ImuStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    if let serde_json::Value::Object(m) = serde_json::to_value(s)
        .map_err(|e| CoreError::new_err(format!("cannot encode stats: {e}")))?
    {
        for (k, v) in m {
            d.set_item(k, v.as_u64().unwrap_or(0))?;
        }
    }
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(encode_imu, m)?)?;
    m.add_function(wrap_pyfunction!(decode_imu, m)?)?;
    m.add_class::<PyImuDecoder>()?;
    m.add("IMU_FRAME_LEN", imu::FRAME_LEN)?;
    m.add("IMU_DATA_FIELDS", imu::DATA_FIELDS.to_vec())?;
    Ok(())
}
