//! kinetrack core: pure functions and explicit state, no I/O, no Python.
//!
//! Conventions (see `DESIGN.md`): SI units; quaternions Hamilton, scalar first `[w, x, y, z]`,
//! mapping sensor to earth (`v_earth = q ⊗ v_sensor ⊗ q*`); earth frame ENU (z up); the
//! accelerometer reports specific force (+9.81 m/s² on the up axis at rest).

pub mod analyse;
pub mod calib;
pub mod devicefile;
pub mod error;
pub mod nav;
pub mod orient;
pub mod quat;
pub mod rest;
pub mod wire;

pub use error::{Error, ErrorKind, Result};

/// Standard gravity, m/s² (the value the thesis's MATLAB uses as 9.8066 / 9.81 is rounded).
pub const GRAVITY_M_S2: f64 = 9.80665;
