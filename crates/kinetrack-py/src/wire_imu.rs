//! Binding of the framed wire format for modern digital IMUs (length, sequence counter, CRC):
//! `encode_imu`, `decode_imu` and the streaming `ImuDecoder` over kinetrack_core::wire::imu.
//! Frames cross as a dict of numpy arrays, statistics as a dict of ints, state as a plain dict
//! (through JSON, so it can be stored and restored exactly).

use kinetrack_core::wire::imu::{self, Frame, ImuDecoder, ImuDecoderState, N_WORDS, TIME_HZ};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use crate::arrays::{as_bytes, int_array};
use crate::decoders::{counters_dict, wire_decoder_class};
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
    Ok((
        frames_dict(py, &frames)?,
        counters_dict(py, serde_json::to_value(stats))?,
    ))
}

wire_decoder_class!(
    "ImuDecoder",
    PyImuDecoder,
    ImuDecoder,
    ImuDecoderState,
    |py, rows: &[Frame], _: &ImuDecoder| frames_dict(py, rows),
    {
        #[new]
        fn new() -> Self {
            PyImuDecoder {
                inner: ImuDecoder::new(),
            }
        }

        fn __repr__(&self) -> String {
            let s = self.inner.stats();
            format!(
                "ImuDecoder(frames={}, crc_errors={}, lost_frames={}, bytes_skipped={}, pending_bytes={})",
                s.frames, s.crc_errors, s.lost_frames, s.bytes_skipped, s.pending_bytes
            )
        }
    }
);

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

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(encode_imu, m)?)?;
    m.add_function(wrap_pyfunction!(decode_imu, m)?)?;
    m.add_class::<PyImuDecoder>()?;
    m.add("IMU_FRAME_LEN", imu::FRAME_LEN)?;
    m.add("IMU_DATA_FIELDS", imu::DATA_FIELDS.to_vec())?;
    Ok(())
}
