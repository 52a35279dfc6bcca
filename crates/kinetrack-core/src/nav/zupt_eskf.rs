//! Foot-mounted strapdown INS in an error-state Kalman filter with zero-velocity (ZUPT) and
//! zero-angular-rate (ZARU) updates during stance.
//!
//! Nominal state: position, velocity (earth ENU, m, m/s), orientation `q` (sensor→earth) and
//! gyro bias (rad/s). Error state (12): δp, δv, δθ (earth frame: `q_true = exp(δθ) ⊗ q`), δb.
//! Parameters, running state and the per-sample record the smoother needs are separate; the
//! state serialises, and resuming from it equals running straight through.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::nav::checks;
use crate::orient::kf_math::{self as km, M9, N, V9};
use crate::quat::{self, Quat, Vec3};
use crate::GRAVITY_M_S2;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EskfParams {
    /// Accelerometer white-noise density, m/s²/√Hz.
    pub acc_noise_m_s2: f64,
    /// Gyroscope white-noise density, rad/s/√Hz.
    pub gyr_noise_rad_s: f64,
    /// Gyro-bias random walk, rad/s/√s.
    pub gyr_bias_walk_rad_s: f64,
    /// Standard deviation of the foot's velocity during detected stance, m/s.
    pub zupt_sigma_m_s: f64,
    /// Standard deviation of the true angular rate when the sensor is still, rad/s.
    pub zaru_sigma_rad_s: f64,
    /// Initial tilt uncertainty, rad.
    pub init_tilt_sigma_rad: f64,
    /// Initial gyro-bias uncertainty, rad/s (a calibrated modern gyro: ~0.1 °/s).
    pub init_bias_sigma_rad_s: f64,
    /// Level walking: each stance's height equals the previous stance's within this, m
    /// (0 = off; stairs and slopes need it off).
    pub level_sigma_m: f64,
}

impl Default for EskfParams {
    fn default() -> Self {
        EskfParams {
            acc_noise_m_s2: 0.2,
            gyr_noise_rad_s: 0.005,
            gyr_bias_walk_rad_s: 1e-5,
            zupt_sigma_m_s: 0.01,
            zaru_sigma_rad_s: 0.01,
            init_tilt_sigma_rad: 0.02,
            init_bias_sigma_rad_s: 0.002,
            level_sigma_m: 0.0,
        }
    }
}

