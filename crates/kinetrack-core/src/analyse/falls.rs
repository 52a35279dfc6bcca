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

use super::features::{angle, mean3, mean_std, norm, span, weight};
use super::model::TreeEnsemble;
use crate::error::{check, Error, Result};
use crate::GRAVITY_M_S2;

pub const FEATURE_NAMES: [&str; 15] = [
    "peak_acc_capped_m_s2",
    "high_acc_time_s",
    "min_acc_pre_m_s2",
    "fall_speed_m_s",
    "orientation_change_rad",
    "post_acc_std_m_s2",
    "post_gyr_mean_rad_s",
    "peak_gyr_rad_s",
    "pre_acc_std_m_s2",
    "rotation_rad",
    "post_acc_mean_m_s2",
    "pre_gyr_mean_rad_s",
    "peak_count",
    "pre_tilt_rad",
    "post_tilt_rad",
];
pub const N_FEATURES: usize = FEATURE_NAMES.len();

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// |specific force| that opens a candidate: 1.6 g, below the thesis parts' 1.7 g rail.
    pub trigger_m_s2: f64,
    /// The candidate's peak is the largest |a| within this time of the first crossing.
    pub peak_search_s: f64,
    /// No new candidate opens within this time after the previous peak.
    pub refractory_s: f64,
    /// Context before the peak (pre-fall posture and activity).
    pub pre_s: f64,
    /// Context after the peak, and the decision latency.
    pub post_s: f64,
    /// The peak |a| feature is capped here (1.7 g, the smallest range kinetrack supports), so
    /// the model sees the same impact feature whether or not the device clips, and whichever
    /// axes clip. Above it, the impact shows through its duration (high_acc_time_s).
    pub acc_cap_m_s2: f64,
    /// |a| counted as "high" for the impact duration (the saturated signature): 1.5 g.
    pub high_acc_m_s2: f64,
    /// Largest sample step given full weight (longer gaps count as this much).
    pub max_dt_s: f64,
    /// Probability at or above which a candidate raises a fall alarm.
    pub alarm_probability: f64,
    /// Lying this long after a fall raises the long-lie alert.
    pub long_lie_s: f64,
    /// Trunk this far from its pre-fall upright direction counts as lying ...
    pub lying_angle_rad: f64,
    /// ... and back within this angle as having got up.
    pub upright_angle_rad: f64,
    /// Time constant of the low-pass gravity estimate used for lying.
    pub gravity_tau_s: f64,
    /// Walking — the one activity that is surely upright — is |a| varying with a standard
    /// deviation in this band (over `activity_tau_s`) for at least `walking_min_s`; the
    /// sensor's upright direction is then learned from it with time constant `upright_tau_s`.
    pub walking_std_min_m_s2: f64,
    pub walking_std_max_m_s2: f64,
    pub walking_min_s: f64,
    pub activity_tau_s: f64,
    pub upright_tau_s: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            trigger_m_s2: 1.6 * GRAVITY_M_S2,
            peak_search_s: 1.0,
            refractory_s: 1.0,
            pre_s: 3.0,
            post_s: 3.0,
            acc_cap_m_s2: 1.7 * GRAVITY_M_S2,
            high_acc_m_s2: 1.5 * GRAVITY_M_S2,
            max_dt_s: 0.1,
            alarm_probability: 0.5,
            long_lie_s: 60.0,
            lying_angle_rad: 45f64.to_radians(),
            upright_angle_rad: 30f64.to_radians(),
            gravity_tau_s: 1.0,
            walking_std_min_m_s2: 0.06 * GRAVITY_M_S2,
            walking_std_max_m_s2: 0.6 * GRAVITY_M_S2,
            walking_min_s: 3.0,
            activity_tau_s: 0.5,
            upright_tau_s: 10.0,
        }
    }
}

