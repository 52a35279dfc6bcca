//! Python binding of kinetrack-core: numpy in and out, every core error becomes a
//! `kinetrack._core.CoreError` (a ValueError), no panic crosses the boundary.
//! One file per core module; each has `register` adding its classes and functions.

// Functions return the tuples Python unpacks; naming each tuple type would hide that shape.
#![allow(clippy::type_complexity)]

use pyo3::prelude::*;

/// The extension's allocator. The decoders hand their output buffers to numpy, which frees
/// them when the caller drops the arrays; mimalloc keeps those freed pages for the next
/// decode, where the system allocator gives them back to the kernel and every read pays page
/// faults on fresh, zeroed memory again (most of a small device file's read time).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

mod analyse_classify;
mod analyse_falls;
mod analyse_gait;
mod analyse_sleep;
mod arrays;
mod calib;
mod decoders;
mod devicefile;
mod errors;
mod json;
mod nav;
mod nav_pdr;
mod orient;
mod orient_filters;
mod quat;
mod wire;
mod wire_imu;
mod wire_wt901;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // The core's physical and format constants Python re-exports (kinetrack.constants).
    m.add("GRAVITY_M_S2", kinetrack_core::GRAVITY_M_S2)?;
    m.add(
        "GAP_FACTOR",
        kinetrack_core::wire::thesis::DecoderParams::default().gap_factor,
    )?;
    errors::register(m)?;
    quat::register(m)?;
    wire::register(m)?;
    wire_imu::register(m)?;
    wire_wt901::register(m)?;
    orient::register(m)?;
    orient_filters::register(m)?;
    calib::register(m)?;
    devicefile::register(m)?;
    nav::register(m)?;
    nav_pdr::register(m)?;
    analyse_gait::register(m)?;
    analyse_classify::register(m)?;
    analyse_falls::register(m)?;
    analyse_sleep::register(m)?;
    Ok(())
}
