//! Controllers and small filters for the control loop (no allocation, `no_std`).
//!
//! * [`pid`]: a PID with derivative on measurement, a filtered derivative, setpoint
//!   weighting, separate integral and output limits, two anti-windup schemes, an output
//!   slew limit, feed-forward, bumpless manual/auto transfer and NaN guards.
//! * [`filters`]: first-order low-pass and RBJ biquads.
pub(crate) mod checkpoint;
pub mod filters;
pub mod pid;

pub use filters::{Biquad, LowPass1};
pub use pid::{AntiWindup, Pid, PidConfig, PidOutput};

/// Status bits reported by a controller step ([`PidOutput::flags`]).
pub mod flags {
    /// The unlimited output exceeded `out_min`/`out_max` and was clamped.
    pub const SATURATED: u8 = 1;
    /// The output change was limited by the slew rate.
    pub const SLEW_LIMITED: u8 = 2;
    /// The integral term was clamped to `int_min`/`int_max`.
    pub const INTEGRAL_CLAMPED: u8 = 4;
    /// A non-finite input (setpoint, measurement, feed-forward or dt), or a step whose
    /// arithmetic overflowed to a non-finite command or state: the last output was held
    /// and the state left unchanged.
    pub const NAN_HOLD: u8 = 8;
    /// The controller is in manual mode.
    pub const MANUAL: u8 = 16;
}
