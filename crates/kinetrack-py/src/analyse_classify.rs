//! Binding of the learned classifiers of kinetrack_core::analyse: the tree-ensemble model
//! (shared with the fall detector in `analyse_falls.rs`) and the activity recogniser.
//! Parameters are keyword arguments over the core's serde defaults; state crosses as a dict.

use kinetrack_core::analyse::har;
use kinetrack_core::analyse::model::TreeEnsemble;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{into_array2, to_array1, vector, RowsView};
use crate::errors::{to_py, CoreError};
use crate::json::{to_py_obj, typed_params};

/// A tree-ensemble classifier loaded from its JSON weight file's text.
#[pyclass(module = "kinetrack._core", name = "TreeModel", frozen)]
pub(crate) struct PyTreeModel {
    pub(crate) inner: TreeEnsemble,
}

#[pymethods]
impl PyTreeModel {
    #[new]
    fn new(json_text: &str) -> PyResult<Self> {
        Ok(Self {
            inner: TreeEnsemble::from_json(json_text).map_err(to_py)?,
        })
    }

    #[getter]
    fn feature_names(&self) -> Vec<String> {
        self.inner.feature_names.clone()
    }

    #[getter]
    fn classes(&self) -> Vec<i64> {
        self.inner.classes.clone()
    }

    #[getter]
    fn n_trees(&self) -> usize {
        self.inner.trees.len()
    }

    #[getter]
    fn metadata<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py_obj(py, serde_json::to_string(&self.inner.metadata))
    }

    /// Class probabilities (M, C) for a feature matrix (M, K).
    fn predict_proba<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let arr: numpy::PyReadonlyArray2<f64> = x
            .extract()
            .map_err(|_| CoreError::new_err("features must be a 2-D float64 array (M, K)"))?;
        let a = arr.as_array();
        let mut out = Vec::with_capacity(a.nrows());
        for row in a.rows() {
            let v: Vec<f64> = row.iter().copied().collect();
            out.push(self.inner.predict_proba(&v).map_err(to_py)?);
        }
        let c = self.inner.classes.len();
        let flat: Vec<f64> = out.into_iter().flatten().collect();
        PyArray1::from_vec(py, flat).reshape([a.nrows(), c])
    }
}

/// Activity windows: (centre_s (W,), features (W, K)).
#[pyfunction]
#[pyo3(signature = (time_s, acc_m_s2, gyr_rad_s, **params))]
fn activity_windows<'py>(
    py: Python<'py>,
    time_s: &Bound<'py, PyAny>,
    acc_m_s2: &Bound<'py, PyAny>,
    gyr_rad_s: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>)> {
    let p = typed_params!("activity", har::Params, params);
    let t = vector("time_s", time_s)?;
    let a = RowsView::<3>::new("acc_m_s2", acc_m_s2)?;
    let g = RowsView::<3>::new("gyr_rad_s", gyr_rad_s)?;
    let (ar, gr) = (a.rows(), g.rows());
    let w = py.detach(|| har::windows(&t, ar, gr, &p)).map_err(to_py)?;
    Ok((to_array1(py, w.centre_s), into_array2(py, w.features)))
}

/// Activity per sample with a model: dict label (N,) int64, centre_s (W,), probability (W, C), classes.
#[pyfunction]
#[pyo3(signature = (time_s, acc_m_s2, gyr_rad_s, model, **params))]
fn classify_activity<'py>(
    py: Python<'py>,
    time_s: &Bound<'py, PyAny>,
    acc_m_s2: &Bound<'py, PyAny>,
    gyr_rad_s: &Bound<'py, PyAny>,
    model: PyRef<'py, PyTreeModel>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = typed_params!("activity", har::Params, params);
    let t = vector("time_s", time_s)?;
    let a = RowsView::<3>::new("acc_m_s2", acc_m_s2)?;
    let g = RowsView::<3>::new("gyr_rad_s", gyr_rad_s)?;
    let (ar, gr) = (a.rows(), g.rows());
    let m = &model.inner;
    let c = py
        .detach(|| har::classify(&t, ar, gr, m, &p))
        .map_err(to_py)?;
    classified_dict(py, c)
}

/// Activity per sample from window probabilities (W, C) at window centres (W,) — the decoding
/// step of `classify_activity` alone: the same dict.
#[pyfunction]
#[pyo3(signature = (time_s, centre_s, probability, classes, **params))]
fn decode_activity<'py>(
    py: Python<'py>,
    time_s: &Bound<'py, PyAny>,
    centre_s: &Bound<'py, PyAny>,
    probability: &Bound<'py, PyAny>,
    classes: Vec<i64>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = typed_params!("activity", har::Params, params);
    let t = vector("time_s", time_s)?;
    let c = vector("centre_s", centre_s)?;
    let arr: numpy::PyReadonlyArray2<f64> = probability
        .extract()
        .map_err(|_| CoreError::new_err("probability must be a 2-D float64 array (W, C)"))?;
    let raw: Vec<Vec<f64>> = arr
        .as_array()
        .rows()
        .into_iter()
        .map(|r| r.to_vec())
        .collect();
    let out = py
        .detach(|| har::decode(&t, c, &raw, &classes, &p))
        .map_err(to_py)?;
    classified_dict(py, out)
}

fn classified_dict<'py>(py: Python<'py>, c: har::Classified) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("label", PyArray1::from_vec(py, c.label))?;
    d.set_item("centre_s", to_array1(py, c.centre_s))?;
    let nc = c.classes.len();
    let nw = c.probability.len();
    let flat: Vec<f64> = c.probability.into_iter().flatten().collect();
    d.set_item(
        "probability",
        PyArray1::from_vec(py, flat).reshape([nw, nc])?,
    )?;
    d.set_item("classes", c.classes)?;
    Ok(d)
}

#[pyfunction]
fn activity_feature_names() -> Vec<&'static str> {
    har::FEATURE_NAMES.to_vec()
}

#[pyfunction]
fn activity_names() -> Vec<&'static str> {
    har::ACTIVITY_NAMES.to_vec()
}

/// Default activity-recogniser parameters (windows and decoder) as a dict.
#[pyfunction]
fn activity_default_params(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    to_py_obj(py, serde_json::to_string(&har::Params::default()))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTreeModel>()?;
    m.add_function(wrap_pyfunction!(activity_windows, m)?)?;
    m.add_function(wrap_pyfunction!(classify_activity, m)?)?;
    m.add_function(wrap_pyfunction!(decode_activity, m)?)?;
    m.add_function(wrap_pyfunction!(activity_feature_names, m)?)?;
    m.add_function(wrap_pyfunction!(activity_names, m)?)?;
    m.add_function(wrap_pyfunction!(activity_default_params, m)?)?;
    Ok(())
}
