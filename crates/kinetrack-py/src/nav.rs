//! Binding of kinetrack_core::nav (strapdown + ZUPT, smoothing, step-and-heading).
//! Parameters cross as keyword dicts (unknown keys are an error), state as a plain dict
//! through JSON (f64 round-trips exactly), so a saved state restores bit for bit.
//! Sample arrays are taken in the project's order (time_s, acc_m_s2, gyr_rad_s); the core's
//! navigation functions take the gyroscope first, and the binding hands them on in that order.

use kinetrack_core::nav::{
    double_integration, heading_drift, rts, stride_integration, zupt_detector, zupt_eskf,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{rows, to_array1, to_array2, vec3, vector, RowsView};
use crate::errors::{to_py, CoreError};
use crate::json::{state_from, to_py_obj, typed_params};

fn bools<'py>(py: Python<'py>, v: &[bool]) -> PyResult<Bound<'py, PyAny>> {
    Ok(numpy::PyArray1::from_slice(py, v).into_any())
}

fn stance_vec(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<bool>> {
    Ok(vector(name, obj)?.iter().map(|v| *v != 0.0).collect())
}

/// `nav_double_integrate(time_s, quat, acc_m_s2) -> (vel_m_s, pos_m)`: the thesis baseline.
#[pyfunction]
fn nav_double_integrate<'py>(
    py: Python<'py>,
    time_s: &Bound<'py, PyAny>,
    quat: &Bound<'py, PyAny>,
    acc_m_s2: &Bound<'py, PyAny>,
) -> PyResult<(
    Bound<'py, numpy::PyArray2<f64>>,
    Bound<'py, numpy::PyArray2<f64>>,
)> {
    let t = vector("time_s", time_s)?;
    let q = rows::<4>("quat", quat)?;
    let a = rows::<3>("acc_m_s2", acc_m_s2)?;
    let (v, p) = double_integration::integrate(&t, &q, &a).map_err(to_py)?;
    Ok((to_array2(py, &v), to_array2(py, &p)))
}

/// `nav_detect_stance(time_s, acc_m_s2, gyr_rad_s, **params) -> dict(stance, statistic, threshold)`.
#[pyfunction]
#[pyo3(signature = (time_s, acc_m_s2, gyr_rad_s, **kw))]
fn nav_detect_stance<'py>(
    py: Python<'py>,
    time_s: &Bound<'py, PyAny>,
    acc_m_s2: &Bound<'py, PyAny>,
    gyr_rad_s: &Bound<'py, PyAny>,
    kw: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = typed_params!("detector", zupt_detector::DetectorParams, kw);
    let t = vector("time_s", time_s)?;
    let a = rows::<3>("acc_m_s2", acc_m_s2)?;
    let g = rows::<3>("gyr_rad_s", gyr_rad_s)?;
    let d = zupt_detector::detect(&t, &g, &a, &p).map_err(to_py)?;
    let out = PyDict::new(py);
    out.set_item("stance", bools(py, &d.stance)?)?;
    out.set_item("still", bools(py, &d.still)?)?;
    out.set_item("threshold", to_array1(py, d.threshold()))?;
    out.set_item("statistic", to_array1(py, d.statistic))?;
    Ok(out)
}

fn outputs_dict<'py>(py: Python<'py>, outs: &[zupt_eskf::Output]) -> PyResult<Bound<'py, PyDict>> {
    // Flat columns straight from the outputs (one copy each, no intermediate rows).
    fn column<'py, const K: usize>(
        py: Python<'py>,
        outs: &[zupt_eskf::Output],
        f: impl Fn(&zupt_eskf::Output) -> [f64; K],
    ) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let mut flat = Vec::with_capacity(outs.len() * K);
        for o in outs {
            flat.extend_from_slice(&f(o));
        }
        use numpy::PyArrayMethods;
        numpy::PyArray1::from_vec(py, flat).reshape([outs.len(), K])
    }
    let d = PyDict::new(py);
    d.set_item("pos_m", column(py, outs, |o| o.pos_m)?)?;
    d.set_item("vel_m_s", column(py, outs, |o| o.vel_m_s)?)?;
    d.set_item("quat", column(py, outs, |o| o.quat)?)?;
    d.set_item("gyr_bias_rad_s", column(py, outs, |o| o.gyr_bias_rad_s)?)?;
    Ok(d)
}

