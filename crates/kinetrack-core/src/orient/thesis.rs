//! The thesis attitude filter (Nelson 2005, Chapter 4 and Appendix C.3).
//!
//! Gyro integration `q ← normalize(q + ½ q ⊗ (0, ω − b) Δt)`, a snap of "down" onto the smoothed
//! accelerometer when the device is at rest, a single-pole IIR gyro bias, and double integration
//! of the gravity-free acceleration. Two variants share this one code path:
//! `Published` reproduces `process_data.m` with its faults, `Fixed` corrects them. Each deviation
//! and the frame reading of the MATLAB are explained in `docs/thesis-filter.md`.

use crate::error::{check, Error, Result};
use crate::quat::{self, Quat, Vec3};
use crate::rest;

use super::thesis_params::{Coefficients, Params, Variant};
use super::thesis_state::{Output, Outputs, State};

const UP: Vec3 = [0.0, 0.0, 1.0];
const DECAY_CACHE_SLOTS: usize = 16;

pub struct ThesisFilter {
    params: Params,
    coef: Coefficients,
    state: State,
    /// Last (Δt, accelerometer pole, bias IIR gain): Δt takes few distinct values (tick grid),
    /// so this saves two `exp` per sample. A pure function of Δt, hence not part of `State`.
    /// Poles for recent Δt values, a small direct-mapped cache: the tick gives only a few
    /// distinct Δt (≈30 Hz on a 512 Hz tick alternates 17 and 18 ticks), so two `exp` per
    /// sample become a lookup. Derived, not state: results are identical with or without it.
    decay_cache: [(f64, f64, f64); DECAY_CACHE_SLOTS],
}

impl ThesisFilter {
    pub fn new(params: Params) -> Result<ThesisFilter> {
        params.validate()?;
        let coef = Coefficients::new(&params);
        let state = initial_state(&params, &coef);
        Ok(ThesisFilter {
            params,
            coef,
            state,
            decay_cache: [(f64::NAN, 0.0, 0.0); DECAY_CACHE_SLOTS],
        })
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
        state.validate()?;
        self.state = state;
        Ok(())
    }

    /// Back to the state before the first sample.
    pub fn reset(&mut self) {
        self.state = initial_state(&self.params, &self.coef);
    }

    /// One sample (streaming). Checks the sample, then runs the same step as `run`.
    pub fn update(&mut self, time_s: f64, gyr_rad_s: &Vec3, acc_m_s2: &Vec3) -> Result<Output> {
        check::finite3("gyr_rad_s", std::slice::from_ref(gyr_rad_s))?;
        check::finite3("acc_m_s2", std::slice::from_ref(acc_m_s2))?;
        if !time_s.is_finite() {
            return Err(Error::value(format!("time_s is not finite: {time_s}")));
        }
        self.check_continues(time_s)?;
        check::gyro_units_rad_s("gyr_rad_s", std::slice::from_ref(gyr_rad_s))?;
        if self.state.samples == 0 {
            // One sample is all a stream offers for the unit check; the first one of a
            // recording is not in free fall.
            acc_units_m_s2(quat::vnorm(acc_m_s2))?;
        }
        Ok(self.step(time_s, gyr_rad_s, acc_m_s2))
    }

    /// A batch of samples; equal to calling `update` on each (bit for bit).
    pub fn run(
        &mut self,
        time_s: &[f64],
        gyr_rad_s: &[Vec3],
        acc_m_s2: &[Vec3],
    ) -> Result<Outputs> {
        let mut out = Outputs::with_capacity(time_s.len());
        self.run_into(time_s, gyr_rad_s, acc_m_s2, &mut out)?;
        Ok(out)
    }

