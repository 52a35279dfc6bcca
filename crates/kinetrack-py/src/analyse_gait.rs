//! Binding of the gait, posture, activity-intensity and baseline analyses of kinetrack_core::analyse.
//! Parameters are keyword arguments over the core's serde defaults; unknown names are an error.

use kinetrack_core::analyse::baseline::{ChangeDetector, ChangeParams, ChangeState};
use kinetrack_core::analyse::gait_bouts::{self, BoutParams};
use kinetrack_core::analyse::gait_ic::{self, IcParams};
use kinetrack_core::analyse::gait_turns::{self, Turn, TurnParams};
use kinetrack_core::analyse::nonwear::{BlockStats, NonwearAccumulator, NonwearParams};
use kinetrack_core::analyse::posture::{self, PostureParams, RefineParams, Transition};
use kinetrack_core::analyse::{bouts as ggir_bouts, intensity};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{rows, vector};
use crate::errors::{to_py, CoreError};
use crate::json::{bad_param, params_from_kwargs, state_from, to_py_obj, typed_params};

/// Initial contacts (sample indices, int64, increasing) of a trunk / lower-back sensor.
#[pyfunction]
#[pyo3(signature = (time_s, acc, gyr, quat, **params))]
fn detect_initial_contacts<'py>(
    py: Python<'py>,
    time_s: &Bound<'py, PyAny>,
    acc: &Bound<'py, PyAny>,
    gyr: &Bound<'py, PyAny>,
    quat: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let p = typed_params!("initial-contact", IcParams, params);
    let t = vector("time_s", time_s)?;
    let a = rows::<3>("acc", acc)?;
    let g = rows::<3>("gyr", gyr)?;
    let q = rows::<4>("quat", quat)?;
    let ics = py
        .detach(|| gait_ic::detect_initial_contacts(&t, &a, &g, &q, &p))
        .map_err(to_py)?;
    Ok(PyArray1::from_vec(
        py,
        ics.into_iter().map(|i| i as i64).collect(),
    ))
}

/// Default initial-contact parameters as a dict.
#[pyfunction]
fn ic_default_params(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    let text = serde_json::to_string(&IcParams::default())
        .map_err(|e| CoreError::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

fn ints<'py>(py: Python<'py>, v: impl IntoIterator<Item = i64>) -> Bound<'py, PyArray1<i64>> {
    PyArray1::from_vec(py, v.into_iter().collect())
}

fn floats<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, v)
}

/// Walking bouts of increasing contact times: a dict of equal-length columns.
#[pyfunction]
#[pyo3(signature = (ic_time_s, **params))]
fn walking_bouts<'py>(
    py: Python<'py>,
    ic_time_s: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = typed_params!("bout", BoutParams, params);
    let t = vector("ic_time_s", ic_time_s)?;
    let b = gait_bouts::walking_bouts(&t, &p).map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("first_ic", ints(py, b.iter().map(|x| x.first_ic as i64)))?;
    d.set_item("last_ic", ints(py, b.iter().map(|x| x.last_ic as i64)))?;
    d.set_item("n_steps", ints(py, b.iter().map(|x| x.n_steps as i64)))?;
    d.set_item("n_strides", ints(py, b.iter().map(|x| x.n_strides as i64)))?;
    let col = |f: fn(&gait_bouts::Bout) -> f64| b.iter().map(f).collect::<Vec<f64>>();
    d.set_item("start_s", floats(py, col(|x| x.start_s)))?;
    d.set_item("end_s", floats(py, col(|x| x.end_s)))?;
    d.set_item("duration_s", floats(py, col(|x| x.duration_s)))?;
    d.set_item("cadence_spm", floats(py, col(|x| x.cadence_spm)))?;
    d.set_item("step_time_mean_s", floats(py, col(|x| x.step_time_mean_s)))?;
    d.set_item("step_time_cv_pct", floats(py, col(|x| x.step_time_cv_pct)))?;
    d.set_item(
        "stride_time_mean_s",
        floats(py, col(|x| x.stride_time_mean_s)),
    )?;
    d.set_item(
        "stride_time_cv_pct",
        floats(py, col(|x| x.stride_time_cv_pct)),
    )?;
    d.set_item(
        "step_time_asymmetry_pct",
        floats(py, col(|x| x.step_time_asymmetry_pct)),
    )?;
    Ok(d)
}