impl Params {
    pub fn validate(&self) -> Result<()> {
        let pos = [
            ("trigger_m_s2", self.trigger_m_s2),
            ("peak_search_s", self.peak_search_s),
            ("pre_s", self.pre_s),
            ("post_s", self.post_s),
            ("max_dt_s", self.max_dt_s),
            ("long_lie_s", self.long_lie_s),
            ("gravity_tau_s", self.gravity_tau_s),
            ("walking_std_max_m_s2", self.walking_std_max_m_s2),
            ("activity_tau_s", self.activity_tau_s),
            ("upright_tau_s", self.upright_tau_s),
        ];
        for (n, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::value(format!(
                    "fall detector parameter {n} must be positive; got {v}"
                )));
            }
        }
        if self.pre_s < 1.5 || self.post_s < 1.5 {
            return Err(Error::value("fall detector pre_s and post_s must be at least 1.5 s (features use ±1 s around the peak)"));
        }
        if !(0.0..=1.0).contains(&self.alarm_probability) {
            return Err(Error::value(format!(
                "alarm_probability must be in [0, 1]; got {}",
                self.alarm_probability
            )));
        }
        if !(self.upright_angle_rad < self.lying_angle_rad) {
            return Err(Error::value(
                "upright_angle_rad must be smaller than lying_angle_rad",
            ));
        }
        Ok(())
    }
}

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
    state: State,
}

