//! The monitor's whole mutable state.

use super::*;
use num_complex::Complex64;

/// The monitor's whole mutable state: plain numbers, `Copy`, for checkpoints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HealthState {
    /// Per channel: smallest, largest and summed sample since the last window.
    pub min: [f64; 2],
    /// See `min`.
    pub max: [f64; 2],
    /// See `min`.
    pub sum: [f64; 2],
    /// Per channel: samples at a rail since the last window.
    pub clipped: [u64; 2],
    /// Samples since the last window.
    pub n: u64,
    /// Per channel: the mean of the last window's new samples (fills gaps).
    pub last_mean: [f64; 2],
    /// The previous window's Vm tone phasors (the model new samples are checked against)
    /// and whether there is one.
    pub model: [Complex64; MAX_TONES],
    /// See `model`.
    pub modelled: bool,
    /// Largest |Vm sample − model| since the last window, sample units.
    pub residual: f64,
    /// Running baseline of the Vm samples less the tone model (a one-pole low-pass at a
    /// quarter of tone 0), sample units (NaN before the first modelled sample).
    pub baseline: f64,
    /// Absolute index one past the last lost sample (0: none).
    pub gap_end: u64,
    /// Per fault bit: consecutive windows since it last fired.
    pub quiet: [u32; 16],
    /// Previous window's capacitance, F.
    pub prev_ca: f64,
    /// Running mean of |ΔCa|, F, and the windows in it.
    pub jump_mean: f64,
    /// See `jump_mean`.
    pub jump_n: u32,
    /// Rs baseline: sum over its windows, Ω, and their count.
    pub rs_sum: f64,
    /// See `rs_sum`.
    pub rs_n: u32,
    /// Time the command has been at 0 V, s.
    pub zero_time: f64,
    /// Ca-at-0-V baseline: sum, F, and count.
    pub ca0_sum: f64,
    /// See `ca0_sum`.
    pub ca0_n: u32,
    /// In the safe state.
    pub safe: bool,
    /// The safe state's ramped command, V.
    pub safe_command: f64,
    /// The loop has left the safe state and must resume bumplessly from `safe_command`.
    pub resume: bool,
    /// The last window's faults before holding (what fired in that window itself).
    pub raw: u16,
    /// Absolute index of the first sample of the current window's judged tail.
    pub tail_from: u64,
    /// The tail's normal equations for `x = c0 + c1·t + a·cos ωs + b·sin ωs` (`s` the
    /// absolute sample index, `t` the tail-relative one): the upper triangle of the Gram
    /// matrix of `(1, t, cos, sin)`, row by row.
    pub tail_gram: [f64; 10],
    /// Per channel: the right-hand sides `Σ x·(1, t, cos, sin)`, sample units.
    pub tail_rhs: [[f64; 4]; 2],
    /// Per channel: `Σ x²` over the tail, squared sample units.
    pub tail_sq: [f64; 2],
    /// Samples in the tail so far.
    pub tail_n: u64,
    /// Samples of the tail at an ADC rail (either channel).
    pub tail_clipped: u64,
    /// Per channel: smallest and largest sample of the current run within `stuck_span`
    /// (whole groups of four samples off the rails), sample units, and its length.
    pub run_lo: [f64; 2],
    /// See `run_lo`.
    pub run_hi: [f64; 2],
    /// See `run_lo`.
    pub run_len: [u64; 2],
    /// A run off the rails reached the stuck length among this window's new samples.
    pub run_stuck: bool,
    /// Vm sum (sample units) and count of this window's new samples before its centre.
    pub dc_head: f64,
    /// See `dc_head`.
    pub dc_head_n: u64,
    /// The previous window's Vm sum (sample units) and count from its centre on.
    pub dc_prev: f64,
    /// See `dc_prev`.
    pub dc_prev_n: u64,
    /// The previous window's charge Ca·V, C (NaN: not usable for the DC balance).
    pub q_prev: f64,
    /// The last Ca from a window whose impedance was healthy, F (the charge of windows
    /// whose impedance changed is taken at it).
    pub ca_prev: f64,
    /// Ring of the last windows' leaked charge (junction charge less the change of
    /// Ca·V), C, the next slot, and how many consecutive windows it holds.
    pub leaked: [f64; MAX_LEAK_WINDOWS],
    /// See `leaked`.
    pub leaked_at: u32,
    /// See `leaked`.
    pub leaked_n: u32,
    /// The last window's DC conductance estimate of the dielectric (its leaked charge
    /// over dt·|V|), S (NaN: not judged).
    pub leak_g: f64,
    /// The last window's one-window leaked charge in the direction of the HV, C (NaN:
    /// not judged).
    pub leak_q: f64,
    /// What the loss in progress was named (`BREAKDOWN` or `ELECTRODE`; 0: none).
    pub loss: u16,
}

impl HealthState {
    pub(super) fn new(hw: &Sensing, cfg: &HealthConfig) -> Self {
        HealthState {
            min: [f64::INFINITY; 2],
            max: [f64::NEG_INFINITY; 2],
            sum: [0.0; 2],
            clipped: [0; 2],
            n: 0,
            last_mean: [0.0; 2],
            model: [Complex64::new(0.0, 0.0); MAX_TONES],
            modelled: false,
            residual: 0.0,
            baseline: f64::NAN,
            gap_end: 0,
            quiet: [u32::MAX; 16],
            prev_ca: f64::NAN,
            jump_mean: 0.0,
            jump_n: 0,
            rs_sum: 0.0,
            rs_n: 0,
            zero_time: 0.0,
            ca0_sum: 0.0,
            ca0_n: 0,
            safe: false,
            safe_command: 0.0,
            resume: false,
            raw: 0,
            tail_from: hw.window - hw.tail_len(cfg),
            tail_gram: [0.0; 10],
            tail_rhs: [[0.0; 4]; 2],
            tail_sq: [0.0; 2],
            tail_n: 0,
            tail_clipped: 0,
            run_lo: [f64::INFINITY; 2],
            run_hi: [f64::NEG_INFINITY; 2],
            run_len: [0; 2],
            run_stuck: false,
            dc_head: 0.0,
            dc_head_n: 0,
            dc_prev: 0.0,
            dc_prev_n: 0,
            q_prev: f64::NAN,
            ca_prev: f64::NAN,
            leaked: [0.0; MAX_LEAK_WINDOWS],
            leaked_at: 0,
            leaked_n: 0,
            leak_g: f64::NAN,
            leak_q: f64::NAN,
            loss: 0,
        }
    }
}

#[cfg(feature = "alloc")] // (used by the pipeline)
impl HealthState {
    /// No NaN among what the samples feed directly (extremes, sums, runs, the tail fit),
    /// which holds for any input the pipeline accepts (|x| <= 1e300, so no inf − inf
    /// from the samples either): a NaN there means a sample changed under the monitor
    /// while it was read (another thread writing into the caller's buffer).
    pub(crate) fn samples_clean(&self) -> bool {
        let ok = |v: &f64| !v.is_nan();
        self.min.iter().all(ok)
            && self.max.iter().all(ok)
            && self.run_lo.iter().all(ok)
            && self.run_hi.iter().all(ok)
            && self.sum.iter().all(ok)
            && self.last_mean.iter().all(ok)
            && self.tail_gram.iter().all(ok)
            && self.tail_rhs.iter().flatten().all(ok)
            && self.tail_sq.iter().all(ok)
            && ok(&self.dc_head)
            && ok(&self.dc_prev)
    }
}
