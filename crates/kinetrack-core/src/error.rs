//! One error type for the core. Every fallible entry point returns it; the binding turns it
//! into a Python exception, so no panic ever crosses into Python.

use std::fmt;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// Arrays of the wrong length or shape.
    Shape,
    /// A value that cannot be right: NaN, infinite, out of range, units that look wrong.
    Value,
    /// Time that does not increase.
    Time,
    /// A saved state or parameter set that does not fit.
    State,
    /// Bytes that are not a valid encoding.
    Format,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Error {
    pub kind: ErrorKind,
    pub message: String,
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        Error {
            kind,
            message: message.into(),
        }
    }
    pub fn shape(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Shape, message)
    }
    pub fn value(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Value, message)
    }
    pub fn time(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Time, message)
    }
    pub fn state(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::State, message)
    }
    pub fn format(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Format, message)
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Error {}

/// Checks shared by every batch entry point: equal lengths, finite values, increasing time.
pub mod check {
    use super::{Error, Result};

    pub fn same_len(name_a: &str, a: usize, name_b: &str, b: usize) -> Result<()> {
        if a != b {
            return Err(Error::shape(format!(
                "{name_a} has {a} samples but {name_b} has {b}; they must have one row per sample"
            )));
        }
        Ok(())
    }

    pub fn finite3(name: &str, rows: &[[f64; 3]]) -> Result<()> {
        if let Some(i) = rows.iter().position(|r| !r.iter().all(|v| v.is_finite())) {
            return Err(Error::value(format!(
                "{name} row {i} is not finite: {:?}",
                rows[i]
            )));
        }
        Ok(())
    }

    /// Time must strictly increase; returns the per-sample steps (first step = `first_dt_s`).
    pub fn increasing_time(time_s: &[f64]) -> Result<()> {
        for (i, w) in time_s.windows(2).enumerate() {
            if !(w[1] > w[0]) {
                return Err(Error::time(format!(
                    "time goes backwards or repeats at sample {}: {} s then {} s",
                    i + 1,
                    w[0],
                    w[1]
                )));
            }
        }
        if let Some(i) = time_s.iter().position(|t| !t.is_finite()) {
            return Err(Error::value(format!("time sample {i} is not finite")));
        }
        Ok(())
    }

    /// Gyroscope data whose magnitude looks like deg/s rather than rad/s.
    pub fn gyro_units_rad_s(name: &str, rows: &[[f64; 3]]) -> Result<()> {
        // 60 rad/s ≈ 3400 °/s: beyond any wearable gyro's range, but an ordinary deg/s value.
        const LIMIT_RAD_S: f64 = 60.0;
        if let Some(i) = rows
            .iter()
            .position(|r| r.iter().any(|v| v.abs() > LIMIT_RAD_S))
        {
            return Err(Error::value(format!(
                "{name} row {i} is {:?}: larger than {LIMIT_RAD_S} rad/s, which looks like deg/s; \
                 convert to rad/s",
                rows[i]
            )));
        }
        Ok(())
    }
}