impl FallDetector {
    /// Without a model it only reports candidates and their features (for training).
    pub fn new(params: Params, model: Option<TreeEnsemble>) -> Result<Self> {
        params.validate()?;
        if let Some(m) = &model {
            if m.n_features() != N_FEATURES
                || m.feature_names
                    .iter()
                    .zip(FEATURE_NAMES)
                    .any(|(a, b)| a != b)
            {
                return Err(Error::format(format!(
                    "model features {:?} are not the fall detector's {:?}",
                    m.feature_names, FEATURE_NAMES
                )));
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
                Some(model) => model.predict_proba(&f)?[1],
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

/// The candidate's features from the samples around its peak at `peak_t` (see FEATURE_NAMES).
/// `upright`: the sensor's learned upright direction; without one the pre-fall posture counts
/// as upright (pre_tilt 0, post_tilt = orientation change).
pub fn features_at(
    t: &[f64],
    acc: &[[f64; 3]],
    gyr: &[[f64; 3]],
    peak_t: f64,
    upright: Option<[f64; 3]>,
    p: &Params,
) -> [f64; N_FEATURES] {
    let am = |i: usize| norm(&acc[i]);
    let gm = |i: usize| norm(&gyr[i]);
    let w = |i: usize| weight(t, i, p.max_dt_s);
    let win = |a: f64, b: f64| span(t, peak_t + a, peak_t + b);
    let maxof =
        |f: &dyn Fn(usize) -> f64, (lo, hi): (usize, usize)| (lo..hi).map(f).fold(0.0, f64::max);

    let peak_acc = maxof(&am, win(-0.5, 0.5 + 1e-9)).min(p.acc_cap_m_s2);
    let (lo, hi) = win(-1.0, 1.0);
    let high_time: f64 = (lo..hi).filter(|&i| am(i) >= p.high_acc_m_s2).map(w).sum();
    let peak_gyr = maxof(&gm, (lo, hi));
    let rotation: f64 = (lo..hi).map(|i| gm(i) * w(i)).sum();
    let (lo, hi) = win(-1.0, 0.0);
    let min_pre = if hi > lo {
        (lo..hi).map(am).fold(f64::INFINITY, f64::min)
    } else {
        peak_acc
    };

    // One-sided CUSUM of (g − |a|): the speed gained while the body is less than fully supported.
    let (lo, hi) = win(-1.5, 0.2);
    let (mut run, mut fall_speed) = (0.0f64, 0.0f64);
    for i in lo..hi {
        run = (run + (GRAVITY_M_S2 - am(i)) * w(i)).max(0.0);
        fall_speed = fall_speed.max(run);
    }

    let pre = win(-p.pre_s, -1.0);
    let post = win(1.0, p.post_s);
    let mean_dir = |(lo, hi): (usize, usize)| {
        if hi > lo {
            mean3(t, acc, lo, hi, p.max_dt_s)
        } else {
            let i = lo.min(t.len() - 1);
            acc[i]
        }
    };
    let (pre_dir, post_dir) = (mean_dir(pre), mean_dir(post));
    let orientation_change = angle(&pre_dir, &post_dir);
    let up = upright.unwrap_or(pre_dir);
    let (pre_tilt, post_tilt) = (angle(&pre_dir, &up), angle(&post_dir, &up));
    let (post_mean, post_std) = mean_std(t, am, post.0, post.1, p.max_dt_s);
    let post_gyr = mean_std(t, gm, post.0, post.1, p.max_dt_s).0;
    let pre_std = mean_std(t, am, pre.0, pre.1, p.max_dt_s).1;
    let pre_gyr = mean_std(t, gm, pre.0, pre.1, p.max_dt_s).0;

    // Upward trigger crossings in the whole context: rhythmic (running, jumping) vs one impact.
    let (lo, hi) = win(-p.pre_s, p.post_s);
    let mut count = 0.0;
    for i in lo.max(1)..hi {
        if am(i) >= p.trigger_m_s2 && am(i - 1) < p.trigger_m_s2 {
            count += 1.0;
        }
    }
    [
        peak_acc,
        high_time,
        min_pre,
        fall_speed,
        orientation_change,
        post_std,
        post_gyr,
        peak_gyr,
        pre_std,
        rotation,
        post_mean,
        pre_gyr,
        count,
        pre_tilt,
        post_tilt,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Standing still (y up), a free fall, a clipped impact, then lying on the side (x up).
    fn fall_stream(
        rate_hz: f64,
        clip_m_s2: f64,
        lie_s: f64,
    ) -> (Vec<f64>, Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let n = ((10.0 + lie_s) * rate_hz) as usize;
        let (mut t, mut a, mut g) = (vec![], vec![], vec![]);
        for i in 0..n {
            let ti = i as f64 / rate_hz;
            let (acc, gyr) = if ti < 5.0 {
                ([0.0, GRAVITY_M_S2, 0.0], [0.0; 3])
            } else if ti < 5.5 {
                ([0.0, 2.0, 0.0], [0.0, 0.0, 3.0])
            } else if ti < 5.6 {
                ([30.0, 30.0, 0.0], [0.0, 0.0, 1.0])
            } else {
                ([GRAVITY_M_S2, 0.0, 0.0], [0.0; 3])
            };
            t.push(ti);
            a.push(acc.map(|v: f64| v.clamp(-clip_m_s2, clip_m_s2)));
            g.push(gyr);
        }
        (t, a, g)
    }

    #[test]
    fn one_candidate_with_physical_features_even_when_clipped() {
        for (rate, clip) in [(200.0, 1e9), (30.0, 1.7 * GRAVITY_M_S2)] {
            let (t, a, g) = fall_stream(rate, clip, 5.0);
            let mut d = FallDetector::new(Params::default(), None).unwrap();
            let out = d.run(&t, &a, &g).unwrap();
            assert_eq!(out.candidates.len(), 1, "rate {rate}");
            let c = &out.candidates[0];
            assert!((c.time_s - 5.5).abs() < 0.05, "{}", c.time_s);
            let f = c.features;
            assert!(
                (f[4] - std::f64::consts::FRAC_PI_2).abs() < 0.05,
                "orientation change {}",
                f[4]
            );
            assert!(f[5] < 1e-5 && f[6] < 1e-9, "post-impact stillness {f:?}");
            // 0.5 s at 2 m/s² instead of g: ≈ 3.9 m/s gained.
            assert!(
                (f[3] - 0.5 * (GRAVITY_M_S2 - 2.0)).abs() < 0.4,
                "fall speed {}",
                f[3]
            );
            assert!(out.events.is_empty(), "no model, no alarm");
        }
    }

    #[test]
    fn resume_equals_straight_run() {
        let (t, a, g) = fall_stream(100.0, 1e9, 2.0);
        let mut whole = FallDetector::new(Params::default(), None).unwrap();
        let all = whole.run(&t, &a, &g).unwrap();
        let k = 553; // splits inside the peak search
        let mut first = FallDetector::new(Params::default(), None).unwrap();
        let mut o1 = first.run(&t[..k], &a[..k], &g[..k]).unwrap();
        let saved = serde_json::to_string(first.state()).unwrap();
        let mut second = FallDetector::new(Params::default(), None).unwrap();
        second
            .set_state(serde_json::from_str(&saved).unwrap())
            .unwrap();
        let o2 = second.run(&t[k..], &a[k..], &g[k..]).unwrap();
        o1.candidates.extend(o2.candidates);
        assert_eq!(o1.candidates.len(), all.candidates.len());
        for (x, y) in o1.candidates.iter().zip(&all.candidates) {
            assert_eq!(x.time_s, y.time_s);
            assert_eq!(x.features.map(f64::to_bits), y.features.map(f64::to_bits));
        }
        assert_eq!(second.state(), whole.state());
    }

    /// Walking upright (y up, vertical bounce ±0.15 g at 2 Hz) before `fall_stream`'s fall.
    fn walk_then(
        rate_hz: f64,
        tail: (Vec<f64>, Vec<[f64; 3]>, Vec<[f64; 3]>),
    ) -> (Vec<f64>, Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let walk_s = 20.0;
        let n = (walk_s * rate_hz) as usize;
        let mut t: Vec<f64> = (0..n).map(|i| i as f64 / rate_hz).collect();
        let mut a: Vec<[f64; 3]> = t
            .iter()
            .map(|&ti| {
                [
                    0.0,
                    GRAVITY_M_S2 * (1.0 + 0.15 * (2.0 * std::f64::consts::PI * 2.0 * ti).sin()),
                    0.0,
                ]
            })
            .collect();
        let mut g = vec![[0.0; 3]; n];
        t.extend(tail.0.iter().map(|x| x + walk_s));
        a.extend(tail.1);
        g.extend(tail.2);
        (t, a, g)
    }

    #[test]
    fn upright_is_learned_from_walking() {
        let (t, a, g) = walk_then(100.0, fall_stream(100.0, 1e9, 2.0));
        let mut d = FallDetector::new(Params::default(), None).unwrap();
        let out = d.run(&t, &a, &g).unwrap();
        let u = d.state().upright.expect("walking seen");
        assert!(angle(&u, &[0.0, 1.0, 0.0]) < 0.02, "{u:?}");
        let f = out.candidates.last().unwrap().features;
        assert!(
            f[13] < 0.05 && (f[14] - std::f64::consts::FRAC_PI_2).abs() < 0.05,
            "{f:?}"
        );
    }

    fn always_fall() -> TreeEnsemble {
        TreeEnsemble {
            format: crate::analyse::model::FORMAT.into(),
            feature_names: FEATURE_NAMES.iter().map(|s| s.to_string()).collect(),
            classes: vec![0, 1],
            trees: vec![crate::analyse::model::Tree {
                feature: vec![-2],
                threshold: vec![0.0],
                left: vec![-1],
                right: vec![-1],
                value: vec![vec![0.0, 1.0]],
            }],
            metadata: serde_json::Value::Null,
        }
    }

    #[test]
    fn long_lie_after_a_fall_but_not_after_getting_up() {
        let p = Params {
            long_lie_s: 20.0,
            ..Params::default()
        };
        let (t, a, g) = fall_stream(50.0, 1e9, 30.0);
        let mut d = FallDetector::new(p.clone(), Some(always_fall())).unwrap();
        let out = d.run(&t, &a, &g).unwrap();
        let kinds: Vec<_> = out.events.iter().map(|e| (e.kind, e.time_s)).collect();
        assert_eq!(kinds.len(), 2, "{kinds:?}");
        assert_eq!(kinds[0].0, EventKind::Fall);
        assert_eq!(kinds[1].0, EventKind::LongLie);
        assert!((kinds[1].1 - (5.5 + 20.0)).abs() < 0.05, "{kinds:?}");
        // Back upright after 10 s: no long lie.
        let (t, mut a, g) = fall_stream(50.0, 1e9, 30.0);
        for (ti, ai) in t.iter().zip(a.iter_mut()) {
            if *ti > 15.0 {
                *ai = [0.0, GRAVITY_M_S2, 0.0];
            }
        }
        let mut d = FallDetector::new(p, Some(always_fall())).unwrap();
        let out = d.run(&t, &a, &g).unwrap();
        assert!(
            out.events.iter().all(|e| e.kind == EventKind::Fall),
            "{:?}",
            out.events
        );
    }

    #[test]
    fn bad_input_is_an_error() {
        let mut d = FallDetector::new(Params::default(), None).unwrap();
        assert!(d.run(&[0.0, 0.0], &[[0.0; 3]; 2], &[[0.0; 3]; 2]).is_err());
        assert!(d
            .run(&[0.0, 1.0], &[[0.0; 3]; 2], &[[0.0, 100.0, 0.0]; 2])
            .is_err());
        assert!(d.run(&[0.0], &[[0.0; 3]; 2], &[[0.0; 3]; 2]).is_err());
        assert!(FallDetector::new(
            Params {
                post_s: 0.5,
                ..Params::default()
            },
            None
        )
        .is_err());
    }
}
