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
    /// Bits and their names, in bit order.
    pub const NAMES: [(u8, &str); 5] = [
        (SATURATED, "SATURATED"),
        (SLEW_LIMITED, "SLEW_LIMITED"),
        (INTEGRAL_CLAMPED, "INTEGRAL_CLAMPED"),
        (NAN_HOLD, "NAN_HOLD"),
        (MANUAL, "MANUAL"),
    ];

    #[cfg(test)]
    mod tests {
        use super::*;

        macro_rules! named {
            ($($c:ident),*) => { [$(($c, stringify!($c))),*] };
        }

        /// The table names each bit by its constant's identifier, one bit each, in bit
        /// order.
        #[test]
        fn the_table_is_the_constants() {
            // each name spelled from its constant's identifier
            let constants = named![SATURATED, SLEW_LIMITED, INTEGRAL_CLAMPED, NAN_HOLD, MANUAL];
            assert_eq!(NAMES, constants);
            let mut union = 0u8;
            for w in NAMES.windows(2) {
                assert!(w[0].0 < w[1].0, "{w:?} out of bit order");
            }
            for (bit, name) in NAMES {
                assert_eq!(bit.count_ones(), 1, "{name} is not one bit");
                assert_eq!(union & bit, 0, "{name} reuses a bit");
                union |= bit;
            }
        }
    }
}
