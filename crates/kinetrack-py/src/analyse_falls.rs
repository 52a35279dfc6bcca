//! Binding of kinetrack_core::analyse::falls: the streaming fall detector (its model is a
//! `TreeModel` from `analyse_classify.rs`). Parameters are keyword arguments over the core's
//! serde defaults; state crosses as a dict.

use kinetrack_core::analyse::falls::{self, FallDetector};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::analyse_classify::PyTreeModel;
use crate::arrays::{into_array2, to_array1, vector, RowsView};
use crate::errors::to_py;
use crate::json::{state_from, to_py_obj, typed_params};

/// Streaming fall detector: feed chunks with `run`; alarms need a model.
#[pyclass(module = "kinetrack._core", name = "FallDetector")]
struct PyFallDetector {
    inner: FallDetector,
}

#[pymethods]
impl PyFallDetector {
    #[new]
    #[pyo3(signature = (model=None, **params))]
    fn new(
        model: Option<PyRef<'_, PyTreeModel>>,
        params: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let p = typed_params!("FallDetector", falls::Params, params);
        let m = model.map(|m| m.inner.clone());
        Ok(Self {
            inner: FallDetector::new(p, m).map_err(to_py)?,
        })
    }

    #[staticmethod]
    fn feature_names() -> Vec<&'static str> {
        falls::FEATURE_NAMES.to_vec()
    }

    /// time (N,) s, specific force (N,3) m/s², angular rate (N,3) rad/s → dict with the
    /// candidates decided in this chunk and the events (fall, long_lie) raised.
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        time_s: &Bound<'py, PyAny>,
        acc_m_s2: &Bound<'py, PyAny>,
        gyr_rad_s: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let t = vector("time_s", time_s)?;
        let a = RowsView::<3>::new("acc_m_s2", acc_m_s2)?;
        let g = RowsView::<3>::new("gyr_rad_s", gyr_rad_s)?;
        let (ar, gr) = (a.rows(), g.rows());
        let inner = &mut self.inner;
        let out = py.detach(|| inner.run(&t, ar, gr)).map_err(to_py)?;
        let d = PyDict::new(py);
        d.set_item(
            "candidate_time_s",
            to_array1(py, out.candidates.iter().map(|c| c.time_s).collect()),
        )?;
        d.set_item(
            "candidate_features",
            into_array2(py, out.candidates.iter().map(|c| c.features).collect()),
        )?;
        d.set_item(
            "candidate_probability",
            to_array1(py, out.candidates.iter().map(|c| c.probability).collect()),
        )?;
        let events = PyList::empty(py);
        for e in &out.events {
            let ed = PyDict::new(py);
            ed.set_item("kind", e.kind.name())?;
            ed.set_item("time_s", e.time_s)?;
            ed.set_item("decided_s", e.decided_s)?;
            ed.set_item("confidence", e.confidence)?;
            events.append(ed)?;
        }
        d.set_item("events", events)?;
        Ok(d)
    }

    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py_obj(py, serde_json::to_string(self.inner.params()))
    }

    fn get_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py_obj(py, serde_json::to_string(&self.inner.state()))
    }

    fn set_state(&mut self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner
            .set_state(state_from!(falls::State, "FallDetector", state))
            .map_err(to_py)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyFallDetector>()?;
    Ok(())
}