    /// `run` appending to caller-owned buffers (no allocation once they have capacity).
    pub fn run_into(
        &mut self,
        time_s: &[f64],
        gyr_rad_s: &[Vec3],
        acc_m_s2: &[Vec3],
        out: &mut Outputs,
    ) -> Result<()> {
        check::same_len("time_s", time_s.len(), "gyr_rad_s", gyr_rad_s.len())?;
        check::same_len("time_s", time_s.len(), "acc_m_s2", acc_m_s2.len())?;
        if time_s.is_empty() {
            return Ok(());
        }
        check::finite3("gyr_rad_s", gyr_rad_s)?;
        check::finite3("acc_m_s2", acc_m_s2)?;
        if let Some(i) = time_s.iter().position(|t| !t.is_finite()) {
            return Err(Error::value(format!(
                "time_s sample {i} is not finite: {}",
                time_s[i]
            )));
        }
        check::increasing_time(time_s)?;
        self.check_continues(time_s[0])?;
        check::gyro_units_rad_s("gyr_rad_s", gyr_rad_s)?;
        acc_units_m_s2(median_norm(acc_m_s2))?;
        for i in 0..time_s.len() {
            let o = self.step(time_s[i], &gyr_rad_s[i], &acc_m_s2[i]);
            out.push(&o);
        }
        Ok(())
    }

    fn check_continues(&self, time_s: f64) -> Result<()> {
        if let Some(prev) = self.state.time_prev_s {
            if !(time_s > prev) {
                return Err(Error::time(format!(
                    "time must increase: this sample is at {time_s} s but the filter is already at {prev} s"
                )));
            }
        }
        Ok(())
    }

    /// The filter step shared by `update` and `run`; inputs already checked.
    #[inline]
    fn step(&mut self, time_s: f64, gyr: &Vec3, acc: &Vec3) -> Output {
        let dt = match self.state.time_prev_s {
            Some(prev) => time_s - prev,
            None => 0.0,
        };
        self.state.time_prev_s = Some(time_s);
        if self.state.samples < self.params.startup_samples {
            return self.startup_step(gyr, acc);
        }
        if self.state.samples == 0 && self.params.variant == Variant::Fixed {
            self.init_from_first_sample(acc);
        }
        self.state.samples += 1;
        match self.params.variant {
            Variant::Published => self.published_step(dt, gyr, acc),
            Variant::Fixed => self.fixed_step(dt, gyr, acc),
        }
    }

    /// Start-up: the device is assumed at rest; sum gyro and accelerometer (process_data.m's
    /// calibration mode). No integration happens.
    fn startup_step(&mut self, gyr: &Vec3, acc: &Vec3) -> Output {
        let s = &mut self.state;
        s.startup_gyr_sum_rad_s = quat::vadd(&s.startup_gyr_sum_rad_s, gyr);
        s.startup_acc_sum_m_s2 = quat::vadd(&s.startup_acc_sum_m_s2, acc);
        s.samples += 1;
        let inv_n = 1.0 / s.samples as f64;
        let mean_acc = quat::vscale(&s.startup_acc_sum_m_s2, inv_n);
        let fixed = self.params.variant == Variant::Fixed;
        if fixed && self.params.initial_quat.is_none() {
            s.quat = gravity_quat(&mean_acc, &s.quat);
        }
        if s.samples == self.params.startup_samples {
            s.gyr_bias_rad_s = quat::vscale(&s.startup_gyr_sum_rad_s, inv_n);
            s.acc_lpf_m_s2 = mean_acc;
            if fixed {
                s.acc_norm_ref_m_s2 = positive_or(quat::vnorm(&mean_acc), self.params.gravity_m_s2);
                s.bias_rest_s = known_bias_rest_s(&self.coef);
            }
        }
        let q = s.quat;
        Output {
            quat: q,
            gyr_bias_rad_s: s.gyr_bias_rad_s,
            rest: false,
            vel_m_s: s.vel_m_s,
            pos_m: s.pos_m,
            acc_earth_free_m_s2: match self.params.variant {
                Variant::Published => self.text_free_acc(&q, acc),
                Variant::Fixed => free(&q, acc, self.state.acc_norm_ref_m_s2),
            },
        }
    }

    fn init_from_first_sample(&mut self, acc: &Vec3) {
        let s = &mut self.state;
        s.acc_lpf_m_s2 = *acc;
        s.acc_prev_m_s2 = *acc;
        if self.params.initial_quat.is_none() {
            s.quat = gravity_quat(acc, &s.quat);
        }
    }

