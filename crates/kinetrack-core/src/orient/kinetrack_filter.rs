//! kinetrack's causal six-axis orientation filter: an error-state Kalman filter on
//! (earth-frame orientation error, gyro bias, velocity).
//!
//! Why a velocity state: during motion the accelerometer measures gravity plus the sensor's
//! linear acceleration. Rotated to the earth frame by the gyro-propagated orientation and
//! integrated, the linear part becomes a velocity, which for a body-worn or hand-held sensor
//! stays bounded; a tilt error instead makes this velocity grow by g·sin(error) per second.
//! A weak "velocity is bounded" pseudo-measurement therefore observes tilt without being pulled
//! by translation, tapping or vibration (they integrate to little velocity), and the filter's
//! covariance decides the correction gain rather than a fixed time constant. Gyro bias enters as
//! tilt drift, so it is estimated in motion too; at rest a zero-velocity and a zero-rate
//! measurement pin tilt and bias.
//!
//! Cost: the gyro strapdown and the earth-frame accelerometer integration run per sample; the
//! 9-state covariance is propagated and updated once per block of `kf_period_s` (preintegrated
//! over the block), which keeps the per-sample cost near a plain complementary filter's.

use super::input_checks;
use super::kf_math::{self as km, V9};
use super::rest_detector::RestState;
use crate::error::{Error, Result};
use crate::quat::{self, Quat, Vec3};
use crate::GRAVITY_M_S2;

use super::kinetrack_params::{Coefficients, Params};
use super::kinetrack_state::{Block, Outputs, State, StepRecord};

#[derive(Debug, Clone)]
pub struct KinetrackFilter {
    params: Params,
    coef: Coefficients,
    state: State,
}

impl KinetrackFilter {
    pub fn new(params: Params) -> Result<Self> {
        let coef = Coefficients::new(&params)?;
        let state = Self::initial_state(&params);
        Ok(KinetrackFilter {
            params,
            coef,
            state,
        })
    }

    fn initial_state(p: &Params) -> State {
        let mut cov = km::ZERO;
        // Heading is defined by the first sample (zero variance); it grows with gyro noise.
        cov[0][0] = p.tilt_init_rad.powi(2);
        cov[1][1] = p.tilt_init_rad.powi(2);
        for i in 3..6 {
            cov[i][i] = p.bias_init_rad_s.powi(2);
        }
        for i in 6..9 {
            cov[i][i] = p.velocity_bound_m_s.powi(2);
        }
        // Without a lever arm its states are decoupled from everything; a unit variance keeps the
        // covariance invertible for the smoother.
        let lever_var = if p.lever_arm_init_m > 0.0 {
            p.lever_arm_init_m.powi(2)
        } else {
            1.0
        };
        for i in 9..12 {
            cov[i][i] = lever_var;
        }
        let std0 = (cov[0][0] + cov[1][1]).sqrt();
        State {
            quat: quat::IDENTITY,
            gyr_bias_rad_s: [0.0; 3],
            velocity_m_s: [0.0; 3],
            lever_arm_m: [0.0; 3],
            cov,
            block: Block::default(),
            rest: RestState::default(),
            at_rest: false,
            initialised: false,
            last_time_s: None,
            rate_rad_s: [0.0; 3],
            inclination_std_rad: std0,
        }
    }

    pub fn params(&self) -> &Params {
        &self.params
    }
    pub fn coefficients(&self) -> &Coefficients {
        &self.coef
    }
    pub fn state(&self) -> &State {
        &self.state
    }
    pub fn set_state(&mut self, state: State) -> Result<()> {
        let ok = state.quat.iter().all(|v| v.is_finite())
            && (quat::norm(&state.quat) - 1.0).abs() < 1e-6
            && state.cov.iter().all(|r| r.iter().all(|v| v.is_finite()))
            && state.gyr_bias_rad_s.iter().all(|v| v.is_finite());
        if !ok {
            return Err(Error::state(
                "filter state has a non-unit quaternion or non-finite values",
            ));
        }
        self.state = state;
        Ok(())
    }
    pub fn reset(&mut self) {
        self.state = Self::initial_state(&self.params);
    }
    /// Orientation at the latest sample's time (advanced over `latency_s`).
    pub fn quat(&self) -> Quat {
        advance(
            &self.state.quat,
            &self.state.rate_rad_s,
            self.params.latency_s,
        )
    }
    pub fn gyr_bias_rad_s(&self) -> Vec3 {
        self.state.gyr_bias_rad_s
    }
    pub fn at_rest(&self) -> bool {
        self.state.at_rest
    }
    /// Standard deviation of the tilt error (both horizontal axes combined), rad, as of the
    /// latest Kalman step.
    pub fn inclination_std_rad(&self) -> f64 {
        self.state.inclination_std_rad
    }