/// `nav_zupt(time_s, acc_m_s2, gyr_rad_s, stance, still, smooth=True, **eskf_params) -> dict` with
/// `pos_m`, `vel_m_s`, `quat`, `gyr_bias_rad_s`: the ZUPT/ZARU ESKF, RTS-smoothed if `smooth`.
#[pyfunction]
#[pyo3(signature = (time_s, acc_m_s2, gyr_rad_s, stance, still, smooth = true, **kw))]
fn nav_zupt<'py>(
    py: Python<'py>,
    time_s: &Bound<'py, PyAny>,
    acc_m_s2: &Bound<'py, PyAny>,
    gyr_rad_s: &Bound<'py, PyAny>,
    stance: &Bound<'py, PyAny>,
    still: &Bound<'py, PyAny>,
    smooth: bool,
    kw: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = typed_params!("ZUPT filter", zupt_eskf::EskfParams, kw);
    let t = vector("time_s", time_s)?;
    let a = rows::<3>("acc_m_s2", acc_m_s2)?;
    let g = rows::<3>("gyr_rad_s", gyr_rad_s)?;
    let s = stance_vec("stance", stance)?;
    let st = stance_vec("still", still)?;
    let outs = rts::run(&t, &g, &a, &s, &st, &p, smooth).map_err(to_py)?;
    outputs_dict(py, &outs)
}

/// `nav_stride(time_s, acc_m_s2, gyr_rad_s, stance, still, **params) -> dict` with `pos_m`,
/// `vel_m_s`, `quat`, `gyr_bias_rad_s`, `unanchored_start_s`, `unanchored_end_s`: stride-wise
/// zero-velocity integration.
#[pyfunction]
#[pyo3(signature = (time_s, acc_m_s2, gyr_rad_s, stance, still, **kw))]
fn nav_stride<'py>(
    py: Python<'py>,
    time_s: &Bound<'py, PyAny>,
    acc_m_s2: &Bound<'py, PyAny>,
    gyr_rad_s: &Bound<'py, PyAny>,
    stance: &Bound<'py, PyAny>,
    still: &Bound<'py, PyAny>,
    kw: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = typed_params!("stride integration", stride_integration::StrideParams, kw);
    let t = vector("time_s", time_s)?;
    let a = rows::<3>("acc_m_s2", acc_m_s2)?;
    let g = rows::<3>("gyr_rad_s", gyr_rad_s)?;
    let s = stance_vec("stance", stance)?;
    let st = stance_vec("still", still)?;
    let outs = stride_integration::run(&t, &g, &a, &s, &st, &p).map_err(to_py)?;
    let out = outputs_dict(py, &outs)?;
    set_unanchored(&out, &t, &s)?;
    Ok(out)
}

/// `unanchored_start_s` / `unanchored_end_s`: the stretches before the first and after the last
/// stance, integrated as still (a trial cut mid-stride loses that stride's distance).
fn set_unanchored(out: &Bound<'_, PyDict>, t: &[f64], stance: &[bool]) -> PyResult<()> {
    let (a, b) = stride_integration::unanchored_s(t, stance).unwrap_or((f64::NAN, f64::NAN));
    out.set_item("unanchored_start_s", a)?;
    out.set_item("unanchored_end_s", b)
}

/// `nav_foot(time_s, acc_m_s2, gyr_rad_s, detector=None, stride=None) -> dict` with `stance`,
/// `still` and the `nav_stride` outputs (with `unanchored_*_s`): detection and stride-wise
/// integration in one call (inputs borrowed, not copied). `detector` / `stride`: parameter dicts
/// of the two.
#[pyfunction]
#[pyo3(signature = (time_s, acc_m_s2, gyr_rad_s, detector = None, stride = None))]
fn nav_foot<'py>(
    py: Python<'py>,
    time_s: &Bound<'py, PyAny>,
    acc_m_s2: &Bound<'py, PyAny>,
    gyr_rad_s: &Bound<'py, PyAny>,
    detector: Option<&Bound<'py, PyDict>>,
    stride: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let dp = typed_params!("detector", zupt_detector::DetectorParams, detector);
    let sp = typed_params!(
        "stride integration",
        stride_integration::StrideParams,
        stride
    );
    let t = vector("time_s", time_s)?;
    let a = RowsView::<3>::new("acc_m_s2", acc_m_s2)?;
    let g = RowsView::<3>::new("gyr_rad_s", gyr_rad_s)?;
    let (g, a) = (g.rows(), a.rows());
    let d = zupt_detector::detect(&t, g, a, &dp).map_err(to_py)?;
    let outs = stride_integration::run(&t, g, a, &d.stance, &d.still, &sp).map_err(to_py)?;
    let out = outputs_dict(py, &outs)?;
    set_unanchored(&out, &t, &d.stance)?;
    out.set_item("stance", bools(py, &d.stance)?)?;
    out.set_item("still", bools(py, &d.still)?)?;
    Ok(out)
}

