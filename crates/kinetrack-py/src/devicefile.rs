//! Binding of kinetrack_core::devicefile: the research-device file decoders (Axivity CWA,
//! ActiGraph GT3X log.bin / activity.bin, GENEActiv pages, Matrix packets) as streaming
//! classes fed bytes in any chunking. Each `feed`/`finish` returns a dict: `time_ns` (N,)
//! int64 device clock, `acc_g` (N, 3), `gyr_dps` (N, 3) or None, `temperature_c`, `light`,
//! `filled` (N,) or None, and `issues` (list of dicts naming the damaged unit).

use kinetrack_core::devicefile::{cwa, geneactiv, gt3x, matrix, Decoded};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::arrays::{as_bytes, into_array2};
use crate::errors::to_py;

fn decoded_dict<'py>(py: Python<'py>, d: Decoded) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let s = d.samples;
    out.set_item("time_ns", PyArray1::from_vec(py, s.time_ns))?;
    out.set_item("acc_g", into_array2(py, s.acc_g))?;
    if s.gyr_dps.is_empty() {
        out.set_item("gyr_dps", py.None())?;
    } else {
        out.set_item("gyr_dps", into_array2(py, s.gyr_dps))?;
    }
    let opt = |v: Vec<f64>| -> PyResult<Py<PyAny>> {
        Ok(if v.is_empty() {
            py.None()
        } else {
            PyArray1::from_vec(py, v).into_any().unbind()
        })
    };
    out.set_item("temperature_c", opt(s.temperature_c)?)?;
    out.set_item("light", opt(s.light)?)?;
    if s.filled.is_empty() {
        out.set_item("filled", py.None())?;
    } else {
        out.set_item("filled", PyArray1::from_vec(py, s.filled))?;
    }
    let issues = PyList::empty(py);
    for i in d.issues {
        let e = PyDict::new(py);
        e.set_item("unit", i.unit)?;
        e.set_item("index", i.index)?;
        e.set_item("byte_offset", i.byte_offset)?;
        e.set_item("message", i.message)?;
        issues.append(e)?;
    }
    out.set_item("issues", issues)?;
    Ok(out)
}

/// The CWA file header (first 1024 bytes) as a dict.
#[pyfunction]
fn cwa_header<'py>(py: Python<'py>, data: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    let bytes = as_bytes(data)?;
    let h = cwa::parse_header(&bytes).map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("hardware_type", h.hardware_type)?;
    d.set_item("device_id", h.device_id)?;
    d.set_item("session_id", h.session_id)?;
    d.set_item("rate_hz", h.rate_hz)?;
    d.set_item("range_g", h.range_g)?;
    d.set_item("gyro_range_dps", h.gyro_range_dps)?;
    d.set_item("firmware_revision", h.firmware_revision)?;
    d.set_item("time_zone_min", h.time_zone_min)?;
    d.set_item("annotation", h.annotation)?;
    Ok(d)
}

/// The Matrix file header (first 524 bytes) as a dict.
#[pyfunction]
fn matrix_header<'py>(py: Python<'py>, data: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    let bytes = as_bytes(data)?;
    let h = matrix::parse_header(&bytes).map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("declared_packets", h.declared_packets)?;
    d.set_item("acc_range_g", h.acc_range_g)?;
    d.set_item("gyro_range_dps", h.gyro_range_dps)?;
    Ok(d)
}

macro_rules! streaming_decoder {
    ($py_name:literal, $rust:ident, $inner:ty, $($count:ident)?, { $($ctor:tt)* }) => {
        #[pyclass(module = "kinetrack._core", name = $py_name)]
        struct $rust {
            inner: $inner,
        }

        #[pymethods]
        impl $rust {
            $($ctor)*

            /// Decode the next bytes (any chunking); returns the samples completed.
            fn feed<'py>(
                &mut self,
                py: Python<'py>,
                data: &Bound<'py, PyAny>,
            ) -> PyResult<Bound<'py, PyDict>> {
                let bytes = as_bytes(data)?;
                let inner = &mut self.inner;
                let d = py.detach(|| inner.feed(&bytes));
                decoded_dict(py, d)
            }

            /// End of the stream: flush what is left, report a cut-off last unit.
            fn finish<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
                let d = self.inner.finish();
                decoded_dict(py, d)
            }

            $(
                /// Units (blocks, records, pages, packets) seen so far.
                #[getter]
                fn units(&self) -> u64 {
                    self.inner.$count()
                }
            )?
        }
    };
}

