//! # selfsense-core
//!
//! The real-time kernels of *selfsense*: streaming single-bin DFT phase detection,
//! capacitance solves, control and simulation kernels for capacitive self-sensing of soft
//! electrostatic transducers (HASELs, DEAs, stretchable capacitive sensors).
//!
//! * Pure Rust, no Python: the `selfsense-py` crate wraps it.
//! * `#![no_std]` when the default `std` feature is off; math comes from `libm` in every
//!   configuration, so results do not depend on the platform's C library.
//! * Objects that own tables or state (`alloc` feature) allocate once, at construction;
//!   nothing allocates on the per-sample path.
//! * Errors are values ([`CoreError`]); no input can make the crate panic.
//! * Units are SI throughout: hertz, seconds, volts, amperes, ohms, farads.
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(unsafe_op_in_unsafe_fn)]
#![warn(missing_docs)]

#[cfg(feature = "alloc")]
extern crate alloc;

pub mod board;
pub mod calibrate;
pub mod chain;
pub mod circuit;
pub mod control;
pub mod demod;
pub mod error;
pub mod health;
pub mod identify;
pub mod phase;
#[cfg(feature = "alloc")]
pub mod pipeline;
pub mod sim;
pub mod solve;
pub mod state;

pub use error::CoreError;
pub use num_complex::Complex64;
