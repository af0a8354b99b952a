//! Health monitor of the real-time path: classifies every output window into a fault word.
//!
//! The monitor sees what the fused pipeline has at hand and nothing else:
//!
//! * **raw sample statistics** of the samples that arrived since the previous window, per
//!   channel: minimum, maximum, mean, the count at the ADC rails and the run of samples
//!   within `stuck_span` (a frozen channel is named within a quarter tone period);
//! * the window's **tail** (its last tone period): a least-squares fit of a mean, a slope
//!   and tone 0 per channel, whose phasors judge the impedance once a fault's transient
//!   is over, so a fault is named by the window it starts in, or the next;
//! * the window's **phasors** (tone 0, de-embedded to the chain input), from which it forms
//!   the transducer impedance `Zt = Va / Ia` with the same five lines as the phasor solve
//!   (`Im = Vm/Rm`, `Vj = Vnet − Vm`, `It = jωCt·Vj`, `Ia = Im − It`, `Va = Vj − Ia·Zsup`);
//! * the **solve** (Ca, Rs) and, with several tones, the joint **fit** (Rs, Ca, G = 1/Rp and
//!   the standard deviation of Rs from its covariance);
//! * a short **history**: the window-to-window capacitance jumps against their running
//!   mean, a baseline of Rs, and a baseline of Ca at 0 V command;
//! * the junction's **DC balance**: the charge that entered it (the mean Vm over Rm) less
//!   the change of Ca·V (V the HV command) is what leaked through the dielectric, summed
//!   over up to `leak_windows` windows ([`faults::LEAK`]); with one tone it also tells an
//!   Rs rise (no DC conduction) from a breakdown.
//!
//! Each fault is one bit of [`faults`]. A bit that fired clears on the
//! [`HealthConfig::clear_windows`]-th consecutive window clean of it (recovery after
//! self-healing, for a breakdown). Nothing allocates; the whole mutable state is one plain
//! struct ([`HealthState`]), so a checkpoint can copy it.
//!
//! Under control, faults in [`HealthConfig::safe_mask`] put the loop in a safe state: the
//! HV command ramps to zero at [`HealthConfig::ramp_rate`] and the PID integrator is frozen
//! (the controller is stepped with no measurement, its hold path); the loop resumes
//! bumplessly from the ramped command when the faults clear (unless
//! [`HealthConfig::latch`]: then only after [`HealthMonitor::clear_latch`]).

#[cfg(feature = "alloc")]
pub(crate) mod checkpoint;
mod config;
mod dc_balance;
mod detectors;
pub mod faults;
mod monitor;
mod sensing;
mod state;
mod stuck;
mod tail;
#[cfg(test)]
mod tests;

pub use config::HealthConfig;
pub use monitor::HealthMonitor;
pub use sensing::{Sensing, WindowView};
pub use state::HealthState;

/// Most sensing tones the monitor models.
pub const MAX_TONES: usize = 8;

/// Most windows the DC balance sums ([`HealthConfig::leak_windows`]).
pub const MAX_LEAK_WINDOWS: usize = 32;