    /// process_data.m line by line, in kinetrack units at the boundary: the MATLAB's `g` (in g,
    /// treated as "down") is −acc / g₀; its scalar-last q is our [w,x,y,z] q.
    #[inline]
    fn published_step(&mut self, dt: f64, gyr: &Vec3, acc: &Vec3) -> Output {
        let p = &self.params;
        let c = &self.coef;
        let s = &mut self.state;
        let (ka, kb) = (p.k_accel, p.k_bias);
        // lpf_accel = g + lpf_accel*k_accel; g_lpf = lpf_accel*(1-k_accel)
        s.acc_lpf_m_s2 = lerp(&s.acc_lpf_m_s2, acc, ka);
        // w = raw - bias (old); bias IIR on every packet, moving or not.
        let w = quat::vsub(gyr, &s.gyr_bias_rad_s);
        s.gyr_bias_rad_s = lerp(&s.gyr_bias_rad_s, gyr, kb);
        s.quat = integrate(&s.quat, &w, dt);
        // Raw-sample stillness: norm(g_old - g) < .01 (in g).
        let still = quat::vnorm(&quat::vsub(&s.acc_prev_m_s2, acc)) * c.inv_gravity;
        s.acc_prev_m_s2 = *acc;
        let g_lpf = quat::vscale(&s.acc_lpf_m_s2, -c.inv_gravity);
        let norm_g = quat::vnorm(&g_lpf);
        let at_rest = rest::update(&c.rest, &mut s.rest, norm_g, still, 0.0, dt);
        let mut r_out = [0.0; 3];
        if at_rest {
            // rotz = qvrot(conj(q), [0 0 -1]'): MATLAB's built-in conj is a no-op on a real
            // vector, so this is q(−k)q* as in the text — the sensor's −z axis in the earth
            // frame, compared with the sensor-frame g_lpf.
            let rotz = quat::rotate(&s.quat, &[0.0, 0.0, -1.0]);
            let u = quat::cross(&rotz, &g_lpf);
            let nu = quat::vnorm(&u);
            let cos_theta =
                (quat::dot(&g_lpf, &rotz) / quat::vnorm(&rotz) / norm_g).clamp(-1.0, 1.0);
            // The MATLAB divides 0/0 when the vectors are parallel and q becomes NaN; skipping a
            // zero correction is the one guard added here.
            if nu > 0.0 && nu.is_finite() {
                let sh = ((1.0 - cos_theta) * 0.5).sqrt() / nu;
                let dq = [
                    ((1.0 + cos_theta) * 0.5).sqrt(),
                    u[0] * sh,
                    u[1] * sh,
                    u[2] * sh,
                ];
                s.quat = quat::mul(&dq, &s.quat);
            }
        } else {
            // vel = vel + qvrot(qconj(q), g_lpf)-[0 0 -1]*delta_t*9.81: by precedence only the
            // gravity term is scaled by Δt·9.81; the rotated g (in g) is added per sample.
            let r = quat::rotate_inv(&s.quat, &g_lpf);
            s.vel_m_s = [
                s.vel_m_s[0] + r[0],
                s.vel_m_s[1] + r[1],
                s.vel_m_s[2] + r[2] + dt * p.gravity_m_s2,
            ];
            r_out = r;
        }
        s.pos_m = quat::vadd(&s.pos_m, &quat::vscale(&s.vel_m_s, dt));
        if at_rest {
            r_out = quat::rotate_inv(&s.quat, &g_lpf);
        }
        let g0 = p.gravity_m_s2;
        Output {
            quat: s.quat,
            gyr_bias_rad_s: s.gyr_bias_rad_s,
            rest: at_rest,
            vel_m_s: s.vel_m_s,
            pos_m: s.pos_m,
            // The text's §4.2 a = q*gq − (0,0,−1)·g₀, m/s² (what the velocity line meant).
            acc_earth_free_m_s2: [r_out[0] * g0, r_out[1] * g0, (r_out[2] + 1.0) * g0],
        }
    }