impl EskfParams {
    pub fn validate(&self) -> Result<()> {
        checks::positive("acc_noise_m_s2", self.acc_noise_m_s2)?;
        checks::positive("gyr_noise_rad_s", self.gyr_noise_rad_s)?;
        checks::positive("gyr_bias_walk_rad_s", self.gyr_bias_walk_rad_s)?;
        checks::positive("zupt_sigma_m_s", self.zupt_sigma_m_s)?;
        checks::positive("zaru_sigma_rad_s", self.zaru_sigma_rad_s)?;
        checks::positive("init_tilt_sigma_rad", self.init_tilt_sigma_rad)?;
        checks::positive("init_bias_sigma_rad_s", self.init_bias_sigma_rad_s)?;
        if !(self.level_sigma_m >= 0.0) || !self.level_sigma_m.is_finite() {
            return Err(Error::value(format!(
                "level_sigma_m must be ≥ 0 (0 = off); got {}",
                self.level_sigma_m
            )));
        }
        Ok(())
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EskfState {
    pub time_s: Option<f64>,
    pub pos_m: Vec3,
    pub vel_m_s: Vec3,
    pub quat: Quat,
    pub gyr_bias_rad_s: Vec3,
    pub cov: Vec<Vec<f64>>,
    /// Height of the last stance (level walking), and whether the previous sample was stance.
    pub level_z_m: Option<f64>,
    pub in_stance: bool,
    /// The previous sample's (gyro, specific force): each interval uses their mean with this one.
    pub prev_imu: Option<(Vec3, Vec3)>,
}

/// What the RTS smoother needs from one filter step k → k+1.
#[derive(Debug, Clone)]
pub struct StepRecord {
    /// Posterior covariance at the start of the step.
    pub p_post: M9,
    /// Transition matrix of the step.
    pub f: M9,
    /// Prior covariance at the end of the step.
    pub p_prior: M9,
    /// Correction injected into the nominal state at the end of the step.
    pub dx: V9,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Output {
    pub pos_m: Vec3,
    pub vel_m_s: Vec3,
    pub quat: Quat,
    pub gyr_bias_rad_s: Vec3,
}

pub struct ZuptEskf {
    params: EskfParams,
    time_s: Option<f64>,
    pos: Vec3,
    vel: Vec3,
    q: Quat,
    bias: Vec3,
    p: M9,
    level_z: Option<f64>,
    in_stance: bool,
    prev_imu: Option<(Vec3, Vec3)>,
}

const IP: usize = 0;
const IV: usize = 3;
const IT: usize = 6;
const IB: usize = 9;

impl ZuptEskf {
    /// A filter at the origin, at rest, levelled from `acc_m_s2` (mean specific force of a still
    /// start), heading zero, gyro bias `gyr_bias_rad_s`.
    pub fn new(params: EskfParams, acc_m_s2: &Vec3, gyr_bias_rad_s: &Vec3) -> Result<Self> {
        params.validate()?;
        let n = quat::vnorm(acc_m_s2);
        if !(n > 0.5 * GRAVITY_M_S2 && n < 1.5 * GRAVITY_M_S2) {
            return Err(Error::value(format!(
                "initial specific force {acc_m_s2:?} (|f| = {n:.2} m/s²) is not gravity: the trial \
                 must start with the sensor still"
            )));
        }
        let mut p = km::ZERO;
        let tilt = params.init_tilt_sigma_rad.powi(2);
        p[IT][IT] = tilt;
        p[IT + 1][IT + 1] = tilt;
        // Heading is arbitrary without a magnetometer; a small variance keeps it from absorbing
        // corrections it cannot observe.
        p[IT + 2][IT + 2] = 1e-6;
        for j in 0..3 {
            p[IV + j][IV + j] = 1e-4;
            p[IB + j][IB + j] = params.init_bias_sigma_rad_s.powi(2);
        }
        Ok(ZuptEskf {
            params,
            time_s: None,
            pos: [0.0; 3],
            vel: [0.0; 3],
            q: quat::from_gravity(acc_m_s2),
            bias: *gyr_bias_rad_s,
            p,
            level_z: None,
            in_stance: false,
            prev_imu: None,
        })
    }

    pub fn params(&self) -> &EskfParams {
        &self.params
    }

    pub fn state(&self) -> EskfState {
        EskfState {
            time_s: self.time_s,
            pos_m: self.pos,
            vel_m_s: self.vel,
            quat: self.q,
            gyr_bias_rad_s: self.bias,
            cov: self.p.iter().map(|r| r.to_vec()).collect(),
            level_z_m: self.level_z,
            in_stance: self.in_stance,
            prev_imu: self.prev_imu,
        }
    }

    pub fn set_state(&mut self, s: &EskfState) -> Result<()> {
        if s.cov.len() != N || s.cov.iter().any(|r| r.len() != N) {
            return Err(Error::state(format!("state covariance must be {N}×{N}")));
        }
        for (i, r) in s.cov.iter().enumerate() {
            self.p[i].copy_from_slice(r);
        }
        self.time_s = s.time_s;
        self.pos = s.pos_m;
        self.vel = s.vel_m_s;
        // A saved attitude is unit to rounding; renormalising it would change its last bits and
        // make the resumed run differ from the straight one. Only a state that is not unit is
        // normalised.
        let n = quat::vnorm(&[s.quat[1], s.quat[2], s.quat[3]]).hypot(s.quat[0]);
        self.q = if (n - 1.0).abs() < 1e-12 {
            s.quat
        } else {
            quat::normalize(&s.quat)
        };
        self.bias = s.gyr_bias_rad_s;
        self.level_z = s.level_z_m;
        self.in_stance = s.in_stance;
        self.prev_imu = s.prev_imu;
        Ok(())
    }

    fn output(&self) -> Output {
        Output {
            pos_m: self.pos,
            vel_m_s: self.vel,
            quat: self.q,
            gyr_bias_rad_s: self.bias,
        }
    }

    /// One sample. The first sample only sets the clock. Returns the state after the sample and,
    /// from the second sample on, the step record for the smoother.
    pub fn update(
        &mut self,
        time_s: f64,
        gyr: &Vec3,
        acc: &Vec3,
        stance: bool,
        still: bool,
    ) -> Result<(Output, Option<StepRecord>)> {
        let dt = match self.time_s {
            None => {
                self.time_s = Some(time_s);
                self.prev_imu = Some((*gyr, *acc));
                return Ok((self.output(), None));
            }
            Some(t0) => time_s - t0,
        };
        if !(dt > 0.0) || !dt.is_finite() {
            return Err(Error::time(format!(
                "time must increase: {time_s} s after {} s",
                self.time_s.unwrap_or(f64::NAN)
            )));
        }
        self.time_s = Some(time_s);
        let p_post = self.p;
        // Samples are instants: over the interval the rate and force are their trapezoid means.
        let (g_mean, a_mean) = match self.prev_imu {
            Some((g0, a0)) => (
                [
                    0.5 * (g0[0] + gyr[0]),
                    0.5 * (g0[1] + gyr[1]),
                    0.5 * (g0[2] + gyr[2]),
                ],
                [
                    0.5 * (a0[0] + acc[0]),
                    0.5 * (a0[1] + acc[1]),
                    0.5 * (a0[2] + acc[2]),
                ],
            ),
            None => (*gyr, *acc),
        };
        self.prev_imu = Some((*gyr, *acc));
        let f = self.predict(dt, &g_mean, &a_mean);
        let p_prior = self.p;
        let mut dx = [0.0; N];
        if stance {
            let rv = self.params.zupt_sigma_m_s.powi(2);
            for j in 0..3 {
                km::scalar_update(&mut self.p, &mut dx, IV + j, -self.vel[j], rv);
            }
            if self.params.level_sigma_m > 0.0 {
                // Stance heights: the first of each stance is compared with the previous one's.
                if let (Some(z), _) = (self.level_z, self.in_stance) {
                    let r = self.params.level_sigma_m.powi(2);
                    km::scalar_update(&mut self.p, &mut dx, IP + 2, z - self.pos[2], r);
                }
            }
            if still {
                let rw = self.params.zaru_sigma_rad_s.powi(2);
                for j in 0..3 {
                    km::scalar_update(&mut self.p, &mut dx, IB + j, gyr[j] - self.bias[j], rw);
                }
            }
            km::symmetrize(&mut self.p);
            self.inject(&dx);
            if !self.in_stance || self.level_z.is_none() {
                self.level_z = Some(self.pos[2]);
            }
        }
        self.in_stance = stance;
        Ok((
            self.output(),
            Some(StepRecord {
                p_post,
                f,
                p_prior,
                dx,
            }),
        ))
    }

    /// Strapdown propagation of the nominal state and of the error covariance; returns F.
    fn predict(&mut self, dt: f64, gyr: &Vec3, acc: &Vec3) -> M9 {
        let w = quat::vsub(gyr, &self.bias);
        // The specific force is rotated with the orientation at mid-interval (second order in dt).
        let q_mid = quat::mul(&self.q, &quat::from_rotvec(&quat::vscale(&w, 0.5 * dt)));
        let r = km::rot_matrix(&q_mid);
        let mut a = quat::rotate(&q_mid, acc);
        let sk = km::skew(&a);
        a[2] -= GRAVITY_M_S2;
        for j in 0..3 {
            self.pos[j] += self.vel[j] * dt + 0.5 * a[j] * dt * dt;
            self.vel[j] += a[j] * dt;
        }
        self.q = quat::normalize(&quat::mul(
            &self.q,
            &quat::from_rotvec(&quat::vscale(&w, dt)),
        ));
        let mut f = km::identity();
        for i in 0..3 {
            f[IP + i][IV + i] = dt;
            for j in 0..3 {
                f[IV + i][IT + j] = -sk[i][j] * dt;
                f[IT + i][IB + j] = -r[i][j] * dt;
            }
        }
        let mut pf = sandwich(&f, &self.p);
        let qa = self.params.acc_noise_m_s2.powi(2) * dt;
        let qg = self.params.gyr_noise_rad_s.powi(2) * dt;
        let qb = self.params.gyr_bias_walk_rad_s.powi(2) * dt;
        for j in 0..3 {
            pf[IV + j][IV + j] += qa;
            pf[IT + j][IT + j] += qg;
            pf[IB + j][IB + j] += qb;
        }
        self.p = pf;
        f
    }

    fn inject(&mut self, dx: &V9) {
        for j in 0..3 {
            self.pos[j] += dx[IP + j];
            self.vel[j] += dx[IV + j];
            self.bias[j] += dx[IB + j];
        }
        let dth = [dx[IT], dx[IT + 1], dx[IT + 2]];
        self.q = quat::normalize(&quat::mul(&quat::from_rotvec(&dth), &self.q));
    }
}

/// `F P Fᵀ` for a transition `I + D` with a sparse `D`: `M = P + D P`, then `M + M Dᵀ`
/// (≈ 4× fewer operations than two dense products).
fn sandwich(f: &M9, p: &M9) -> M9 {
    let mut nz: Vec<(usize, usize, f64)> = Vec::with_capacity(32);
    for i in 0..N {
        for j in 0..N {
            let d = f[i][j] - if i == j { 1.0 } else { 0.0 };
            if d != 0.0 {
                nz.push((i, j, d));
            }
        }
    }
    let mut m = *p;
    for &(i, j, d) in &nz {
        for c in 0..N {
            m[i][c] += d * p[j][c];
        }
    }
    let mut out = m;
    for &(i, j, d) in &nz {
        // (M Dᵀ)[r][i] = Σ_j M[r][j] D[i][j]
        for r in 0..N {
            out[r][i] += m[r][j] * d;
        }
    }
    out
}

/// Apply an error-state correction to one nominal output (used by the smoother).
pub fn corrected(o: &Output, e: &V9) -> Output {
    let mut out = *o;
    for j in 0..3 {
        out.pos_m[j] += e[IP + j];
        out.vel_m_s[j] += e[IV + j];
        out.gyr_bias_rad_s[j] += e[IB + j];
    }
    out.quat = quat::normalize(&quat::mul(
        &quat::from_rotvec(&[e[IT], e[IT + 1], e[IT + 2]]),
        &o.quat,
    ));
    out
}