/// Per-bout distance, speed and stride length from per-step lengths: a dict of columns
/// distance_m, walking_speed_m_s, stride_length_m, n_length_steps, n_clipped_steps.
#[pyfunction]
fn bout_lengths<'py>(
    py: Python<'py>,
    bout_start_s: &Bound<'py, PyAny>,
    bout_end_s: &Bound<'py, PyAny>,
    step_start_s: &Bound<'py, PyAny>,
    step_end_s: &Bound<'py, PyAny>,
    step_length_m: &Bound<'py, PyAny>,
    step_clipped: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let clipped: Vec<bool> = vector("step_clipped", step_clipped)?
        .iter()
        .map(|v| *v != 0.0)
        .collect();
    let b = gait_bouts::bout_lengths(
        &vector("bout_start_s", bout_start_s)?,
        &vector("bout_end_s", bout_end_s)?,
        &vector("step_start_s", step_start_s)?,
        &vector("step_end_s", step_end_s)?,
        &vector("step_length_m", step_length_m)?,
        &clipped,
    )
    .map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item(
        "distance_m",
        floats(py, b.iter().map(|x| x.distance_m).collect()),
    )?;
    d.set_item(
        "walking_speed_m_s",
        floats(py, b.iter().map(|x| x.walking_speed_m_s).collect()),
    )?;
    d.set_item(
        "stride_length_m",
        floats(py, b.iter().map(|x| x.stride_length_m).collect()),
    )?;
    d.set_item(
        "n_length_steps",
        ints(py, b.iter().map(|x| x.n_length_steps as i64)),
    )?;
    d.set_item(
        "n_clipped_steps",
        ints(py, b.iter().map(|x| x.n_clipped_steps as i64)),
    )?;
    Ok(d)
}

/// Turns (El-Gohary / Mobilise-D) from the yaw rate: a dict of equal-length columns
/// start_s, end_s, duration_s, angle_deg (signed, + counter-clockwise), peak_rate_deg_s.
#[pyfunction]
#[pyo3(signature = (time_s, gyr, quat, **params))]
fn detect_turns<'py>(
    py: Python<'py>,
    time_s: &Bound<'py, PyAny>,
    gyr: &Bound<'py, PyAny>,
    quat: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = typed_params!("turn", TurnParams, params);
    let t = vector("time_s", time_s)?;
    let g = rows::<3>("gyr", gyr)?;
    let q = rows::<4>("quat", quat)?;
    let turns = py
        .detach(|| gait_turns::detect_turns(&t, &g, &q, &p))
        .map_err(to_py)?;
    let d = PyDict::new(py);
    let col = |f: fn(&Turn) -> f64| turns.iter().map(f).collect::<Vec<f64>>();
    d.set_item("start_s", floats(py, col(|x| x.start_s)))?;
    d.set_item("end_s", floats(py, col(|x| x.end_s)))?;
    d.set_item("duration_s", floats(py, col(|x| x.duration_s)))?;
    d.set_item("angle_deg", floats(py, col(|x| x.angle_deg)))?;
    d.set_item("peak_rate_deg_s", floats(py, col(|x| x.peak_rate_deg_s)))?;
    Ok(d)
}

/// Turns per walking bout (a turn belongs to the bout holding its midpoint): n_turns,
/// turn_duration_mean_s, turn_angle_mean_deg (|angle|; NaN without turns).
#[pyfunction]
fn turns_per_bout<'py>(
    py: Python<'py>,
    turn_start_s: &Bound<'py, PyAny>,
    turn_end_s: &Bound<'py, PyAny>,
    turn_angle_deg: &Bound<'py, PyAny>,
    bout_start_s: &Bound<'py, PyAny>,
    bout_end_s: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let (ts, te, ta) = (
        vector("turn_start_s", turn_start_s)?,
        vector("turn_end_s", turn_end_s)?,
        vector("turn_angle_deg", turn_angle_deg)?,
    );
    if ts.len() != te.len() || ts.len() != ta.len() {
        return Err(CoreError::new_err(format!(
            "turn_start_s, turn_end_s and turn_angle_deg must have the same length; got {}, {}, {}",
            ts.len(),
            te.len(),
            ta.len()
        )));
    }
    let turns: Vec<Turn> = (0..ts.len())
        .map(|i| Turn {
            start_s: ts[i],
            end_s: te[i],
            duration_s: te[i] - ts[i],
            angle_deg: ta[i],
            peak_rate_deg_s: f64::NAN,
        })
        .collect();
    let b = gait_turns::turns_per_bout(
        &turns,
        &vector("bout_start_s", bout_start_s)?,
        &vector("bout_end_s", bout_end_s)?,
    )
    .map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("n_turns", ints(py, b.iter().map(|x| x.n_turns as i64)))?;
    d.set_item(
        "turn_duration_mean_s",
        floats(py, b.iter().map(|x| x.duration_mean_s).collect()),
    )?;
    d.set_item(
        "turn_angle_mean_deg",
        floats(py, b.iter().map(|x| x.angle_mean_deg).collect()),
    )?;
    Ok(d)
}

