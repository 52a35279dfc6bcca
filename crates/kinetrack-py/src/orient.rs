//! Binding of kinetrack_core::orient::thesis: the thesis attitude filter as `ThesisFilter`.
//! Parameters and state cross as plain dicts (through JSON, which round-trips f64 exactly), so a
//! saved state restores bit for bit.

use kinetrack_core::orient::thesis::ThesisFilter;
use kinetrack_core::orient::thesis_params::{Params, Variant};
use kinetrack_core::orient::thesis_state::{Output, Outputs, State};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{into_array2, to_array1, vec3, vector, RowsView};
use crate::errors::{to_py, CoreError};
use crate::json::{encode_err, from_json, state_from, to_json, to_py_obj};

#[pyclass(module = "kinetrack._core", name = "ThesisFilter")]
struct PyThesisFilter {
    inner: ThesisFilter,
}

#[pymethods]
impl PyThesisFilter {
    /// `ThesisFilter(variant="fixed", **params)`; params override the variant's defaults.
    #[new]
    #[pyo3(signature = (variant = "fixed", **params))]
    fn new(variant: &str, params: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let variant = Variant::parse(variant).map_err(to_py)?;
        let defaults = serde_json::to_value(Params::for_variant(variant))
            .map_err(|e| CoreError::new_err(format!("cannot encode parameters: {e}")))?;
        let mut map = match defaults {
            serde_json::Value::Object(m) => m,
            _ => return Err(CoreError::new_err("parameters are not a mapping")),
        };
        if let Some(kw) = params {
            for (key, value) in kw.iter() {
                let key: String = key.extract()?;
                if key == "variant" || !map.contains_key(&key) {
                    let mut known: Vec<&String> = map.keys().filter(|k| *k != "variant").collect();
                    known.sort();
                    return Err(CoreError::new_err(format!(
                        "unknown ThesisFilter parameter {key:?}; known: {known:?}"
                    )));
                }
                map.insert(
                    key.clone(),
                    to_json(&value)
                        .map_err(|e| CoreError::new_err(format!("parameter {key:?}: {e}")))?,
                );
            }
        }
        let params: Params = serde_json::from_value(serde_json::Value::Object(map))
            .map_err(|e| CoreError::new_err(format!("bad ThesisFilter parameter: {e}")))?;
        Ok(PyThesisFilter {
            inner: ThesisFilter::new(params).map_err(to_py)?,
        })
    }

    #[getter]
    fn variant(&self) -> &'static str {
        match self.inner.params().variant {
            Variant::Published => "published",
            Variant::Fixed => "fixed",
        }
    }

    /// One sample: time in s, specific force (3,) m/s², gyro (3,) rad/s. Returns a dict of arrays.
    fn update<'py>(
        &mut self,
        py: Python<'py>,
        time_s: f64,
        acc_m_s2: &Bound<'py, PyAny>,
        gyr_rad_s: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let g = vec3("gyr_rad_s", gyr_rad_s)?;
        let a = vec3("acc_m_s2", acc_m_s2)?;
        let o: Output = self.inner.update(time_s, &g, &a).map_err(to_py)?;
        let d = PyDict::new(py);
        d.set_item("quat", to_array1(py, o.quat.to_vec()))?;
        d.set_item("gyr_bias_rad_s", to_array1(py, o.gyr_bias_rad_s.to_vec()))?;
        d.set_item("rest", o.rest)?;
        d.set_item("vel_m_s", to_array1(py, o.vel_m_s.to_vec()))?;
        d.set_item("pos_m", to_array1(py, o.pos_m.to_vec()))?;
        d.set_item(
            "acc_earth_free_m_s2",
            to_array1(py, o.acc_earth_free_m_s2.to_vec()),
        )?;
        Ok(d)
    }

    /// A batch: time (N,), specific force (N,3) m/s², gyro (N,3) rad/s. Continues from the
    /// current state, so chunks run one after another equal one run over the whole.
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        time_s: &Bound<'py, PyAny>,
        acc_m_s2: &Bound<'py, PyAny>,
        gyr_rad_s: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let t = vector("time_s", time_s)?;
        let g = RowsView::<3>::new("gyr_rad_s", gyr_rad_s)?;
        let a = RowsView::<3>::new("acc_m_s2", acc_m_s2)?;
        let (g, a) = (g.rows(), a.rows());
        let inner = &mut self.inner;
        let out: Outputs = py.detach(|| inner.run(&t, g, a)).map_err(to_py)?;
        let d = PyDict::new(py);
        d.set_item("quat", into_array2(py, out.quat))?;
        d.set_item("gyr_bias_rad_s", into_array2(py, out.gyr_bias_rad_s))?;
        d.set_item("rest", PyArray1::from_vec(py, out.rest))?;
        d.set_item("vel_m_s", into_array2(py, out.vel_m_s))?;
        d.set_item("pos_m", into_array2(py, out.pos_m))?;
        d.set_item(
            "acc_earth_free_m_s2",
            into_array2(py, out.acc_earth_free_m_s2),
        )?;
        Ok(d)
    }

    /// The parameters in use (variant included), as a dict.
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        from_json(
            py,
            &serde_json::to_string(self.inner.params()).map_err(encode_err)?,
        )
    }

    /// The running state as a dict of plain numbers and lists (JSON-serialisable).
    fn get_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py_obj(py, serde_json::to_string(&self.inner.state()))
    }

    /// Restore a state from `get_state()` (possibly after a trip through JSON).
    fn set_state(&mut self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner
            .set_state(state_from!(State, "ThesisFilter", state))
            .map_err(to_py)
    }

    /// Back to the state before the first sample (parameters kept).
    fn reset(&mut self) {
        self.inner.reset();
    }

    fn __repr__(&self) -> String {
        format!(
            "ThesisFilter(variant={:?}, samples={})",
            self.variant(),
            self.inner.state().samples
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyThesisFilter>()?;
    Ok(())
}