    /// One sample: `dt_s` is the time since the previous sample (ignored for the first).
    pub fn update(&mut self, dt_s: f64, gyr_rad_s: &Vec3, acc_m_s2: &Vec3) -> Result<()> {
        input_checks::step(dt_s, gyr_rad_s, acc_m_s2)?;
        self.step(dt_s, gyr_rad_s, acc_m_s2, usize::MAX, None);
        Ok(())
    }

    /// Batch over samples with host times; per-sample steps come from the times.
    pub fn run(
        &mut self,
        time_s: &[f64],
        gyr_rad_s: &[Vec3],
        acc_m_s2: &[Vec3],
    ) -> Result<Outputs> {
        self.run_recording(time_s, gyr_rad_s, acc_m_s2, None)
    }

    pub(crate) fn run_recording(
        &mut self,
        time_s: &[f64],
        gyr_rad_s: &[Vec3],
        acc_m_s2: &[Vec3],
        mut record: Option<&mut Vec<StepRecord>>,
    ) -> Result<Outputs> {
        input_checks::batch(time_s, gyr_rad_s, acc_m_s2)?;
        if let (Some(t_last), Some(t0)) = (self.state.last_time_s, time_s.first()) {
            if !(*t0 > t_last) {
                return Err(Error::time(format!(
                    "time_s starts at {t0} s, not after the last sample seen ({t_last} s)"
                )));
            }
        }
        let n = time_s.len();
        let mut out = Outputs::with_capacity(n);
        let mut t_prev = self.state.last_time_s;
        for k in 0..n {
            let dt = match t_prev {
                Some(tp) => time_s[k] - tp,
                None => 0.0,
            };
            t_prev = Some(time_s[k]);
            self.step(dt, &gyr_rad_s[k], &acc_m_s2[k], k, record.as_deref_mut());
            out.quat.push(self.quat());
            out.gyr_bias_rad_s.push(self.state.gyr_bias_rad_s);
            out.rest.push(self.state.at_rest);
            out.inclination_std_rad.push(self.inclination_std_rad());
        }
        self.state.last_time_s = t_prev;
        Ok(out)
    }