fn posture_params(params: Option<&Bound<'_, PyDict>>) -> PyResult<PostureParams> {
    let v = params_from_kwargs(
        "posture",
        serde_json::to_value(PostureParams::default()),
        params,
    )?;
    serde_json::from_value(v).map_err(|e| bad_param("posture", e))
}

/// Posture per epoch (absolute grid floor(t / epoch_s)): index, posture (0 lying, 1 sitting,
/// 2 standing, 3 upright_moving), inclination_deg, acc_std_m_s2, n_samples.
#[pyfunction]
#[pyo3(signature = (time_s, acc, **params))]
fn classify_posture<'py>(
    py: Python<'py>,
    time_s: &Bound<'py, PyAny>,
    acc: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = posture_params(params)?;
    let t = vector("time_s", time_s)?;
    let a = rows::<3>("acc", acc)?;
    let e = py
        .detach(|| posture::classify_posture(&t, &a, &p))
        .map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("index", ints(py, e.index))?;
    d.set_item("posture", ints(py, e.posture.iter().map(|&x| x as i64)))?;
    d.set_item("inclination_deg", floats(py, e.inclination_deg))?;
    d.set_item("acc_std_m_s2", floats(py, e.acc_std_m_s2))?;
    d.set_item("n_samples", ints(py, e.n_samples.iter().map(|&x| x as i64)))?;
    Ok(d)
}

/// (smoothed posture with 4 = transition, transitions dict start_s/end_s/from/to).
#[pyfunction]
#[pyo3(signature = (index, posture, **params))]
fn postural_transitions<'py>(
    py: Python<'py>,
    index: &Bound<'py, PyAny>,
    posture: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<(Bound<'py, PyArray1<i64>>, Bound<'py, PyDict>)> {
    let p = posture_params(params)?;
    let (idx, _) = crate::arrays::int_array(index, "index", 1)?;
    let (pos, _) = crate::arrays::int_array(posture, "posture", 1)?;
    if let Some(i) = pos.iter().position(|&x| !(0..=4).contains(&x)) {
        return Err(CoreError::new_err(format!(
            "posture {i} is {}; known codes are 0..=4",
            pos[i]
        )));
    }
    let pos: Vec<u8> = pos.iter().map(|&x| x as u8).collect();
    let (smoothed, tr) = posture::postural_transitions(&idx, &pos, &p).map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item(
        "start_s",
        floats(py, tr.iter().map(|x| x.start_s).collect()),
    )?;
    d.set_item("end_s", floats(py, tr.iter().map(|x| x.end_s).collect()))?;
    d.set_item("from", ints(py, tr.iter().map(|x| x.from as i64)))?;
    d.set_item("to", ints(py, tr.iter().map(|x| x.to as i64)))?;
    Ok((ints(py, smoothed.iter().map(|&x| x as i64)), d))
}

