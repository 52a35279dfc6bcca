//! Fall detection on a continuous stream: a candidate is an acceleration peak (or the flat top
//! of a clipped one: every real fall exceeds the thesis parts' ±1.7 g), described by impact,
//! free-fall, orientation-change and post-impact-stillness features, and scored by a small
//! tree ensemble (`model.rs`) into a fall probability. A fall followed by lying (the trunk far
//! from its pre-fall upright direction) for `long_lie_s` raises a long-lie alert.
//!
//! Causal with a fixed latency: a candidate is decided `post_s` after its peak. Parameters,
//! the model and the running state are separate; the state serialises, and resuming from a
//! saved state equals running straight through.

use serde::{Deserialize, Serialize};

use super::features::{angle, mean3, norm, span};
use super::model::TreeEnsemble;
use crate::error::{check, Error, Result};

mod features;
mod params;
pub use features::{features_at, FEATURE_NAMES, N_FEATURES};
pub use params::Params;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pending {
    pub open_t: f64,
    pub peak_t: f64,
    pub peak_m_s2: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LieWatch {
    pub fall_t: f64,
    pub confidence: f64,
    pub upright: [f64; 3],
}

/// Running state: recent samples (enough for one candidate's context), open candidates, the
/// low-pass gravity and the long-lie watch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct State {
    pub t: Vec<f64>,
    pub acc: Vec<[f64; 3]>,
    pub gyr: Vec<[f64; 3]>,
    pub pending: Vec<Pending>,
    pub last_peak_t: Option<f64>,
    pub gravity: Option<[f64; 3]>,
    pub lie: Option<LieWatch>,
    /// Running mean of |a| and |a|² (activity level), time of walking onset, and the
    /// learned upright direction of the sensor (unit vector).
    pub act_mean: Option<f64>,
    pub act_sq: f64,
    pub walking_since: Option<f64>,
    pub upright: Option<[f64; 3]>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    pub time_s: f64,
    pub features: [f64; N_FEATURES],
    /// Fall probability from the model; NaN when the detector runs without one.
    pub probability: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventKind {
    Fall,
    LongLie,
}

impl EventKind {
    pub fn name(self) -> &'static str {
        match self {
            EventKind::Fall => "fall",
            EventKind::LongLie => "long_lie",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    pub kind: EventKind,
    /// Fall: time of the impact peak. Long lie: when the alert is raised.
    pub time_s: f64,
    /// Time at which the detector knew (peak + post_s for a fall).
    pub decided_s: f64,
    pub confidence: f64,
}

#[derive(Debug, Clone, Default)]
pub struct Output {
    pub candidates: Vec<Candidate>,
    pub events: Vec<Event>,
}

pub struct FallDetector {
    params: Params,
    model: Option<TreeEnsemble>,
    /// Index into FEATURE_NAMES of each of the model's features.
    model_features: Vec<usize>,
    state: State,
}

impl FallDetector {
    /// Without a model it only reports candidates and their features (for training). A model
    /// reads any subset of FEATURE_NAMES, by name and in its own order (so a model trained on
    /// an earlier, smaller feature set still runs).
    pub fn new(params: Params, model: Option<TreeEnsemble>) -> Result<Self> {
        params.validate()?;
        let mut model_features = Vec::new();
        if let Some(m) = &model {
            for name in &m.feature_names {
                match FEATURE_NAMES.iter().position(|f| f == name) {
                    Some(k) => model_features.push(k),
                    None => {
                        return Err(Error::format(format!(
                            "fall model feature {name:?} is not one of the fall detector's {FEATURE_NAMES:?}"
                        )))
                    }
                }
            }
            if m.classes != [0, 1] {
                return Err(Error::format(format!(
                    "fall model classes must be [0, 1]; got {:?}",
                    m.classes
                )));
            }
        }
        Ok(FallDetector {
            params,
            model,
            model_features,
            state: State::default(),
        })
    }

    pub fn params(&self) -> &Params {
        &self.params
    }
    pub fn state(&self) -> &State {
        &self.state
    }
    pub fn set_state(&mut self, s: State) -> Result<()> {
        let n = s.t.len();
        if s.acc.len() != n || s.gyr.len() != n {
            return Err(Error::state(
                "fall detector state: sample buffers differ in length",
            ));
        }
        self.state = s;
        Ok(())
    }

    /// Runs a chunk of samples: time (s), specific force (m/s²), angular rate (rad/s).
    pub fn run(
        &mut self,
        time_s: &[f64],
        acc_m_s2: &[[f64; 3]],
        gyr_rad_s: &[[f64; 3]],
    ) -> Result<Output> {
        check::same_len("time_s", time_s.len(), "acc_m_s2", acc_m_s2.len())?;
        check::same_len("time_s", time_s.len(), "gyr_rad_s", gyr_rad_s.len())?;
        check::increasing_time(time_s)?;
        check::finite3("acc_m_s2", acc_m_s2)?;
        check::finite3("gyr_rad_s", gyr_rad_s)?;
        check::gyro_units_rad_s("gyr_rad_s", gyr_rad_s)?;
        if let (Some(&last), Some(&first)) = (self.state.t.last(), time_s.first()) {
            if !(first > last) {
                return Err(Error::time(format!(
                    "chunk starts at {first} s, not after the previous chunk's last sample at {last} s"
                )));
            }
        }
        let mut out = Output::default();
        for i in 0..time_s.len() {
            self.step(time_s[i], acc_m_s2[i], gyr_rad_s[i], &mut out)?;
        }
        Ok(out)
    }

    fn step(&mut self, t: f64, a: [f64; 3], g: [f64; 3], out: &mut Output) -> Result<()> {
        let p = &self.params;
        let s = &mut self.state;
        let dt = s.t.last().map_or(0.0, |&l| (t - l).min(p.max_dt_s));
        s.t.push(t);
        s.acc.push(a);
        s.gyr.push(g);
        let alpha = dt / (p.gravity_tau_s + dt);
        s.gravity = Some(match s.gravity {
            None => a,
            Some(gr) => [
                gr[0] + alpha * (a[0] - gr[0]),
                gr[1] + alpha * (a[1] - gr[1]),
                gr[2] + alpha * (a[2] - gr[2]),
            ],
        });

        let m = norm(&a);
        let beta = dt / (p.activity_tau_s + dt);
        let am0 = s.act_mean.unwrap_or(m);
        let am1 = am0 + beta * (m - am0);
        s.act_sq = if s.act_mean.is_none() {
            m * m
        } else {
            s.act_sq + beta * (m * m - s.act_sq)
        };
        s.act_mean = Some(am1);
        let act_std = (s.act_sq - am1 * am1).max(0.0).sqrt();
        // The activity level decays slowly after an impact; that decay is not walking.
        let after_candidate = s
            .last_peak_t
            .is_some_and(|lp| t - lp < p.post_s + p.walking_min_s);
        if act_std >= p.walking_std_min_m_s2
            && act_std <= p.walking_std_max_m_s2
            && !after_candidate
        {
            let since = *s.walking_since.get_or_insert(t);
            if t - since >= p.walking_min_s {
                if let Some(gr) = s.gravity {
                    let n = norm(&gr).max(1e-9);
                    let dir = gr.map(|v| v / n);
                    let u = match s.upright {
                        None => dir,
                        Some(u) => {
                            let k = dt / (p.upright_tau_s + dt);
                            let v = [
                                u[0] + k * (dir[0] - u[0]),
                                u[1] + k * (dir[1] - u[1]),
                                u[2] + k * (dir[2] - u[2]),
                            ];
                            let nv = norm(&v).max(1e-9);
                            v.map(|x| x / nv)
                        }
                    };
                    s.upright = Some(u);
                }
            }
        } else {
            s.walking_since = None;
        }
        let searching = s
            .pending
            .last()
            .is_some_and(|c| t - c.open_t <= p.peak_search_s);
        if searching {
            let c = s.pending.last_mut().unwrap();
            if m > c.peak_m_s2 {
                c.peak_t = t;
                c.peak_m_s2 = m;
            }
        } else if m >= p.trigger_m_s2 && s.last_peak_t.is_none_or(|lp| t - lp >= p.refractory_s) {
            s.pending.push(Pending {
                open_t: t,
                peak_t: t,
                peak_m_s2: m,
            });
        }
        if let Some(c) = s.pending.last() {
            s.last_peak_t = Some(c.peak_t);
        }

        // Decide candidates whose post-peak context is complete.
        while let Some(c) = s.pending.first().copied() {
            let still_searching = t - c.open_t <= p.peak_search_s;
            if still_searching || t < c.peak_t + p.post_s {
                break;
            }
            s.pending.remove(0);
            let f = features_at(&s.t, &s.acc, &s.gyr, c.peak_t, s.upright, p);
            let prob = match &self.model {
                Some(model) => {
                    let x: Vec<f64> = self.model_features.iter().map(|&k| f[k]).collect();
                    model.predict_proba(&x)?[1]
                }
                None => f64::NAN,
            };
            out.candidates.push(Candidate {
                time_s: c.peak_t,
                features: f,
                probability: prob,
            });
            if prob >= p.alarm_probability {
                out.events.push(Event {
                    kind: EventKind::Fall,
                    time_s: c.peak_t,
                    decided_s: t,
                    confidence: prob,
                });
                let (lo, hi) = span(&s.t, c.peak_t - p.pre_s, c.peak_t - 1.0);
                let upright = if hi > lo {
                    mean3(&s.t, &s.acc, lo, hi, p.max_dt_s)
                } else {
                    s.acc[0]
                };
                s.lie = Some(LieWatch {
                    fall_t: c.peak_t,
                    confidence: prob,
                    upright,
                });
            }
        }

        if let (Some(w), Some(gr)) = (s.lie, s.gravity) {
            let tilt = angle(&gr, &w.upright);
            if tilt < p.upright_angle_rad {
                s.lie = None;
            } else if tilt > p.lying_angle_rad && t - w.fall_t >= p.long_lie_s {
                out.events.push(Event {
                    kind: EventKind::LongLie,
                    time_s: t,
                    decided_s: t,
                    confidence: w.confidence,
                });
                s.lie = None;
            }
        }

        // Keep only what the oldest open candidate (or the next one) can still need.
        let oldest = s.pending.first().map_or(t, |c| c.open_t.min(c.peak_t));
        let keep_from = oldest - p.pre_s - p.peak_search_s - 2.0 * p.max_dt_s;
        let k = s.t.partition_point(|&x| x < keep_from);
        if k > 256 && k * 2 > s.t.len() {
            s.t.drain(..k);
            s.acc.drain(..k);
            s.gyr.drain(..k);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
