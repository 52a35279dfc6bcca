//! Binding of the orientation filters beyond the thesis filter (Mahony, Madgwick, kinetrack's
//! own causal filter and offline smoother) and the orientation error metrics.
//! Parameters and state cross as plain dicts through JSON (f64 round-trips exactly), so a saved
//! state restores bit for bit.

use kinetrack_core::orient::kinetrack_filter::{advance, KinetrackFilter};
use kinetrack_core::orient::kinetrack_params::Params as KinetrackParams;
use kinetrack_core::orient::kinetrack_state::{Outputs, State as KinetrackState};
use kinetrack_core::orient::madgwick::{self, MadgwickFilter};
use kinetrack_core::orient::mahony::{self, MahonyFilter};
use kinetrack_core::orient::{metrics, smoother};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{into_array2, to_array1, vec3, vector, RowsView};
use crate::errors::{to_py, CoreError};
use crate::json::{bad_param, params_from_kwargs, state_from, to_py_obj, typed_params};

fn outputs_dict<'py>(py: Python<'py>, out: Outputs) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("quat", into_array2(py, out.quat))?;
    d.set_item("gyr_bias_rad_s", into_array2(py, out.gyr_bias_rad_s))?;
    d.set_item("rest", PyArray1::from_vec(py, out.rest))?;
    d.set_item(
        "inclination_std_rad",
        to_array1(py, out.inclination_std_rad),
    )?;
    Ok(d)
}

struct Batch<'py> {
    t: Vec<f64>,
    g: RowsView<'py, 3>,
    a: RowsView<'py, 3>,
}

fn batch<'py>(
    time_s: &Bound<'py, PyAny>,
    acc: &Bound<'py, PyAny>,
    gyr: &Bound<'py, PyAny>,
) -> PyResult<Batch<'py>> {
    Ok(Batch {
        t: vector("time_s", time_s)?,
        g: RowsView::new("gyr_rad_s", gyr)?,
        a: RowsView::new("acc_m_s2", acc)?,
    })
}

/// One pyclass per filter with the same methods: run, update, params, get_state, set_state.
macro_rules! filter_class {
    ($py_name:ident, $name:literal, $filter:ty, $params:ty, $state:ty, $doc:literal) => {
        #[doc = $doc]
        #[pyclass(module = "kinetrack._core", name = $name)]
        struct $py_name {
            inner: $filter,
        }

        #[pymethods]
        impl $py_name {
            #[new]
            #[pyo3(signature = (**params))]
            fn new(params: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
                let v =
                    params_from_kwargs($name, serde_json::to_value(<$params>::default()), params)?;
                let p: $params = serde_json::from_value(v).map_err(|e| bad_param($name, e))?;
                Ok(Self {
                    inner: <$filter>::new(p).map_err(to_py)?,
                })
            }

            /// Batch: time (N,) s, specific force (N,3) m/s², gyro (N,3) rad/s. Continues from
            /// the current state, so chunks run one after another equal one run over the whole.
            fn run<'py>(
                &mut self,
                py: Python<'py>,
                time_s: &Bound<'py, PyAny>,
                acc_m_s2: &Bound<'py, PyAny>,
                gyr_rad_s: &Bound<'py, PyAny>,
            ) -> PyResult<Bound<'py, PyDict>> {
                let b = batch(time_s, acc_m_s2, gyr_rad_s)?;
                let (g, a) = (b.g.rows(), b.a.rows());
                let inner = &mut self.inner;
                let out = py.detach(|| inner.run(&b.t, g, a)).map_err(to_py)?;
                outputs_dict(py, out)
            }

            /// One sample after a step of `dt_s` seconds; returns the quaternion (4,).
            fn update<'py>(
                &mut self,
                py: Python<'py>,
                dt_s: f64,
                acc_m_s2: &Bound<'py, PyAny>,
                gyr_rad_s: &Bound<'py, PyAny>,
            ) -> PyResult<Bound<'py, PyArray1<f64>>> {
                let g = vec3("gyr_rad_s", gyr_rad_s)?;
                let a = vec3("acc_m_s2", acc_m_s2)?;
                self.inner.update(dt_s, &g, &a).map_err(to_py)?;
                Ok(to_array1(py, self.inner.quat().to_vec()))
            }

            fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
                to_py_obj(py, serde_json::to_string(self.inner.params()))
            }

            /// The running state as a JSON-serialisable dict.
            fn get_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
                to_py_obj(py, serde_json::to_string(&self.inner.state()))
            }

            fn set_state(&mut self, state: &Bound<'_, PyAny>) -> PyResult<()> {
                self.inner
                    .set_state(state_from!($state, $name, state))
                    .map_err(to_py)
            }

            fn __repr__(&self) -> String {
                format!("{}({:?})", $name, self.inner.params())
            }
        }
    };
}