    #[inline]
    fn step(
        &mut self,
        dt: f64,
        gyr: &Vec3,
        acc: &Vec3,
        k: usize,
        record: Option<&mut Vec<StepRecord>>,
    ) {
        let p = &self.params;
        let s = &mut self.state;
        if !s.initialised {
            s.quat = if quat::vnorm(acc) > 0.0 {
                quat::from_gravity(acc)
            } else {
                quat::IDENTITY
            };
            s.initialised = true;
            s.block = Block {
                quat_start: s.quat,
                ..Block::default()
            };
            let w = quat::vsub(gyr, &s.gyr_bias_rad_s);
            s.rest.update(&p.rest, 0.0, &w, acc);
            return;
        }
        if dt <= 0.0 {
            return;
        }
        if p.max_gap_s > 0.0 && dt > p.max_gap_s {
            self.restart_after_gap(gyr, acc);
            return;
        }
        let w = quat::vsub(gyr, &s.gyr_bias_rad_s);
        s.rate_rad_s = w;
        // Strapdown: second-order small-angle quaternion of the increment.
        let th = [w[0] * dt, w[1] * dt, w[2] * dt];
        let th2 = th[0] * th[0] + th[1] * th[1] + th[2] * th[2];
        s.block.angle_rad += th2.sqrt();
        let dq = [1.0 - th2 / 8.0, 0.5 * th[0], 0.5 * th[1], 0.5 * th[2]];
        let q = quat::mul(&s.quat, &dq);
        // One Newton step of 1/√|q|² (no sqrt, no division): |q|² stays within ~θ⁴ of 1, so
        // this keeps the output unit to rounding; the Kalman step normalises exactly.
        let nk = 1.5 - 0.5 * (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
        s.quat = [q[0] * nk, q[1] * nk, q[2] * nk, q[3] * nk];

        let f = quat::rotate(&s.quat, acc);
        let b = &mut s.block;
        b.duration_s += dt;
        b.samples += 1;
        for i in 0..3 {
            b.force_int[i] += f[i] * dt;
        }
        s.velocity_m_s[0] += f[0] * dt;
        s.velocity_m_s[1] += f[1] * dt;
        s.velocity_m_s[2] += (f[2] - GRAVITY_M_S2) * dt;

        // (f64::MAX means no range; the test is then skipped.)
        if p.acc_range_m_s2 < f64::MAX && acc.iter().any(|a| a.abs() >= p.acc_range_m_s2) {
            // The unseen part of a clipped acceleration: assume up to about 1 g.
            b.sat_acc_var += (GRAVITY_M_S2 * dt).powi(2);
        }
        if p.gyr_range_rad_s < f64::MAX && gyr.iter().any(|g| g.abs() >= p.gyr_range_rad_s) {
            // The rate beyond the range is unknown; assume it is up to about the range again.
            b.sat_gyr_rad += p.gyr_range_rad_s * dt;
        }

        s.at_rest = s.rest.update(&p.rest, dt, &w, acc);
        if s.at_rest {
            b.rest_samples += 1;
            for i in 0..3 {
                b.gyr_rest_sum[i] += gyr[i];
            }
        }
        if b.duration_s >= p.kf_period_s * (1.0 - 1e-9) {
            self.kalman_step(k, record);
        }
    }

    /// After a gap: tilt from this sample's accelerometer with the heading kept, velocity and
    /// lever arm as at the start, their covariance re-opened; the gyro bias (slow) and its
    /// covariance are kept. The partial block before the gap is dropped.
    fn restart_after_gap(&mut self, gyr: &Vec3, acc: &Vec3) {
        let p = &self.params;
        let fresh = Self::initial_state(p);
        let s = &mut self.state;
        if quat::vnorm(acc) > 0.0 {
            let tilt = quat::from_gravity(acc);
            let heading = |q: &Quat| {
                let x = quat::rotate(q, &[1.0, 0.0, 0.0]);
                x[1].atan2(x[0])
            };
            let turn = quat::from_axis_angle(&[0.0, 0.0, 1.0], heading(&s.quat) - heading(&tilt));
            s.quat = quat::normalize(&quat::mul(&turn, &tilt));
        }
        let mut cov = fresh.cov;
        for i in 3..6 {
            for j in 3..6 {
                cov[i][j] = s.cov[i][j];
            }
        }
        s.cov = cov;
        s.velocity_m_s = fresh.velocity_m_s;
        s.lever_arm_m = fresh.lever_arm_m;
        s.block = Block {
            quat_start: s.quat,
            ..Block::default()
        };
        s.rest = fresh.rest;
        s.rate_rad_s = [0.0; 3];
        s.inclination_std_rad = fresh.inclination_std_rad;
        let w = quat::vsub(gyr, &s.gyr_bias_rad_s);
        s.at_rest = s.rest.update(&p.rest, 0.0, &w, acc);
    }

    fn kalman_step(&mut self, k: usize, record: Option<&mut Vec<StepRecord>>) {
        let c = self.coef;
        let s = &mut self.state;
        let b = s.block;
        let t = b.duration_s;
        let p_leak = self.params.velocity_leak_s;

        // Transition over the block: δθ' = δθ − J δb;  δv' = δv − [F]× δθ + ½ [F]× J δb.
        let r0 = km::rot_matrix(&b.quat_start);
        let r1 = km::rot_matrix(&s.quat);
        let fx = km::skew(&b.force_int);
        let mut phi = km::identity();
        let mut j = [[0.0; 3]; 3];
        for a in 0..3 {
            for e in 0..3 {
                j[a][e] = 0.5 * t * (r0[a][e] + r1[a][e]);
                phi[a][3 + e] = -j[a][e];
                phi[6 + a][e] = -fx[a][e];
            }
        }
        for a in 0..3 {
            for e in 0..3 {
                let mut sum = 0.0;
                for m in 0..3 {
                    sum += fx[a][m] * j[m][e];
                }
                phi[6 + a][3 + e] = 0.5 * sum;
            }
        }
        if p_leak > 0.0 {
            let decay = (-t / p_leak).exp();
            for row in phi.iter_mut().skip(6) {
                for x in row.iter_mut() {
                    *x *= decay;
                }
            }
            for i in 0..3 {
                s.velocity_m_s[i] *= decay;
            }
        }
        // Φ P Φᵀ = Φ (Φ P)ᵀ for symmetric P: both products skip Φ's many zeros.
        let mut pp = km::mul(&phi, &km::transpose(&km::mul(&phi, &s.cov)));
        // Gyro noise enters the orientation error in the earth frame; isotropic, so no rotation.
        let sat_var = b.sat_gyr_rad * b.sat_gyr_rad;
        let qg = c.q_gyr * t + sat_var + (self.params.gyr_scale_error * b.angle_rad).powi(2);
        // An orientation error during the block also put gravity into the integrated velocity.
        let qa = c.q_acc * t + b.sat_acc_var + GRAVITY_M_S2 * GRAVITY_M_S2 * sat_var * t * t / 3.0;
        for i in 0..3 {
            pp[i][i] += qg;
            pp[3 + i][3 + i] += c.q_bias * t;
            pp[6 + i][6 + i] += qa;
            if self.params.lever_arm_init_m > 0.0 {
                pp[9 + i][9 + i] += self.params.lever_arm_walk_m_sqrt_s.powi(2) * t;
            }
        }
        km::symmetrize(&mut pp);
        let (q_pred, b_pred, v_pred, r_pred) =
            (s.quat, s.gyr_bias_rad_s, s.velocity_m_s, s.lever_arm_m);

        let mut dx: V9 = [0.0; km::N];
        let rest_block = b.rest_samples > 0 && b.rest_samples == b.samples;
        let mut pf = pp;
        if rest_block {
            for i in 0..3 {
                km::scalar_update(&mut pf, &mut dx, 6 + i, -s.velocity_m_s[i], c.r_rest_v);
            }
            let n = b.rest_samples as f64;
            let r = c.r_rest_gyr_times_t / t;
            for i in 0..3 {
                let y = b.gyr_rest_sum[i] / n - s.gyr_bias_rad_s[i];
                km::scalar_update(&mut pf, &mut dx, 3 + i, y, r);
            }
        } else {
            let r = c.r_v_times_t / t;
            if self.params.lever_arm_init_m > 0.0 {
                // Pivot velocity u = v − R (ω × r) ≈ 0. Linearised:
                // δu = δv + [w]× δθ − R [r]× δb − R [ω]× δr, with w = R (ω × r).
                let rm = km::rot_matrix(&s.quat);
                let om = s.rate_rad_s;
                let wr = quat::cross(&om, &s.lever_arm_m);
                let w = quat::rotate(&s.quat, &wr);
                let wx = km::skew(&w);
                let rx = km::skew(&s.lever_arm_m);
                let ox = km::skew(&om);
                for i in 0..3 {
                    let mut h: V9 = [0.0; km::N];
                    h[6 + i] = 1.0;
                    for j in 0..3 {
                        h[j] = wx[i][j];
                        let (mut a_rb, mut a_ro) = (0.0, 0.0);
                        for m in 0..3 {
                            a_rb += rm[i][m] * rx[m][j];
                            a_ro += rm[i][m] * ox[m][j];
                        }
                        h[3 + j] = -a_rb;
                        h[9 + j] = -a_ro;
                    }
                    km::row_update(&mut pf, &mut dx, &h, -(s.velocity_m_s[i] - w[i]), r);
                }
            } else {
                for i in 0..3 {
                    km::scalar_update(&mut pf, &mut dx, 6 + i, -s.velocity_m_s[i], r);
                }
            }
        }
        km::symmetrize(&mut pf);

        // Inject the error: earth-frame rotation on the left.
        let dq = quat::from_rotvec(&[dx[0], dx[1], dx[2]]);
        s.quat = quat::normalize(&quat::mul(&dq, &s.quat));
        for i in 0..3 {
            s.gyr_bias_rad_s[i] += dx[3 + i];
            s.velocity_m_s[i] += dx[6 + i];
            s.lever_arm_m[i] += dx[9 + i];
        }
        s.inclination_std_rad = (pf[0][0] + pf[1][1]).max(0.0).sqrt();
        s.cov = pf;
        if let Some(rec) = record {
            rec.push(StepRecord {
                sample: k,
                phi,
                quat_pred: q_pred,
                bias_pred: b_pred,
                vel_pred: v_pred,
                lever_pred: r_pred,
                cov_pred: pp,
                quat_filt: s.quat,
                bias_filt: s.gyr_bias_rad_s,
                vel_filt: s.velocity_m_s,
                lever_filt: s.lever_arm_m,
                cov_filt: pf,
            });
        }
        s.block = Block {
            quat_start: s.quat,
            ..Block::default()
        };
    }
}

/// `q` turned further by `rate · dt` (sensor frame), for latency compensation.
#[inline]
pub fn advance(q: &Quat, rate_rad_s: &Vec3, dt_s: f64) -> Quat {
    if dt_s == 0.0 {
        return *q;
    }
    let th = [
        rate_rad_s[0] * dt_s,
        rate_rad_s[1] * dt_s,
        rate_rad_s[2] * dt_s,
    ];
    let th2 = th[0] * th[0] + th[1] * th[1] + th[2] * th[2];
    quat::normalize(&quat::mul(
        q,
        &[1.0 - th2 / 8.0, 0.5 * th[0], 0.5 * th[1], 0.5 * th[2]],
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn motion(n: usize) -> (Vec<f64>, Vec<Vec3>, Vec<Vec3>) {
        let t: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
        let g: Vec<Vec3> = t
            .iter()
            .map(|&x| [0.5 * (1.1 * x).sin() + 0.01, 0.4 * (0.7 * x).cos(), 0.02])
            .collect();
        let a: Vec<Vec3> = t
            .iter()
            .map(|&x| [0.3 * (0.9 * x).sin(), 0.2, GRAVITY_M_S2])
            .collect();
        (t, g, a)
    }

    #[test]
    fn resume_from_serialised_state_equals_continuous_run() {
        let (t, g, a) = motion(2000);
        let mut whole = KinetrackFilter::new(Params::default()).unwrap();
        let all = whole.run(&t, &g, &a).unwrap();
        let mut first = KinetrackFilter::new(Params::default()).unwrap();
        let part1 = first.run(&t[..777], &g[..777], &a[..777]).unwrap();
        let json = serde_json::to_string(first.state()).unwrap();
        let mut second = KinetrackFilter::new(Params::default()).unwrap();
        second
            .set_state(serde_json::from_str(&json).unwrap())
            .unwrap();
        let part2 = second.run(&t[777..], &g[777..], &a[777..]).unwrap();
        let joined: Vec<Quat> = part1
            .quat
            .iter()
            .chain(part2.quat.iter())
            .copied()
            .collect();
        assert_eq!(joined, all.quat);
        assert_eq!(second.state(), whole.state());
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let (t, g, mut a) = motion(10);
        let mut f = KinetrackFilter::new(Params::default()).unwrap();
        a[3][1] = f64::NAN;
        assert_eq!(f.run(&t, &g, &a).unwrap_err().kind, crate::ErrorKind::Value);
        let (t, g, a) = motion(10);
        assert_eq!(
            f.run(&t[..9], &g, &a).unwrap_err().kind,
            crate::ErrorKind::Shape
        );
        let back: Vec<f64> = t.iter().rev().copied().collect();
        assert_eq!(
            f.run(&back, &g, &a).unwrap_err().kind,
            crate::ErrorKind::Time
        );
        assert!(KinetrackFilter::new(Params {
            velocity_bound_m_s: 0.0,
            ..Params::default()
        })
        .is_err());
    }
}