/// Transitions ({start_s, end_s, from, to} of `postural_transitions`) timed on a fine
/// inclination series (`classify_posture` with a short epoch): same dict, refined bounds.
#[pyfunction]
#[pyo3(signature = (fine_start_s, fine_inclination_deg, fine_epoch_s, transitions, **params))]
fn refine_transitions<'py>(
    py: Python<'py>,
    fine_start_s: &Bound<'py, PyAny>,
    fine_inclination_deg: &Bound<'py, PyAny>,
    fine_epoch_s: f64,
    transitions: &Bound<'py, PyDict>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = typed_params!("refine", RefineParams, params);
    let t = vector("fine_start_s", fine_start_s)?;
    let x = vector("fine_inclination_deg", fine_inclination_deg)?;
    let get = |k: &str| -> PyResult<Bound<'py, PyAny>> {
        transitions
            .get_item(k)?
            .ok_or_else(|| CoreError::new_err(format!("transitions has no {k:?}")))
    };
    let start = vector("transitions['start_s']", &get("start_s")?)?;
    let end = vector("transitions['end_s']", &get("end_s")?)?;
    let (from, _) = crate::arrays::int_array(&get("from")?, "transitions['from']", 1)?;
    let (to, _) = crate::arrays::int_array(&get("to")?, "transitions['to']", 1)?;
    let n = start.len();
    if end.len() != n || from.len() != n || to.len() != n {
        return Err(CoreError::new_err(
            "transitions: start_s, end_s, from and to must have the same length",
        ));
    }
    for (name, codes) in [("from", &from), ("to", &to)] {
        if let Some(i) = codes
            .iter()
            .position(|c| !(0..=posture::STANDING as i64).contains(c))
        {
            return Err(CoreError::new_err(format!(
                "transitions['{name}'][{i}] is {}; a transition joins stable postures 0 lying, 1 sitting, 2 standing",
                codes[i]
            )));
        }
    }
    let tr: Vec<Transition> = (0..n)
        .map(|i| Transition {
            start_s: start[i],
            end_s: end[i],
            from: from[i] as u8,
            to: to[i] as u8,
        })
        .collect();
    let r = py
        .detach(|| posture::refine_transitions(&t, &x, fine_epoch_s, &tr, &p))
        .map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("start_s", floats(py, r.iter().map(|x| x.start_s).collect()))?;
    d.set_item("end_s", floats(py, r.iter().map(|x| x.end_s).collect()))?;
    d.set_item("from", ints(py, r.iter().map(|x| x.from as i64)))?;
    d.set_item("to", ints(py, r.iter().map(|x| x.to as i64)))?;
    Ok(d)
}

/// Mean ENMO (mg) per epoch on the absolute grid: index, enmo_mg, n_samples.
#[pyfunction]
#[pyo3(signature = (time_s, acc, epoch_s = 5.0))]
fn enmo_epochs<'py>(
    py: Python<'py>,
    time_s: &Bound<'py, PyAny>,
    acc: &Bound<'py, PyAny>,
    epoch_s: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let t = vector("time_s", time_s)?;
    let a = rows::<3>("acc", acc)?;
    let e = py
        .detach(|| intensity::enmo_epochs(&t, &a, epoch_s))
        .map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("index", ints(py, e.index))?;
    d.set_item("enmo_mg", floats(py, e.enmo_mg))?;
    d.set_item("n_samples", ints(py, e.n_samples.iter().map(|&x| x as i64)))?;
    Ok(d)
}

/// Band per value (0 below the first cut-point, …).
#[pyfunction]
fn intensity_bands<'py>(
    py: Python<'py>,
    enmo_mg: &Bound<'py, PyAny>,
    cut_points_mg: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let v = vector("enmo_mg", enmo_mg)?;
    let c = vector("cut_points_mg", cut_points_mg)?;
    let b = intensity::intensity_bands(&v, &c).map_err(to_py)?;
    Ok(ints(py, b.iter().map(|&x| x as i64)))
}

/// Least and most active window of `window` consecutive values (NaN skipped): None or
/// {least_start, least_mean, most_start, most_mean}.
#[pyfunction]
fn least_most_active<'py>(
    py: Python<'py>,
    values: &Bound<'py, PyAny>,
    window: usize,
) -> PyResult<Option<Bound<'py, PyDict>>> {
    let v = vector("values", values)?;
    let Some((lo, hi)) = intensity::least_most_active(&v, window).map_err(to_py)? else {
        return Ok(None);
    };
    let d = PyDict::new(py);
    d.set_item("least_start", lo.start)?;
    d.set_item("least_mean", lo.mean)?;
    d.set_item("most_start", hi.start)?;
    d.set_item("most_mean", hi.mean)?;
    Ok(Some(d))
}

/// GGIR bouts of a per-epoch condition: (K, 2) int64 first/last epoch positions.
#[pyfunction]
fn condition_bouts<'py>(
    py: Python<'py>,
    flags: &Bound<'py, PyAny>,
    epoch_s: f64,
    min_s: f64,
    min_fraction: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let np = py.import("numpy")?;
    let f: Vec<bool> = np
        .call_method1("asarray", (flags, "bool"))?
        .call_method0("tolist")?
        .extract()?;
    let b = ggir_bouts::bouts(&f, epoch_s, min_s, min_fraction).map_err(to_py)?;
    let flat = ints(py, b.iter().flat_map(|&(a, z)| [a as i64, z as i64]));
    Ok(flat.reshape([b.len(), 2])?.into_any())
}