    /// The corrected filter: time constants instead of per-sample poles, rest test on the
    /// smoothed signal and the gyro, bias learned only at rest, earth-frame gravity correction,
    /// zero velocity at rest.
    #[inline]
    fn fixed_step(&mut self, dt: f64, gyr: &Vec3, acc: &Vec3) -> Output {
        let (ka, iir) = self.decay(dt);
        let c = &self.coef;
        let s = &mut self.state;
        let inv_ref = 1.0 / s.acc_norm_ref_m_s2;
        let still = quat::vnorm(&quat::vsub(acc, &s.acc_lpf_m_s2)) * inv_ref;
        s.acc_lpf_m_s2 = lerp(&s.acc_lpf_m_s2, acc, ka);
        s.acc_prev_m_s2 = *acc;
        let w = quat::vsub(gyr, &s.gyr_bias_rad_s);
        s.quat = integrate(&s.quat, &w, dt);
        let norm = quat::vnorm(&s.acc_lpf_m_s2) * inv_ref;
        let at_rest = rest::update(&c.rest, &mut s.rest, norm, still, quat::vnorm(&w), dt);
        let free_acc;
        if at_rest {
            if c.ln_k_bias_per_s < 0.0 {
                // Plain mean of the rest samples until one time constant of rest has been seen
                // (so the first rest gives a usable bias at once), then the IIR.
                s.bias_rest_s = (s.bias_rest_s + dt).min(c.tau_bias_s);
                let alpha = if s.bias_rest_s > 0.0 {
                    iir.max(dt / s.bias_rest_s)
                } else {
                    iir
                };
                s.gyr_bias_rad_s = lerp(&s.gyr_bias_rad_s, gyr, 1.0 - alpha);
            }
            let up_earth = quat::rotate(&s.quat, &s.acc_lpf_m_s2);
            let dq = quat::from_two_vectors(&up_earth, &UP);
            s.quat = quat::normalize(&quat::mul(&dq, &s.quat));
            s.vel_m_s = [0.0; 3];
            free_acc = free(&s.quat, acc, s.acc_norm_ref_m_s2);
        } else {
            let a = free(&s.quat, acc, s.acc_norm_ref_m_s2);
            free_acc = a;
            let v_new = [
                s.vel_m_s[0] + a[0] * dt,
                s.vel_m_s[1] + a[1] * dt,
                s.vel_m_s[2] + a[2] * dt,
            ];
            let h = 0.5 * dt;
            s.pos_m = [
                s.pos_m[0] + (s.vel_m_s[0] + v_new[0]) * h,
                s.pos_m[1] + (s.vel_m_s[1] + v_new[1]) * h,
                s.pos_m[2] + (s.vel_m_s[2] + v_new[2]) * h,
            ];
            s.vel_m_s = v_new;
        }
        Output {
            quat: s.quat,
            gyr_bias_rad_s: s.gyr_bias_rad_s,
            rest: at_rest,
            vel_m_s: s.vel_m_s,
            pos_m: s.pos_m,
            acc_earth_free_m_s2: free_acc,
        }
    }

    /// Per-Δt poles of the fixed variant: k(Δt) = exp(Δt · ln k per s).
    #[inline]
    fn decay(&mut self, dt: f64) -> (f64, f64) {
        if dt == 0.0 {
            return (1.0, 0.0); // first sample; also keeps k_accel = 0 (ln = −∞) from 0·∞
        }
        let bits = dt.to_bits();
        let slot = ((bits ^ (bits >> 29) ^ (bits >> 43)) as usize) % DECAY_CACHE_SLOTS;
        let entry = &mut self.decay_cache[slot];
        if dt != entry.0 {
            let ka = (dt * self.coef.ln_k_accel_per_s).exp();
            let iir = 1.0 - (dt * self.coef.ln_k_bias_per_s).exp();
            *entry = (dt, ka, iir);
        }
        (entry.1, entry.2)
    }

    /// The text's §4.2 acceleration `a = q*gq − (0,0,−1)·g₀` with the MATLAB's g = −acc/g₀
    /// (what the published velocity line meant to integrate), m/s².
    fn text_free_acc(&self, q: &Quat, acc_or_lpf: &Vec3) -> Vec3 {
        let g0 = self.params.gravity_m_s2;
        let r = quat::rotate_inv(q, &quat::vscale(acc_or_lpf, -self.coef.inv_gravity));
        [r[0] * g0, r[1] * g0, (r[2] + 1.0) * g0]
    }
}

