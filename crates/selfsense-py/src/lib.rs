//! Python bindings of `selfsense-core`: conversions only.
//!
//! Every function here borrows numpy arrays, releases the GIL for large inputs, calls the
//! core and converts its error ([`error`]). No computation lives in this crate.
use pyo3::prelude::*;

mod arrays;
mod board;
mod calibrate;
mod constants;
mod control;
mod demod;
mod error;
mod identify;
mod pipeline;
mod records;
mod shared;
mod sim;
mod solve;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("STATE_VERSION", selfsense_core::state::STATE_VERSION)?;
    error::register(m)?;
    board::register(m)?;
    demod::register(m)?;
    control::register(m)?;
    calibrate::register(m)?;
    pipeline::register(m)?;
    identify::register(m)?;
    solve::register(m)?;
    sim::register(m)?;
    constants::register(m)?;
    Ok(())
}