/// Accumulates the non-wear block statistics of a recording chunk by chunk; the blocks so far
/// are its state (`get_state()` / `set_state()`, a JSON-able dict).
#[pyclass(name = "NonwearAccumulator", module = "kinetrack._core")]
struct PyNonwear {
    inner: NonwearAccumulator,
}

#[pymethods]
impl PyNonwear {
    #[new]
    #[pyo3(signature = (**params))]
    fn new(params: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let params = typed_params!("non-wear", NonwearParams, params);
        Ok(PyNonwear {
            inner: NonwearAccumulator::new(params).map_err(to_py)?,
        })
    }
    /// Add a chunk (time strictly after the previous chunk's).
    fn add(
        &mut self,
        py: Python<'_>,
        time_s: &Bound<'_, PyAny>,
        acc: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let t = vector("time_s", time_s)?;
        let a = rows::<3>("acc", acc)?;
        let inner = &mut self.inner;
        py.detach(|| inner.add(&t, &a)).map_err(to_py)
    }
    /// (block index int64, block start_s, non-wear flag bool per block).
    fn result<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let f = self.inner.flags().map_err(to_py)?;
        let s = self.inner.state();
        let start: Vec<f64> = s
            .index
            .iter()
            .map(|&k| k as f64 * self.inner.params().block_s)
            .collect();
        Ok((
            ints(py, s.index.clone()),
            floats(py, start),
            PyArray1::from_vec(py, f),
        ))
    }
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py_obj(py, serde_json::to_string(self.inner.params()))
    }
    fn get_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py_obj(py, serde_json::to_string(&self.inner.state()))
    }
    fn set_state(&mut self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner
            .set_state(state_from!(BlockStats, "NonwearAccumulator", state))
            .map_err(to_py)
    }
}

/// CUSUM change detector against the patient's own baseline (one metric, one value per day).
#[pyclass(name = "ChangeDetector", module = "kinetrack._core")]
struct PyChange {
    inner: ChangeDetector,
}

#[pymethods]
impl PyChange {
    #[new]
    #[pyo3(signature = (**params))]
    fn new(params: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let p = typed_params!("change", ChangeParams, params);
        Ok(PyChange {
            inner: ChangeDetector::new(p).map_err(to_py)?,
        })
    }
    /// Daily values (NaN = no valid data): {z, cusum, alarm}.
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        values: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let v = vector("values", values)?;
        let out = self.inner.run(&v);
        let d = PyDict::new(py);
        d.set_item("z", floats(py, out.iter().map(|s| s.z).collect()))?;
        d.set_item("cusum", floats(py, out.iter().map(|s| s.cusum).collect()))?;
        d.set_item(
            "alarm",
            PyArray1::from_vec(py, out.iter().map(|s| s.alarm).collect::<Vec<bool>>()),
        )?;
        Ok(d)
    }
    fn get_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py_obj(py, serde_json::to_string(&self.inner.state()))
    }
    fn set_state(&mut self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner
            .set_state(state_from!(ChangeState, "ChangeDetector", state))
            .map_err(to_py)
    }
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(self.inner.params())
            .map_err(|e| CoreError::new_err(e.to_string()))?;
        py.import("json")?.call_method1("loads", (text,))
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(detect_initial_contacts, m)?)?;
    m.add_function(wrap_pyfunction!(ic_default_params, m)?)?;
    m.add_function(wrap_pyfunction!(walking_bouts, m)?)?;
    m.add_function(wrap_pyfunction!(bout_lengths, m)?)?;
    m.add_function(wrap_pyfunction!(detect_turns, m)?)?;
    m.add_function(wrap_pyfunction!(turns_per_bout, m)?)?;
    m.add_function(wrap_pyfunction!(classify_posture, m)?)?;
    m.add_function(wrap_pyfunction!(postural_transitions, m)?)?;
    m.add_function(wrap_pyfunction!(refine_transitions, m)?)?;
    m.add_function(wrap_pyfunction!(enmo_epochs, m)?)?;
    m.add_function(wrap_pyfunction!(intensity_bands, m)?)?;
    m.add_function(wrap_pyfunction!(least_most_active, m)?)?;
    m.add_function(wrap_pyfunction!(condition_bouts, m)?)?;
    m.add_class::<PyNonwear>()?;
    m.add_class::<PyChange>()?;
    Ok(())
}