streaming_decoder!("CwaDecoder", PyCwaDecoder, cwa::CwaDecoder, blocks, {
    #[new]
    #[pyo3(signature = (gyro_range_dps = None))]
    fn new(gyro_range_dps: Option<f64>) -> Self {
        Self {
            inner: cwa::CwaDecoder::new(gyro_range_dps),
        }
    }
});
streaming_decoder!(
    "Gt3xLogDecoder",
    PyGt3xLogDecoder,
    gt3x::LogDecoder,
    records,
    {
        #[new]
        fn new(rate_hz: u32, scale_counts_per_g: f64) -> PyResult<Self> {
            if rate_hz == 0 || !(scale_counts_per_g > 0.0 && scale_counts_per_g.is_finite()) {
                return Err(crate::errors::CoreError::new_err(format!(
                "log.bin needs a positive integer rate and scale; got {rate_hz} Hz, {scale_counts_per_g} counts/g"
            )));
            }
            Ok(Self {
                inner: gt3x::LogDecoder::new(rate_hz, scale_counts_per_g),
            })
        }
    }
);
streaming_decoder!(
    "GeneactivPageDecoder",
    PyGeneactivPageDecoder,
    geneactiv::PageDecoder,
    pages,
    {
        #[new]
        #[pyo3(signature = (gain, offset, volts, lux, base_offset = 0))]
        fn new(
            gain: [f64; 3],
            offset: [f64; 3],
            volts: f64,
            lux: f64,
            base_offset: u64,
        ) -> PyResult<Self> {
            if gain.iter().any(|g| !(g.is_finite() && *g != 0.0)) {
                return Err(crate::errors::CoreError::new_err(format!(
                    "GENEActiv calibration gains must be finite and non-zero; got {gain:?}"
                )));
            }
            Ok(Self {
                inner: geneactiv::PageDecoder::new(
                    geneactiv::Calibration {
                        gain,
                        offset,
                        volts,
                        lux,
                    },
                    base_offset,
                ),
            })
        }
    }
);
streaming_decoder!(
    "MatrixPacketDecoder",
    PyMatrixPacketDecoder,
    matrix::PacketDecoder,
    packets,
    {
        #[new]
        fn new(header: &Bound<'_, PyAny>) -> PyResult<Self> {
            let bytes = as_bytes(header)?;
            let h = matrix::parse_header(&bytes).map_err(to_py)?;
            Ok(Self {
                inner: matrix::PacketDecoder::new(h),
            })
        }
    }
);

streaming_decoder!(
    "Gt3xActivityBinDecoder",
    PyGt3xActivityBinDecoder,
    gt3x::ActivityBinDecoder,
    ,
    {
        #[new]
        fn new(start_ns: i64, rate_hz: f64, scale_counts_per_g: f64) -> PyResult<Self> {
            if !(rate_hz > 0.0 && rate_hz.is_finite() && scale_counts_per_g > 0.0) {
                return Err(crate::errors::CoreError::new_err(format!(
                    "activity.bin needs a positive rate and scale; got {rate_hz} Hz, {scale_counts_per_g} counts/g"
                )));
            }
            Ok(Self {
                inner: gt3x::ActivityBinDecoder::new(start_ns, rate_hz, scale_counts_per_g),
            })
        }
    }
);

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(cwa_header, m)?)?;
    m.add_function(wrap_pyfunction!(matrix_header, m)?)?;
    m.add_class::<PyCwaDecoder>()?;
    m.add_class::<PyGt3xLogDecoder>()?;
    m.add_class::<PyGt3xActivityBinDecoder>()?;
    m.add_class::<PyGeneactivPageDecoder>()?;
    m.add_class::<PyMatrixPacketDecoder>()?;
    m.add("CWA_HEADER_LEN", cwa::HEADER_LEN)?;
    m.add("MATRIX_HEADER_LEN", matrix::FILE_HEADER_LEN)?;
    Ok(())
}