/// Streaming ZUPT filter: `ZuptFilter(acc0_m_s2, gyr_bias_rad_s, **params)`; `update_batch`
/// continues from the current state; `get_state` / `set_state` save and restore it.
#[pyclass(module = "kinetrack._core", name = "ZuptFilter")]
struct PyZuptFilter {
    inner: zupt_eskf::ZuptEskf,
}

#[pymethods]
impl PyZuptFilter {
    #[new]
    #[pyo3(signature = (acc0_m_s2, gyr_bias_rad_s, **kw))]
    fn new(
        acc0_m_s2: &Bound<'_, PyAny>,
        gyr_bias_rad_s: &Bound<'_, PyAny>,
        kw: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let p = typed_params!("ZUPT filter", zupt_eskf::EskfParams, kw);
        let a = vec3("acc0_m_s2", acc0_m_s2)?;
        let b = vec3("gyr_bias_rad_s", gyr_bias_rad_s)?;
        Ok(PyZuptFilter {
            inner: zupt_eskf::ZuptEskf::new(p, &a, &b).map_err(to_py)?,
        })
    }

    fn update_batch<'py>(
        &mut self,
        py: Python<'py>,
        time_s: &Bound<'py, PyAny>,
        acc_m_s2: &Bound<'py, PyAny>,
        gyr_rad_s: &Bound<'py, PyAny>,
        stance: &Bound<'py, PyAny>,
        still: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let t = vector("time_s", time_s)?;
        let a = rows::<3>("acc_m_s2", acc_m_s2)?;
        let g = rows::<3>("gyr_rad_s", gyr_rad_s)?;
        let s = stance_vec("stance", stance)?;
        let st = stance_vec("still", still)?;
        let n = t.len();
        if g.len() != n || a.len() != n || s.len() != n || st.len() != n {
            return Err(CoreError::new_err(format!(
                "time_s, acc_m_s2, gyr_rad_s, stance and still need one row per sample; got {n}, {}, {}, {}, {}",
                a.len(), g.len(), s.len(), st.len()
            )));
        }
        let mut outs = Vec::with_capacity(n);
        for k in 0..n {
            outs.push(
                self.inner
                    .update(t[k], &g[k], &a[k], s[k], st[k])
                    .map_err(to_py)?
                    .0,
            );
        }
        outputs_dict(py, &outs)
    }

    fn get_params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py_obj(py, serde_json::to_string(self.inner.params()))
    }

    fn get_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py_obj(py, serde_json::to_string(&self.inner.state()))
    }

    fn set_state(&mut self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner
            .set_state(&state_from!(zupt_eskf::EskfState, "ZuptFilter", state))
            .map_err(to_py)
    }
}

/// Streaming stride-wise integration: `StrideIntegrator(**params)`; `push` returns the samples
/// of every segment it closes (a stance after 30 s), `finish` the rest; `get_state` /
/// `set_state` save and restore it.
#[pyclass(module = "kinetrack._core", name = "StrideIntegrator")]
struct PyStrideIntegrator {
    inner: stride_integration::StrideIntegrator,
}

#[pymethods]
impl PyStrideIntegrator {
    #[new]
    #[pyo3(signature = (**kw))]
    fn new(kw: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let p = typed_params!("stride integration", stride_integration::StrideParams, kw);
        Ok(PyStrideIntegrator {
            inner: stride_integration::StrideIntegrator::new(p).map_err(to_py)?,
        })
    }