filter_class!(PyKinetrackFilter, "KinetrackFilter", KinetrackFilter, KinetrackParams, KinetrackState,
    "kinetrack's causal six-axis filter: error-state Kalman filter on tilt, gyro bias and velocity.");
filter_class!(
    PyMahonyFilter,
    "MahonyFilter",
    MahonyFilter,
    mahony::Params,
    mahony::State,
    "Mahony's explicit complementary filter (IMU form)."
);
filter_class!(
    PyMadgwickFilter,
    "MadgwickFilter",
    MadgwickFilter,
    madgwick::Params,
    madgwick::State,
    "Madgwick's gradient-descent filter (IMU form)."
);

/// Offline smoother over a whole recording; same parameters as `KinetrackFilter`.
#[pyfunction]
#[pyo3(signature = (time_s, acc_m_s2, gyr_rad_s, **params))]
fn smooth_orientation<'py>(
    py: Python<'py>,
    time_s: &Bound<'py, PyAny>,
    acc_m_s2: &Bound<'py, PyAny>,
    gyr_rad_s: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = typed_params!("smooth_orientation", KinetrackParams, params);
    let b = batch(time_s, acc_m_s2, gyr_rad_s)?;
    let (g, a) = (b.g.rows(), b.a.rows());
    let out = py
        .detach(|| smoother::smooth(&p, &b.t, g, a))
        .map_err(to_py)?;
    outputs_dict(py, out)
}

/// Default parameters of the kinetrack filter and smoother, as a dict.
#[pyfunction]
fn kinetrack_filter_defaults<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
    to_py_obj(py, serde_json::to_string(&KinetrackParams::default()))
}

/// BROAD's error metrics per row: dict of inclination_rad, heading_rad, total_rad (N,).
#[pyfunction]
fn orientation_errors<'py>(
    py: Python<'py>,
    quat_est: &Bound<'py, PyAny>,
    quat_ref: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let e = RowsView::<4>::new("quat_est", quat_est)?;
    let r = RowsView::<4>::new("quat_ref", quat_ref)?;
    let m = metrics::orientation_errors(e.rows(), r.rows()).map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("inclination_rad", to_array1(py, m.inclination_rad))?;
    d.set_item("heading_rad", to_array1(py, m.heading_rad))?;
    d.set_item("total_rad", to_array1(py, m.total_rad))?;
    Ok(d)
}

/// Each orientation turned further by its bias-corrected rate over `latency_s` (sensor-latency
/// compensation of any filter's output): `q ⊗ exp((gyr − bias)·latency_s)`.
#[pyfunction]
fn quat_advance<'py>(
    py: Python<'py>,
    quat: &Bound<'py, PyAny>,
    gyr_rad_s: &Bound<'py, PyAny>,
    latency_s: f64,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let (q, g) = (
        RowsView::<4>::new("quat", quat)?,
        RowsView::<3>::new("gyr_rad_s", gyr_rad_s)?,
    );
    let (q, g) = (q.rows(), g.rows());
    kinetrack_core::error::check::same_len("quat", q.len(), "gyr_rad_s", g.len()).map_err(to_py)?;
    if !(latency_s >= 0.0) || !latency_s.is_finite() {
        return Err(CoreError::new_err(format!(
            "latency_s must be finite and >= 0; got {latency_s}"
        )));
    }
    let out: Vec<[f64; 4]> = q
        .iter()
        .zip(g)
        .map(|(q, w)| advance(q, w, latency_s))
        .collect();
    Ok(into_array2(py, out))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyKinetrackFilter>()?;
    m.add_class::<PyMahonyFilter>()?;
    m.add_class::<PyMadgwickFilter>()?;
    m.add_function(wrap_pyfunction!(smooth_orientation, m)?)?;
    m.add_function(wrap_pyfunction!(kinetrack_filter_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(orientation_errors, m)?)?;
    m.add_function(wrap_pyfunction!(quat_advance, m)?)?;
    Ok(())
}
