//! What the classic baseline filters (Mahony, Madgwick) share: levelling on the first sample,
//! and the batch loop over their per-sample steps (resuming after the last time seen).

use super::input_checks;
use super::kinetrack_state::Outputs;
use crate::error::{Error, Result};
use crate::quat::{self, Quat, Vec3};

/// A filter that advances sample by sample.
pub(crate) trait Stepper {
    /// One sample after a step of `dt_s` (0 for the first sample).
    fn step(&mut self, dt_s: f64, gyr: &Vec3, acc: &Vec3);
    /// The time of the last sample a batch ran over (kept in the filter's state).
    fn last_time_s(&mut self) -> &mut Option<f64>;
    fn current_quat(&self) -> Quat;
    fn current_gyr_bias_rad_s(&self) -> Vec3;
}

/// The first sample levels the orientation on gravity (when the accelerometer reads anything);
/// returns true when this sample was that first one.
pub(crate) fn level_on_first(initialised: &mut bool, q: &mut Quat, acc: &Vec3) -> bool {
    if *initialised {
        return false;
    }
    if quat::vnorm(acc) > 0.0 {
        *q = quat::from_gravity(acc);
    }
    *initialised = true;
    true
}

/// A batch: time (N,) s, gyro (N,3) rad/s, specific force (N,3) m/s², continuing after the
/// last batch (its first time must come after the last one seen). No rest detection: `rest`
/// is false and the inclination uncertainty NaN.
pub(crate) fn run<F: Stepper>(
    f: &mut F,
    time_s: &[f64],
    gyr: &[Vec3],
    acc: &[Vec3],
) -> Result<Outputs> {
    input_checks::batch(time_s, gyr, acc)?;
    let mut out = Outputs::with_capacity(time_s.len());
    let mut tp = *f.last_time_s();
    if let (Some(t_last), Some(t0)) = (tp, time_s.first()) {
        if !(*t0 > t_last) {
            return Err(Error::time(format!(
                "time_s starts at {t0} s, not after {t_last} s"
            )));
        }
    }
    for k in 0..time_s.len() {
        let dt = tp.map_or(0.0, |t| time_s[k] - t);
        tp = Some(time_s[k]);
        f.step(dt, &gyr[k], &acc[k]);
        out.quat.push(f.current_quat());
        out.gyr_bias_rad_s.push(f.current_gyr_bias_rad_s());
        out.rest.push(false);
        out.inclination_std_rad.push(f64::NAN);
    }
    *f.last_time_s() = tp;
    Ok(out)
}

/// The public `update` / `run` of a baseline filter with a private `step(dt_s, gyr, acc)` and
/// `state.quat` / `state.last_time_s`, and its `Stepper`; `$bias` gives its gyro-bias estimate.
macro_rules! baseline_filter {
    ($ty:ty, $bias:expr) => {
        impl $ty {
            /// One sample after a step of `dt_s` seconds (checked like a batch).
            pub fn update(&mut self, dt_s: f64, gyr: &Vec3, acc: &Vec3) -> Result<()> {
                super::input_checks::step(dt_s, gyr, acc)?;
                self.step(dt_s, gyr, acc);
                Ok(())
            }

            /// A batch (see `baseline::run`): continues after the last batch.
            pub fn run(
                &mut self,
                time_s: &[f64],
                gyr: &[Vec3],
                acc: &[Vec3],
            ) -> Result<super::kinetrack_state::Outputs> {
                super::baseline::run(self, time_s, gyr, acc)
            }
        }

        impl super::baseline::Stepper for $ty {
            fn step(&mut self, dt_s: f64, gyr: &Vec3, acc: &Vec3) {
                <$ty>::step(self, dt_s, gyr, acc);
            }
            fn last_time_s(&mut self) -> &mut Option<f64> {
                &mut self.state.last_time_s
            }
            fn current_quat(&self) -> Quat {
                self.state.quat
            }
            fn current_gyr_bias_rad_s(&self) -> Vec3 {
                ($bias)(self)
            }
        }
    };
}
pub(crate) use baseline_filter;