    fn push<'py>(
        &mut self,
        py: Python<'py>,
        time_s: &Bound<'py, PyAny>,
        acc_m_s2: &Bound<'py, PyAny>,
        gyr_rad_s: &Bound<'py, PyAny>,
        stance: &Bound<'py, PyAny>,
        still: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let t = vector("time_s", time_s)?;
        let a = rows::<3>("acc_m_s2", acc_m_s2)?;
        let g = rows::<3>("gyr_rad_s", gyr_rad_s)?;
        let s = stance_vec("stance", stance)?;
        let st = stance_vec("still", still)?;
        let outs = self.inner.push(&t, &g, &a, &s, &st).map_err(to_py)?;
        outputs_dict(py, &outs)
    }

    fn finish<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let outs = self.inner.finish().map_err(to_py)?;
        outputs_dict(py, &outs)
    }

    fn get_params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py_obj(py, serde_json::to_string(self.inner.params()))
    }

    fn get_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py_obj(py, serde_json::to_string(&self.inner.state()))
    }

    fn set_state(&mut self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner
            .set_state(&state_from!(
                stride_integration::StrideState,
                "StrideIntegrator",
                state
            ))
            .map_err(to_py)
    }
}

/// `nav_dominant_direction_rate(time_s, pos_m, anchor_s, max_deviation_rad=0.26, min_stride_m=0.3,
/// min_votes=5) -> float | None`: heading-drift rate (rad/s) from strides along dominant
/// (90°-grid) directions; None when too few strides vote.
#[pyfunction]
#[pyo3(signature = (time_s, pos_m, anchor_s, max_deviation_rad = 0.26, min_stride_m = 0.3, min_votes = 5))]
fn nav_dominant_direction_rate(
    time_s: &Bound<'_, PyAny>,
    pos_m: &Bound<'_, PyAny>,
    anchor_s: &Bound<'_, PyAny>,
    max_deviation_rad: f64,
    min_stride_m: f64,
    min_votes: usize,
) -> PyResult<Option<f64>> {
    let t = vector("time_s", time_s)?;
    let p = rows::<3>("pos_m", pos_m)?;
    let a = vector("anchor_s", anchor_s)?;
    heading_drift::dominant_direction_rate(&t, &p, &a, max_deviation_rad, min_stride_m, min_votes)
        .map_err(to_py)
}

/// `nav_rotate_track(time_s, pos_m, t0_s, rate_rad_s) -> pos_m`: remove a constant heading drift.
#[pyfunction]
fn nav_rotate_track<'py>(
    py: Python<'py>,
    time_s: &Bound<'py, PyAny>,
    pos_m: &Bound<'py, PyAny>,
    t0_s: f64,
    rate_rad_s: f64,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let t = vector("time_s", time_s)?;
    let p = rows::<3>("pos_m", pos_m)?;
    if t.len() != p.len() {
        return Err(CoreError::new_err(format!(
            "time_s has {} samples but pos_m has {}",
            t.len(),
            p.len()
        )));
    }
    Ok(to_array2(
        py,
        &heading_drift::rotate_track(&t, &p, t0_s, rate_rad_s),
    ))
}

/// `nav_close_loop(time_s, pos_m, max_rate_rad_s=0.05) -> (rate_rad_s, pos_m)`: the drift rate
/// that brings the end back to the start, and the corrected track.
#[pyfunction]
#[pyo3(signature = (time_s, pos_m, max_rate_rad_s = 0.05))]
fn nav_close_loop<'py>(
    py: Python<'py>,
    time_s: &Bound<'py, PyAny>,
    pos_m: &Bound<'py, PyAny>,
    max_rate_rad_s: f64,
) -> PyResult<(f64, Bound<'py, numpy::PyArray2<f64>>)> {
    let t = vector("time_s", time_s)?;
    let p = rows::<3>("pos_m", pos_m)?;
    let (r, q) = heading_drift::close_loop(&t, &p, max_rate_rad_s).map_err(to_py)?;
    Ok((r, to_array2(py, &q)))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(nav_dominant_direction_rate, m)?)?;
    m.add_function(wrap_pyfunction!(nav_rotate_track, m)?)?;
    m.add_function(wrap_pyfunction!(nav_close_loop, m)?)?;
    m.add_function(wrap_pyfunction!(nav_double_integrate, m)?)?;
    m.add_function(wrap_pyfunction!(nav_detect_stance, m)?)?;
    m.add_function(wrap_pyfunction!(nav_zupt, m)?)?;
    m.add_function(wrap_pyfunction!(nav_stride, m)?)?;
    m.add_function(wrap_pyfunction!(nav_foot, m)?)?;
    m.add_class::<PyZuptFilter>()?;
    m.add_class::<PyStrideIntegrator>()?;
    Ok(())
}