/// Batch convenience: a fresh filter over one recording.
pub fn run(
    params: Params,
    time_s: &[f64],
    gyr_rad_s: &[Vec3],
    acc_m_s2: &[Vec3],
) -> Result<Outputs> {
    ThesisFilter::new(params)?.run(time_s, gyr_rad_s, acc_m_s2)
}

fn initial_state(p: &Params, c: &Coefficients) -> State {
    let bias_known = p.initial_gyr_bias_rad_s.is_some();
    State {
        quat: p.initial_quat.unwrap_or(quat::IDENTITY),
        gyr_bias_rad_s: p.initial_gyr_bias_rad_s.unwrap_or([0.0; 3]),
        acc_lpf_m_s2: [0.0; 3],
        acc_prev_m_s2: [0.0; 3],
        vel_m_s: [0.0; 3],
        pos_m: [0.0; 3],
        rest: rest::RestState::default(),
        time_prev_s: None,
        samples: 0,
        startup_gyr_sum_rad_s: [0.0; 3],
        startup_acc_sum_m_s2: [0.0; 3],
        acc_norm_ref_m_s2: p.gravity_m_s2,
        bias_rest_s: if bias_known {
            known_bias_rest_s(c)
        } else {
            0.0
        },
    }
}

/// A bias that is already known counts as one full time constant of rest.
fn known_bias_rest_s(c: &Coefficients) -> f64 {
    if c.tau_bias_s.is_finite() {
        c.tau_bias_s
    } else {
        0.0
    }
}

/// `(1 − k)·x + k·prev`, the single-pole IIR of the thesis.
#[inline]
fn lerp(prev: &Vec3, x: &Vec3, k: f64) -> Vec3 {
    let a = 1.0 - k;
    [
        a * x[0] + k * prev[0],
        a * x[1] + k * prev[1],
        a * x[2] + k * prev[2],
    ]
}

/// `normalize(q + ½ q ⊗ (0, ω) Δt)`.
#[inline]
fn integrate(q: &Quat, w: &Vec3, dt: f64) -> Quat {
    let d = quat::mul(q, &[0.0, w[0], w[1], w[2]]);
    let h = 0.5 * dt;
    quat::normalize(&[
        q[0] + h * d[0],
        q[1] + h * d[1],
        q[2] + h * d[2],
        q[3] + h * d[3],
    ])
}

/// Gravity-free acceleration in the earth frame, m/s².
#[inline]
fn free(q: &Quat, acc: &Vec3, g_m_s2: f64) -> Vec3 {
    let a = quat::rotate(q, acc);
    [a[0], a[1], a[2] - g_m_s2]
}

fn gravity_quat(acc: &Vec3, fallback: &Quat) -> Quat {
    if quat::vnorm(acc) > 0.0 {
        quat::from_gravity(acc)
    } else {
        *fallback
    }
}

fn positive_or(v: f64, fallback: f64) -> f64 {
    if v.is_finite() && v > 0.0 {
        v
    } else {
        fallback
    }
}

/// Median |row| over at most ~4096 evenly spread rows (enough for a unit check).
fn median_norm(rows: &[Vec3]) -> f64 {
    let stride = (rows.len() / 4096).max(1);
    let mut n: Vec<f64> = rows.iter().step_by(stride).map(quat::vnorm).collect();
    let mid = n.len() / 2;
    let (_, m, _) = n.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    *m
}

/// Specific force in m/s² has a typical magnitude near 9.81; near 1 it is in g.
fn acc_units_m_s2(typical_norm: f64) -> Result<()> {
    if typical_norm < 3.0 {
        return Err(Error::value(format!(
            "acc_m_s2 has a typical magnitude of {typical_norm:.3}: this looks like units of g (or \
             gravity removed); pass specific force in m/s² (about 9.81 at rest)"
        )));
    }
    if typical_norm > 50.0 {
        return Err(Error::value(format!(
            "acc_m_s2 has a typical magnitude of {typical_norm:.3}: far above gravity (9.81 m/s²); \
             this looks like raw counts or mg; pass specific force in m/s²"
        )));
    }
    Ok(())
}

#[cfg(test)]
#[path = "thesis_tests.rs"]
mod tests;
