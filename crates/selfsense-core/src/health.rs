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
use crate::chain::Chain;
use crate::circuit::{Circuit, Supply};
use crate::demod::{Frames, Sample};
use crate::error::{check, CoreError, Result};
use num_complex::Complex64;

/// Most sensing tones the monitor models.
pub const MAX_TONES: usize = 8;

/// Most windows the DC balance sums ([`HealthConfig::leak_windows`]).
pub const MAX_LEAK_WINDOWS: usize = 32;

/// Fault bits of the fault word ([`crate::pipeline::WindowRecord::faults`]).
pub mod faults {
    /// A channel spent at least `clip_fraction` of the window's new samples at an ADC rail.
    pub const CLIPPED: u16 = 1 << 0;
    /// A channel's samples spanned at most `stuck_span` over the window, or for a run of
    /// `stuck_periods` tone periods off the rails (a stuck or dead channel).
    pub const STUCK: u16 = 1 << 1;
    /// The window overlaps samples declared lost ([`crate::pipeline::Pipeline::gap`]).
    pub const LOST_SAMPLES: u16 = 1 << 2;
    /// A burst on the Vm channel: a sample off the model (the previous window's tones on a
    /// fast baseline) by more than `transient_crest` × the tones' amplitude (an HV step
    /// coupled into the junction, the Zener clamp conducting).
    pub const HV_TRANSIENT: u16 = 1 << 3;
    /// The transducer admittance is below that of `open_ca` (disconnected).
    pub const OPEN: u16 = 1 << 4;
    /// The transducer impedance is below `short_impedance`.
    pub const SHORT: u16 = 1 << 5;
    /// Dielectric breakdown: loss tangent above `max_tan_delta` (Rp collapsed), or a
    /// capacitance jump far beyond the running jump statistics (spurious noise). With one
    /// tone, a loss that does not conduct at DC under HV is named [`ELECTRODE`] instead
    /// (`dc_loss_fraction`).
    pub const BREAKDOWN: u16 = 1 << 6;
    /// Electrode degradation: Rs risen by more than `rs_rise` over its baseline; with one
    /// tone, a loss tangent above `max_tan_delta` without its DC conduction under HV.
    pub const ELECTRODE: u16 = 1 << 7;
    /// Space-charge / charge-retention drift: Ca at 0 V command off its 0 V baseline by
    /// more than `drift_fraction`.
    pub const DRIFT: u16 = 1 << 8;
    /// A DC leak through the dielectric under HV: the charge that entered the junction
    /// less the change of Ca·V, over the last 1 to `leak_windows` windows, above
    /// (`leak_conductance` × |V| + `leak_current`) × their time + `leak_charge` × Ca·|V|.
    pub const LEAK: u16 = 1 << 9;
    /// The loop is in its safe state (command ramping to / held at zero).
    pub const SAFE_STATE: u16 = 1 << 15;
    /// Faults seen in the raw samples (the phasors of such a window are not trusted).
    pub const SAMPLE_LEVEL: u16 = CLIPPED | STUCK | LOST_SAMPLES | HV_TRANSIENT;
    /// Every fault bit (not [`SAFE_STATE`]).
    pub const ALL: u16 = SAMPLE_LEVEL | OPEN | SHORT | BREAKDOWN | ELECTRODE | DRIFT | LEAK;
    /// Bits and their names, in bit order.
    pub const NAMES: [(u16, &str); 11] = [
        (CLIPPED, "CLIPPED"),
        (STUCK, "STUCK"),
        (LOST_SAMPLES, "LOST_SAMPLES"),
        (HV_TRANSIENT, "HV_TRANSIENT"),
        (OPEN, "OPEN"),
        (SHORT, "SHORT"),
        (BREAKDOWN, "BREAKDOWN"),
        (ELECTRODE, "ELECTRODE"),
        (DRIFT, "DRIFT"),
        (LEAK, "LEAK"),
        (SAFE_STATE, "SAFE_STATE"),
    ];
}

/// Thresholds and safe-state settings. SI units; dimensionless ratios say so.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HealthConfig {
    /// Fraction of a window's new samples at an ADC rail that flags [`faults::CLIPPED`]
    /// (0 < value <= 1). Rails are known only for channels with a chain (ADC codes).
    pub clip_fraction: f64,
    /// Largest peak-to-peak span of a window's new samples that flags [`faults::STUCK`],
    /// V at the ADC input (volts at the network for channels without a chain).
    pub stuck_span: f64,
    /// A run of consecutive samples of one channel within `stuck_span` of each other and
    /// off the ADC rails, lasting this many periods of tone 0, flags [`faults::STUCK`]
    /// (dimensionless, > 0; `inf`: off; counted in whole groups of four samples, so a
    /// frozen stretch is named once it is up to 3 samples longer). A quarter period of the tone spans
    /// `(1 − cos 45°)` ≈ 0.29 of its amplitude, so a live channel cannot stay that long
    /// within a span below 0.29 × its tone amplitude.
    pub stuck_periods: f64,
    /// Largest deviation of a Vm sample from the model (the previous window's tones at
    /// their absolute phase on a baseline low-passed at a quarter of tone 0), over the
    /// tones' summed amplitude (the larger of the model's and the window's), above which a
    /// window is an [`faults::HV_TRANSIENT`] (dimensionless, > 0).
    pub transient_crest: f64,
    /// Capacitance whose admittance `ω·open_ca` bounds an open circuit, F (>= 0).
    pub open_ca: f64,
    /// Transducer impedance magnitude below which it is a short, Ω (>= 0).
    pub short_impedance: f64,
    /// Loss tangent `G/(ωCa)` above which the dielectric has broken down (> 0).
    pub max_tan_delta: f64,
    /// Length of a window's tail judged on its own for [`faults::OPEN`],
    /// [`faults::SHORT`] and [`faults::BREAKDOWN`], in periods of tone 0 (dimensionless,
    /// positive; `inf`: off; at most the hop is used): the last `tail_periods` periods of
    /// every window, when they hold no rail sample and fit a mean, a slope and the tone
    /// to within `tail_residual`, give phasors of their own (least squares), so a fault is
    /// named by the window in which it starts (if it starts at least a tail plus its own
    /// transient before the window's end) and else by the first window whose tail is past
    /// its transient. One tone only (the other tones would leak into a tail's phasor).
    pub tail_periods: f64,
    /// Largest rms of a tail's samples about its own fit (mean, slope, tone 0), over the
    /// fitted tone amplitude, for the tail to be judged (dimensionless, > 0): a transient
    /// or a clamp in the tail leaves a residual the fit cannot absorb.
    pub tail_residual: f64,
    /// DC conductance of the dielectric above which [`faults::LEAK`] fires, S (> 0;
    /// `inf`: off). Per window, the charge that entered the junction from the transducer
    /// (the mean Vm from the previous window's centre to this one's, over Rm, times the
    /// period) less the change of its charge Ca·V (the pipeline's Ca, the HV command as
    /// V) is what leaked; summed over the last `n` = 1 to `leak_windows` windows it must
    /// exceed `leak_conductance` × |V| × n·dt + `leak_charge` × Ca·|V| + `leak_current`
    /// × n·dt. Judged under HV (|V| > `zero_command`) in windows clean of sample-level
    /// faults.
    pub leak_conductance: f64,
    /// Current floor of the leak test, A (>= 0): the DC offset and noise of the Vm
    /// channel over Rm that are not proportional to the charge.
    pub leak_current: f64,
    /// Charge floor of the leak test as a fraction of the transducer's charge Ca·|V|
    /// (dimensionless, >= 0): the charge balance's noise is that of Ca (the per-window
    /// capacitance noise times V), plus the drive's and the supply's own.
    pub leak_charge: f64,
    /// Most windows the leak test sums (1 to [`MAX_LEAK_WINDOWS`]): the Ca noise
    /// telescopes in the sum, so a leak `n` windows old is tested against an `n` times
    /// lower current floor.
    pub leak_windows: u32,
    /// With one tone, a loss (tan δ above `max_tan_delta`) that starts in a window whose DC
    /// balance shows no conduction (one-window leak charge below the floor `leak_charge` ×
    /// Ca·|V| + `leak_current` × dt)
    /// although `dc_loss_fraction` × its AC conductance G × |V| × dt would be above it, is
    /// an Rs rise: [`faults::ELECTRODE`] instead of [`faults::BREAKDOWN`] for as long as
    /// the loss lasts (dimensionless, 0 <= value < 1; 0: off). Not separable at 0 V or
    /// when the loss starts with a transient (then `BREAKDOWN`).
    pub dc_loss_fraction: f64,
    /// A window-to-window |ΔCa| above `jump_factor` × its running mean (plus the floor)
    /// flags [`faults::BREAKDOWN`] (dimensionless, > 0; `inf`: off).
    pub jump_factor: f64,
    /// Floor of the jump threshold as a fraction of Ca (dimensionless, >= 0).
    pub jump_floor: f64,
    /// Rise of Rs over its baseline that flags [`faults::ELECTRODE`], Ω (> 0; `inf`: off).
    /// With several tones it must also exceed 4 standard deviations of the fitted Rs.
    pub rs_rise: f64,
    /// Relative offset of Ca at 0 V command from its 0 V baseline that flags
    /// [`faults::DRIFT`] (dimensionless, > 0; `inf`: off).
    pub drift_fraction: f64,
    /// Largest |command| that counts as 0 V, V (>= 0).
    pub zero_command: f64,
    /// Time the command must have been at 0 V before Ca is compared with its 0 V
    /// baseline (the actuator relaxing), s (>= 0).
    pub drift_settle: f64,
    /// Windows averaged into each baseline (Rs, Ca at 0 V, the jump mean) (>= 1).
    pub baseline_windows: u32,
    /// A fault bit clears on the `clear_windows`-th consecutive window clean of it (>= 1;
    /// 1: it is set exactly in the windows that fire it).
    pub clear_windows: u32,
    /// Faults whose windows are not fed to the filter and controller (the command is held
    /// in the windows in which they fire).
    pub hold_mask: u16,
    /// Faults that put the loop in its safe state.
    pub safe_mask: u16,
    /// Rate at which the safe state ramps the command to zero, V/s (> 0; `inf`: at once).
    pub ramp_rate: f64,
    /// `true`: the safe state holds until [`HealthMonitor::clear_latch`]; `false`: the loop
    /// resumes once the safe-mask faults have cleared.
    pub latch: bool,
}

impl Default for HealthConfig {
    fn default() -> Self {
        HealthConfig {
            clip_fraction: 0.1,
            stuck_span: 2e-3,
            stuck_periods: 0.25,
            transient_crest: 1.0,
            open_ca: 10e-12,
            short_impedance: 1e3,
            max_tan_delta: 0.25,
            tail_periods: 1.0,
            tail_residual: 0.05,
            leak_conductance: 5e-9,
            leak_charge: 0.15,
            leak_current: 1e-6,
            leak_windows: 16,
            dc_loss_fraction: 0.5,
            jump_factor: f64::INFINITY,
            jump_floor: 0.05,
            rs_rise: f64::INFINITY,
            drift_fraction: 0.05,
            zero_command: 1.0,
            drift_settle: 0.5,
            baseline_windows: 16,
            clear_windows: 10,
            hold_mask: faults::LOST_SAMPLES | faults::HV_TRANSIENT,
            safe_mask: faults::CLIPPED
                | faults::STUCK
                | faults::OPEN
                | faults::SHORT
                | faults::BREAKDOWN,
            ramp_rate: 2e4,
            latch: true,
        }
    }
}

impl HealthConfig {
    /// Check every field, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        if !(self.clip_fraction > 0.0 && self.clip_fraction <= 1.0) {
            return Err(CoreError::range(
                "clip_fraction",
                self.clip_fraction,
                "0 < clip_fraction <= 1",
                0.0,
                1.0,
            ));
        }
        check::non_negative("stuck_span", self.stuck_span)?;
        check::positive("transient_crest", self.transient_crest)?;
        check::non_negative("open_ca", self.open_ca)?;
        check::non_negative("short_impedance", self.short_impedance)?;
        check::positive("max_tan_delta", self.max_tan_delta)?;
        positive_or_inf("stuck_periods", self.stuck_periods)?;
        positive_or_inf("tail_periods", self.tail_periods)?;
        check::positive("tail_residual", self.tail_residual)?;
        positive_or_inf("leak_conductance", self.leak_conductance)?;
        check::non_negative("leak_charge", self.leak_charge)?;
        check::non_negative("leak_current", self.leak_current)?;
        if !(1..=MAX_LEAK_WINDOWS as u32).contains(&self.leak_windows) {
            return Err(CoreError::range(
                "leak_windows",
                self.leak_windows as f64,
                "1 <= leak_windows <= 32",
                1.0,
                MAX_LEAK_WINDOWS as f64,
            ));
        }
        if !(self.dc_loss_fraction >= 0.0 && self.dc_loss_fraction < 1.0) {
            return Err(CoreError::range(
                "dc_loss_fraction",
                self.dc_loss_fraction,
                "0 <= dc_loss_fraction < 1",
                0.0,
                1.0,
            ));
        }
        positive_or_inf("jump_factor", self.jump_factor)?;
        check::non_negative("jump_floor", self.jump_floor)?;
        positive_or_inf("rs_rise", self.rs_rise)?;
        positive_or_inf("drift_fraction", self.drift_fraction)?;
        check::non_negative("zero_command", self.zero_command)?;
        check::non_negative("drift_settle", self.drift_settle)?;
        for (name, v) in [
            ("baseline_windows", self.baseline_windows),
            ("clear_windows", self.clear_windows),
        ] {
            if v == 0 {
                return Err(CoreError::range(
                    name,
                    0.0,
                    "value >= 1",
                    1.0,
                    f64::INFINITY,
                ));
            }
        }
        positive_or_inf("ramp_rate", self.ramp_rate)
    }
}

fn positive_or_inf(name: &'static str, v: f64) -> Result<()> {
    if v > 0.0 {
        Ok(())
    } else {
        Err(CoreError::range(
            name,
            v,
            "0 < value <= inf",
            0.0,
            f64::INFINITY,
        ))
    }
}

/// What the monitor knows of the hardware: fixed at construction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensing {
    /// Angular frequency of tone 0, rad/s.
    pub omega: f64,
    /// The sensing network (Rm, Ct, Rs).
    pub circuit: Circuit,
    /// Supply output impedance at tone 0, Ω.
    pub zsup: Complex64,
    /// Per channel (Vnet, Vm): volts at the ADC input per sample unit (the ADC's LSB for
    /// codes, 1 for volts).
    pub scale: [f64; 2],
    /// Per channel: the ADC's lowest and highest code (`None`: samples are volts, no rails).
    pub rails: [Option<(f64, f64)>; 2],
    /// Sensing tones as fractions of the sample rate, `f_k / fs` (unused slots 0).
    pub tones: [f64; MAX_TONES],
    /// Per channel: the chain-input phasor (V) of a unit phasor in sample units at tone 0
    /// (the de-embedding is linear: `Chain::input_phasor`).
    pub deembed: [Complex64; 2],
    /// Per channel: chain-input volts at DC of a sample, `a · sample + b` (`(a, b)`).
    pub dc: [(f64, f64); 2],
    /// Window length and hop of the pipeline, samples.
    pub window: u64,
    /// See `window`.
    pub hop: u64,
}

impl Sensing {
    /// From the network at tone 0, each channel's chain (`None`: samples in volts) and the
    /// pipeline's window and hop (samples). `tones` are the sensing frequencies over the
    /// sample rate (tone 0 first; at most [`MAX_TONES`] are used).
    pub fn new(
        circuit: &Circuit,
        supply: &Supply,
        f: f64,
        chains: [Option<Chain>; 2],
        tones: &[f64],
        window: u64,
        hop: u64,
    ) -> Self {
        let omega = core::f64::consts::TAU * f;
        let mut nu = [0.0; MAX_TONES];
        for (d, s) in nu.iter_mut().zip(tones) {
            *d = *s;
        }
        let scale = chains.map(|c| c.map_or(1.0, |c| c.adc.lsb()));
        let rails = chains.map(|c| c.map(|c| (0.0, c.adc.max_code())));
        let one = Complex64::new(1.0, 0.0);
        let deembed = chains.map(|c| c.map_or(one, |c| c.input_phasor(one, f)));
        // DC: the low-pass passes it at unit gain; the level shift and the ADC's v_min
        // come off before the gain
        let dc = chains.map(|c| {
            c.map_or((1.0, 0.0), |c| {
                let k = c.gain * c.attenuation;
                (c.adc.lsb() / k, (c.adc.v_min - c.offset) / k)
            })
        });
        Sensing {
            omega,
            circuit: *circuit,
            zsup: supply.z(omega),
            scale,
            rails,
            tones: nu,
            deembed,
            dc,
            window: window.max(1),
            hop: hop.clamp(1, window.max(1)),
        }
    }

    /// Samples in a window's judged tail: `tail_periods` of tone 0, within the hop.
    fn tail_len(&self, cfg: &HealthConfig) -> u64 {
        if self.tones[1] != 0.0 || !cfg.tail_periods.is_finite() {
            return 0;
        }
        let l = libm::round(cfg.tail_periods / self.tones[0]);
        if l.is_finite() {
            (l as u64).clamp(1, self.hop)
        } else {
            self.hop
        }
    }

    /// Samples in a run that flags a stuck channel (`u64::MAX`: off).
    fn stuck_len(&self, cfg: &HealthConfig) -> u64 {
        let l = libm::ceil(cfg.stuck_periods / self.tones[0]);
        if l.is_finite() && l < 1e18 {
            (l as u64).max(2)
        } else {
            u64::MAX
        }
    }
}

/// What the pipeline hands the monitor for one window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowView {
    /// Tone-0 Vnet and Vm phasors at the chain input, V.
    pub vnet: Complex64,
    /// See `vnet`.
    pub vm: Complex64,
    /// The Vm channel's phasor of each tone, sample units (as demodulated, absolute phase;
    /// unused slots 0).
    pub vm_tones: [Complex64; MAX_TONES],
    /// Solved (or fitted) capacitance, F (NaN when the solve failed).
    pub ca: f64,
    /// Solved (or fitted) electrode resistance, Ω (NaN when the solve failed).
    pub rs: f64,
    /// Fitted conductance G = 1/Rp, S, with several tones (NaN otherwise).
    pub g: f64,
    /// Standard deviation of the fitted Rs, Ω, with several tones (NaN otherwise).
    pub rs_sigma: f64,
    /// The HV command on the supply during the window, V (NaN: unknown).
    pub command: f64,
    /// Absolute index of the window's first sample.
    pub start: u64,
    /// Update period, s.
    pub dt: f64,
}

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
    fn new(hw: &Sensing, cfg: &HealthConfig) -> Self {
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

/// The monitor: configuration, hardware, state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HealthMonitor {
    cfg: HealthConfig,
    sensing: Sensing,
    state: HealthState,
}

impl HealthMonitor {
    /// Validate the configuration and start with no history.
    pub fn new(cfg: HealthConfig, sensing: Sensing) -> Result<Self> {
        cfg.validate()?;
        Ok(HealthMonitor {
            cfg,
            sensing,
            state: HealthState::new(&sensing, &cfg),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &HealthConfig {
        &self.cfg
    }

    /// The state (for checkpoints).
    pub fn state(&self) -> &HealthState {
        &self.state
    }

    /// Replace the state (restore a checkpoint).
    pub fn set_state(&mut self, s: HealthState) {
        self.state = s;
    }

    /// Forget all history and leave the safe state.
    pub fn reset(&mut self) {
        self.state = HealthState::new(&self.sensing, &self.cfg);
    }

    /// Leave a latched safe state (it is re-entered at once if a safe-mask fault persists).
    pub fn clear_latch(&mut self) {
        if self.state.safe {
            self.state.safe = false;
            self.state.resume = true;
        }
    }

    /// The faults that fired in the last window itself (before the `clear_windows` hold).
    pub fn raw(&self) -> u16 {
        self.state.raw
    }

    /// `true` in the safe state.
    pub fn is_safe(&self) -> bool {
        self.state.safe
    }

    /// Accumulate the raw statistics of new samples (two channels) whose first sample has
    /// absolute index `start`: per channel the extremes, sum, rail count and the run of
    /// samples within `stuck_span`; the Vm sum before the window's centre; the residual
    /// against the tone model; and over the window's tail its tone-0 sums.
    pub fn observe<S: Sample>(&mut self, x: &Frames<'_, S>, start: u64) {
        let n = x.len();
        let (hw, cfg) = (&self.sensing, &self.cfg);
        let s = &mut self.state;
        let need = hw.stuck_len(cfg);
        let tail = hw.tail_len(cfg);
        let end = s.tail_from + tail; // one past the current window's last sample
        let at = |abs: u64| (abs.saturating_sub(start)).min(n as u64) as usize;
        let kc = at(end.saturating_sub(hw.window / 2)); // the window's centre
        let mut stuck = false;
        for c in 0..2 {
            let ch = x.channel(c);
            let mut st = Scan {
                lo: s.min[c],
                hi: s.max[c],
                sum: 0.0,
                clip: 0,
                rlo: s.run_lo[c],
                rhi: s.run_hi[c],
                rlen: s.run_len[c],
                stuck: false,
            };
            let rails = hw.rails[c].unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
            let span = cfg.stuck_span / hw.scale[c];
            // (split at the window's centre: the DC balance wants the Vm sum before it)
            let head = if ch.stride == 0 {
                let v = ch.data.first().map_or(0.0, |v| v.to_f64());
                st.scan(core::iter::repeat_n(v, kc), rails, span, need);
                let head = st.sum;
                st.scan(core::iter::repeat_n(v, n - kc), rails, span, need);
                head
            } else {
                let mut it = ch
                    .data
                    .iter()
                    .step_by(ch.stride)
                    .take(n)
                    .map(|v| v.to_f64());
                st.scan(it.by_ref().take(kc), rails, span, need);
                let head = st.sum;
                st.scan(it, rails, span, need);
                head
            };
            (s.min[c], s.max[c]) = (st.lo, st.hi);
            (s.run_lo[c], s.run_hi[c], s.run_len[c]) = (st.rlo, st.rhi, st.rlen);
            s.sum[c] += st.sum;
            s.clipped[c] += st.clip;
            stuck |= st.stuck;
            if c == 1 {
                s.dc_head += head;
            }
        }
        s.run_stuck |= stuck;
        s.dc_head_n += kc as u64;
        s.n += n as u64;
        let (k0, k1) = (at(s.tail_from), at(end));
        let r = self.residual(x, start);
        self.state.residual = self.state.residual.max(r);
        if k0 < k1 {
            self.tail_sums(x, start, k0, k1);
        }
    }

    /// Add frames `[k0, k1)` of `x` (absolute index `start + k`) to the tail's normal
    /// equations (a mean, a slope and tone 0 per channel: the HV drive's displacement
    /// current moves the mean of Vm within a tail).
    fn tail_sums<S: Sample>(&mut self, x: &Frames<'_, S>, start: u64, k0: usize, k1: usize) {
        let s = &mut self.state;
        let nu = self.sensing.tones[0];
        let (c, si) = crate::phase::unit_phasor(nu, start + k0 as u64);
        let (c1, s1) = crate::phase::unit_phasor(nu, 1);
        let step = Complex64::new(c1, s1);
        let mut e = Complex64::new(c, si); // e^{jωs}
        let chans = [x.channel(0), x.channel(1)];
        let rails = self
            .sensing
            .rails
            .map(|r| r.unwrap_or((f64::NEG_INFINITY, f64::INFINITY)));
        let (mut g, mut rhs, mut sq, mut clip) = (s.tail_gram, s.tail_rhs, s.tail_sq, 0u64);
        let t0 = (start + k0 as u64 - s.tail_from) as f64;
        for (j, k) in (k0..k1).enumerate() {
            let t = t0 + j as f64;
            let r = [1.0, t, e.re, e.im];
            let mut m = 0;
            for p in 0..4 {
                for q in p..4 {
                    g[m] += r[p] * r[q];
                    m += 1;
                }
            }
            for (c, ch) in chans.iter().enumerate() {
                let v = ch.data.get(k * ch.stride).map_or(0.0, |v| v.to_f64());
                for p in 0..4 {
                    rhs[c][p] += v * r[p];
                }
                sq[c] += v * v;
                clip += ((v <= rails[c].0) | (v >= rails[c].1)) as u64;
            }
            e *= step;
        }
        (s.tail_gram, s.tail_rhs, s.tail_sq) = (g, rhs, sq);
        s.tail_clipped += clip;
        s.tail_n += (k1 - k0) as u64;
    }

    /// The largest deviation of the Vm samples of `x` (first sample at absolute `start`)
    /// from the model: the previous window's tones at their absolute phase on a running
    /// baseline (updated). Four samples at a time (four independent rotators per tone;
    /// the baseline, a slow low-pass, steps once per four).
    fn residual<S: Sample>(&mut self, x: &Frames<'_, S>, start: u64) -> f64 {
        const L: usize = 4;
        let s = &mut self.state;
        if !s.modelled {
            return 0.0;
        }
        let mut rot = [[Complex64::new(0.0, 0.0); L]; MAX_TONES];
        let mut step = [Complex64::new(1.0, 0.0); MAX_TONES];
        let mut used = 0;
        for (k, &nu) in self.sensing.tones.iter().enumerate() {
            if nu == 0.0 {
                continue;
            }
            for (l, r) in rot[used].iter_mut().enumerate() {
                let (c, si) = crate::phase::unit_phasor(nu, start + l as u64);
                *r = s.model[k] * Complex64::new(c, si);
            }
            let (c, si) = crate::phase::unit_phasor(nu, L as u64);
            step[used] = Complex64::new(c, si);
            used += 1;
        }
        let (rot, step) = (&mut rot[..used], &step[..used]);
        // the baseline follows slow shifts (the HV drive's displacement current, a leak's
        // decaying offset); what it cannot follow within a few samples is a burst
        let alpha = 1.0 - libm::exp(-core::f64::consts::TAU * 0.25 * self.sensing.tones[0]);
        let ch = x.channel(1);
        let (mut base, mut worst) = (s.baseline, 0.0f64);
        if !base.is_finite() {
            base = s.last_mean[1];
        }
        let at = |i: usize| ch.data.get(i * ch.stride).map_or(0.0, |v| v.to_f64());
        let n = x.len();
        let mut i = 0;
        while i < n {
            let m = L.min(n - i);
            let mut t = [0.0; L];
            for (r, st) in rot.iter_mut().zip(step) {
                for l in 0..L {
                    t[l] += r[l].re;
                    r[l] *= *st;
                }
            }
            let mut dsum = 0.0;
            for (l, tl) in t.iter().enumerate().take(m) {
                let d = at(i + l) - tl - base;
                let a = libm::fabs(d);
                worst = if a > worst { a } else { worst };
                dsum += d;
            }
            base += alpha * dsum;
            i += m;
        }
        s.baseline = base;
        worst
    }

    /// Declare samples `[start, start + n)` (absolute indices) lost; returns the value per
    /// channel to fill them with (the last window's mean, sample units).
    pub fn lose(&mut self, start: u64, n: u64) -> [f64; 2] {
        self.state.gap_end = self.state.gap_end.max(start + n);
        // a run of equal samples cannot bridge the gap
        (self.state.run_lo, self.state.run_hi, self.state.run_len) =
            ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2], [0; 2]);
        self.state.last_mean
    }

    /// The transducer impedance `Zt = Va/Ia` from the tone-0 phasors, Ω (NaN if undefined).
    pub fn impedance(&self, vnet: Complex64, vm: Complex64) -> Complex64 {
        let h = &self.sensing;
        let (va, ia) = crate::solve::phasor::transducer_va_ia(
            vnet,
            vm,
            1.0 / h.circuit.rm,
            h.omega * h.circuit.ct,
            h.zsup,
        );
        let z = va / ia;
        if z.re.is_finite() && z.im.is_finite() {
            z
        } else {
            Complex64::new(f64::NAN, f64::NAN)
        }
    }

    /// Classify one window: the raw faults, held `clear_windows`, and the safe state's
    /// bit. Resets the raw statistics and updates the history.
    pub fn classify(&mut self, w: &WindowView) -> u16 {
        // against the larger of the model's and this window's own amplitude: a fault that
        // changes the tone (a short) is a new state for the next window, not a burst
        let amp = |z: &[Complex64; MAX_TONES]| z.iter().map(|z| z.norm()).sum::<f64>();
        let amplitude = amp(&self.state.model).max(amp(&w.vm_tones));
        let raw = self.sample_faults(w, amplitude);
        // a window with a sample-level fault has untrustworthy phasors (a mid-window HV
        // step alone can double the apparent Ca): the whole window is judged only when
        // clean, its tail whenever the tail itself is
        let trusted = raw & faults::SAMPLE_LEVEL == 0;
        let (mut net, mut g_ac, mut judged) = (0u16, f64::NAN, trusted);
        if trusted {
            let fit = w.g.is_finite().then_some((w.g, w.ca));
            (net, g_ac) = self.network_faults(w.vnet, w.vm, fit);
        }
        let mut dc_q = f64::NAN;
        if let Some((vnet, vm)) = self.tail_phasors(raw) {
            judged = true;
            dc_q = self.tail_leak(w);
            let (f, g) = self.network_faults(vnet, vm, None);
            net |= f;
            if f & faults::BREAKDOWN != 0 && (g_ac.is_nan() || g > g_ac) {
                g_ac = g;
            }
        }
        let leak = self.dc_balance(w, trusted, net != 0);
        if !dc_q.is_finite() {
            dc_q = self.state.leak_q;
        }
        let net = if judged {
            self.name_loss(net, g_ac, w, dc_q)
        } else {
            net
        };
        let raw = raw | net | leak;
        let raw = raw | self.history_faults(w, raw);
        self.state.raw = raw;
        // hold each bit `clear_windows` windows after it last fired
        let mut out = 0u16;
        for b in 0..16 {
            let q = &mut self.state.quiet[b];
            *q = if raw & (1 << b) != 0 {
                0
            } else {
                q.saturating_add(1)
            };
            if *q < self.cfg.clear_windows {
                out |= 1 << b;
            }
        }
        let tail = self.sensing.tail_len(&self.cfg);
        let next_end = w.start + self.sensing.hop + self.sensing.window;
        let s = &mut self.state;
        // the mean of this window's new samples fills a later gap; its tones model the
        // next window's samples
        if s.n > 0 {
            s.last_mean = [s.sum[0] / s.n as f64, s.sum[1] / s.n as f64];
        }
        // (a window over lost samples demodulated a fill: keep the model before it)
        if raw & faults::LOST_SAMPLES == 0 {
            s.model = w.vm_tones;
            let amplitude: f64 = w.vm_tones.iter().map(|z| z.norm()).sum();
            s.modelled = amplitude.is_finite() && amplitude > 0.0;
        }
        s.residual = 0.0;
        (s.min, s.max, s.sum, s.clipped, s.n) = (
            [f64::INFINITY; 2],
            [f64::NEG_INFINITY; 2],
            [0.0; 2],
            [0; 2],
            0,
        );
        s.tail_from = next_end.saturating_sub(tail);
        (s.tail_gram, s.tail_rhs, s.tail_sq) = ([0.0; 10], [[0.0; 4]; 2], [0.0; 2]);
        (s.tail_n, s.tail_clipped) = (0, 0);
        (s.run_stuck, s.dc_head, s.dc_head_n) = (false, 0.0, 0);
        self.update_safe(out, w);
        out | if self.state.safe {
            faults::SAFE_STATE
        } else {
            0
        }
    }

    /// Faults seen in the raw samples; `amplitude`: the Vm tones' summed amplitude the
    /// residual is judged against, sample units.
    fn sample_faults(&self, w: &WindowView, amplitude: f64) -> u16 {
        let (s, cfg, hw) = (&self.state, &self.cfg, &self.sensing);
        let mut f = 0;
        if s.gap_end > w.start {
            f |= faults::LOST_SAMPLES;
        }
        if s.n == 0 {
            return f;
        }
        for c in 0..2 {
            if hw.rails[c].is_some() && s.clipped[c] as f64 >= cfg.clip_fraction * s.n as f64 {
                f |= faults::CLIPPED;
            }
            if (s.max[c] - s.min[c]) * hw.scale[c] <= cfg.stuck_span {
                f |= faults::STUCK;
            }
        }
        if s.run_stuck {
            f |= faults::STUCK;
        }
        if s.modelled
            && f & (faults::STUCK | faults::CLIPPED) == 0
            && s.residual > cfg.transient_crest * amplitude
        {
            f |= faults::HV_TRANSIENT;
        }
        f
    }

    /// The tail's tone-0 (Vnet, Vm) phasors at the chain input, V: least-squares fits of
    /// a mean, a slope and the tone over the window's last `tail_periods` periods, if the
    /// tail is complete, holds no rail sample, each channel's rms residual about its fit is
    /// at most `tail_residual` × its tone amplitude, and the window has no stuck channel
    /// and no lost sample.
    #[allow(clippy::needless_range_loop)] // row/column indices of a small dense matrix
    fn tail_phasors(&self, raw: u16) -> Option<(Complex64, Complex64)> {
        let (s, hw, cfg) = (&self.state, &self.sensing, &self.cfg);
        let l = hw.tail_len(cfg);
        if !(l > 0
            && s.tail_n == l
            && s.tail_clipped == 0
            && raw & (faults::STUCK | faults::LOST_SAMPLES) == 0)
        {
            return None;
        }
        let mut a = [[0.0; 4]; 4];
        let mut m = 0;
        for p in 0..4 {
            for q in p..4 {
                (a[p][q], a[q][p]) = (s.tail_gram[m], s.tail_gram[m]);
                m += 1;
            }
        }
        let mut z = [Complex64::new(0.0, 0.0); 2];
        for c in 0..2 {
            let beta = solve4(a, s.tail_rhs[c])?;
            // Re(z·e^{jωs}) = Re z·cos − Im z·sin
            let zc = Complex64::new(beta[2], -beta[3]);
            let fit: f64 = beta.iter().zip(&s.tail_rhs[c]).map(|(b, r)| b * r).sum();
            let rms = libm::sqrt((s.tail_sq[c] - fit).max(0.0) / l as f64);
            let bound = cfg.tail_residual * zc.norm();
            if rms.is_nan() || bound.is_nan() || rms > bound {
                return None;
            }
            z[c] = zc * hw.deembed[c];
        }
        Some((z[0], z[1]))
    }

    /// Faults of the transducer seen through its impedance at tone 0, from the (Vnet, Vm)
    /// phasors at the chain input (V) or the multi-tone fit's `(G, Ca)`; with the
    /// dielectric's conductance G, S (NaN if not formed).
    fn network_faults(
        &self,
        vnet: Complex64,
        vm: Complex64,
        fit: Option<(f64, f64)>,
    ) -> (u16, f64) {
        let (cfg, hw) = (&self.cfg, &self.sensing);
        let zt = self.impedance(vnet, vm);
        if !(zt.re.is_finite() && zt.im.is_finite()) {
            return (0, f64::NAN);
        }
        let mag = zt.norm();
        if mag < cfg.short_impedance {
            return (faults::SHORT, f64::NAN);
        }
        if 1.0 / mag < hw.omega * cfg.open_ca {
            return (faults::OPEN, f64::NAN);
        }
        // the dielectric's admittance G + jωCa: the fit's, or Zt less the known Rs
        let (g, b) = match fit {
            Some((g, ca)) => (g, hw.omega * ca),
            None => {
                let y = (zt - hw.circuit.rs).inv();
                (y.re, y.im)
            }
        };
        let bound = cfg.max_tan_delta * b;
        if g > 0.0 && (bound.is_nan() || g > bound) {
            return (faults::BREAKDOWN, g);
        }
        (0, g)
    }

    /// The DC balance of the junction: the mean Vm from the previous window's centre to
    /// this one's, over Rm, is the transducer's DC current into the junction; its charge
    /// over the period less the change of Ca·V between the two centres (Ca solved, V the
    /// HV command) is what leaked through the dielectric. Returns [`faults::LEAK`] when
    /// the leaked charge of the last `n` windows (any `n` up to `leak_windows`) exceeds
    /// `(leak_conductance` × |V| + `leak_current`) × n·dt + `leak_charge` × Ca·|V|,
    /// under HV. Only
    /// consecutive windows clean of sample-level faults take part; `changed`: the window's
    /// impedance was judged faulty.
    fn dc_balance(&mut self, w: &WindowView, trusted: bool, changed: bool) -> u16 {
        let (cfg, hw, s) = (&self.cfg, &self.sensing, &mut self.state);
        let (a, b) = hw.dc[1];
        let v = w.command;
        // a window whose impedance changed (a fault, or a step of Rs mid-window) has no
        // capacitor's Ca: its charge is taken at the last healthy one
        let ca = if changed && s.ca_prev.is_finite() {
            s.ca_prev
        } else {
            w.ca
        };
        let q = ca * v;
        let mut f = 0;
        (s.leak_g, s.leak_q) = (f64::NAN, f64::NAN);
        let span = s.dc_prev_n + s.dc_head_n;
        if trusted && s.q_prev.is_finite() && q.is_finite() && span > 0 {
            let vdc = a * (s.dc_prev + s.dc_head) / span as f64 + b;
            // Vm = Vgen − Vj: a current from the transducer into the junction makes it < 0
            let r = -vdc / hw.circuit.rm * w.dt - (q - s.q_prev);
            let m = MAX_LEAK_WINDOWS as u32;
            s.leaked[s.leaked_at as usize] = r;
            s.leaked_at = (s.leaked_at + 1) % m;
            s.leaked_n = (s.leaked_n + 1).min(cfg.leak_windows);
            if libm::fabs(v) > cfg.zero_command {
                let sign = if v > 0.0 { 1.0 } else { -1.0 };
                let floor = cfg.leak_charge * libm::fabs(q);
                let (mut sum, mut fired) = (0.0, false);
                for k in 1..=s.leaked_n {
                    sum += s.leaked[((s.leaked_at + m - k) % m) as usize] * sign;
                    let time = k as f64 * w.dt;
                    fired |= sum
                        > (cfg.leak_conductance * libm::fabs(v) + cfg.leak_current) * time + floor;
                    if k == 1 {
                        s.leak_q = sum;
                        s.leak_g = sum / (time * libm::fabs(v));
                    }
                }
                if fired {
                    f = faults::LEAK;
                }
            }
        } else {
            s.leaked_n = 0;
        }
        if trusted && q.is_finite() {
            s.q_prev = q;
            s.ca_prev = ca;
            (s.dc_prev, s.dc_prev_n) = (s.sum[1] - s.dc_head, s.n - s.dc_head_n);
        } else {
            s.q_prev = f64::NAN;
        }
        f
    }

    /// The charge the window would have leaked at the DC current of its tail (the tail's
    /// mean Vm over Rm, less the displacement current of the HV's change at the last
    /// healthy Ca), in the direction of the HV, C (NaN if the previous window is not usable):
    /// the DC state where the tail saw the impedance.
    fn tail_leak(&self, w: &WindowView) -> f64 {
        let (s, hw) = (&self.state, &self.sensing);
        let (a, b) = hw.dc[1];
        let vdc = a * s.tail_rhs[1][0] / s.tail_n as f64 + b;
        // (the window's own Ca is of the changed impedance: the last healthy one)
        let q = s.ca_prev * w.command;
        let r = -vdc / hw.circuit.rm * w.dt - (q - s.q_prev);
        if w.command < 0.0 {
            -r
        } else {
            r
        }
    }

    /// With one tone, name a loss (`BREAKDOWN` in `net`, conductance `g`, S) by its DC
    /// conduction when it starts (`dc_q`: the leaked charge of the window at the DC state
    /// where the loss was seen, C): none where `dc_loss_fraction` of `g·|V|` would show is
    /// an Rs rise ([`faults::ELECTRODE`]); the name holds while the loss lasts.
    fn name_loss(&mut self, net: u16, g: f64, w: &WindowView, dc_q: f64) -> u16 {
        let (cfg, s) = (&self.cfg, &mut self.state);
        if net & faults::BREAKDOWN == 0 || self.sensing.tones[1] != 0.0 {
            s.loss = 0;
            return net;
        }
        if s.loss == 0 {
            let floor = cfg.leak_charge * libm::fabs(w.ca * w.command) + cfg.leak_current * w.dt;
            let expect = cfg.dc_loss_fraction * g * libm::fabs(w.command) * w.dt;
            // (dc_q is NaN when the balance was not judged: then a breakdown)
            s.loss = if expect > floor && dc_q <= floor {
                faults::ELECTRODE
            } else {
                faults::BREAKDOWN
            };
        }
        (net & !faults::BREAKDOWN) | s.loss
    }

    /// Faults seen against the history (jumps, baselines); updates the history with
    /// windows that are otherwise clean.
    fn history_faults(&mut self, w: &WindowView, raw: u16) -> u16 {
        let (cfg, s) = (&self.cfg, &mut self.state);
        let mut f = 0;
        let clean = raw == 0 && w.ca.is_finite();
        let base = cfg.baseline_windows;
        // capacitance jumps against their running mean
        if clean && s.prev_ca.is_finite() {
            let d = libm::fabs(w.ca - s.prev_ca);
            if s.jump_n >= base
                && d > cfg.jump_factor * s.jump_mean + cfg.jump_floor * libm::fabs(w.ca)
            {
                f |= faults::BREAKDOWN;
            } else {
                let n = (s.jump_n + 1).min(base) as f64;
                s.jump_mean += (d - s.jump_mean) / n;
                s.jump_n = s.jump_n.saturating_add(1);
            }
        }
        s.prev_ca = if raw & faults::SAMPLE_LEVEL == 0 {
            w.ca
        } else {
            f64::NAN
        };
        // electrode resistance against its baseline
        if clean && w.rs.is_finite() {
            if s.rs_n < base {
                s.rs_sum += w.rs;
                s.rs_n += 1;
            } else {
                let rise = w.rs - s.rs_sum / s.rs_n as f64;
                let sig = if w.rs_sigma.is_finite() {
                    4.0 * w.rs_sigma
                } else {
                    0.0
                };
                if rise > cfg.rs_rise && rise > sig {
                    f |= faults::ELECTRODE;
                }
            }
        }
        // capacitance at 0 V command against its 0 V baseline
        if w.command.is_finite() && libm::fabs(w.command) <= cfg.zero_command {
            s.zero_time += w.dt;
        } else {
            s.zero_time = 0.0;
        }
        if clean && s.zero_time >= cfg.drift_settle {
            if s.ca0_n < base {
                s.ca0_sum += w.ca;
                s.ca0_n += 1;
            } else {
                let ca0 = s.ca0_sum / s.ca0_n as f64;
                if libm::fabs(w.ca / ca0 - 1.0) > cfg.drift_fraction {
                    f |= faults::DRIFT;
                }
            }
        }
        f
    }

    /// Enter, ramp, and leave the safe state.
    fn update_safe(&mut self, held: u16, w: &WindowView) {
        let (cfg, s) = (&self.cfg, &mut self.state);
        let trip = held & cfg.safe_mask != 0;
        if !s.safe && trip {
            s.safe = true;
            s.resume = false;
            s.safe_command = if w.command.is_finite() {
                w.command
            } else {
                0.0
            };
        } else if s.safe && !trip && !cfg.latch {
            s.safe = false;
            s.resume = true;
        }
        if s.safe {
            let step = cfg.ramp_rate * w.dt;
            let c = s.safe_command;
            s.safe_command = if c > 0.0 {
                (c - step).max(0.0)
            } else {
                (c + step).min(0.0)
            };
        }
    }

    /// The safe state's command for this window, V (`None` outside the safe state).
    pub fn safe_command(&self) -> Option<f64> {
        self.state.safe.then_some(self.state.safe_command)
    }

    /// Take the pending bumpless resume: `Some(command)` once after the safe state ends.
    pub fn take_resume(&mut self) -> Option<f64> {
        core::mem::take(&mut self.state.resume).then_some(self.state.safe_command)
    }

    /// Put a resume back (the controller could not take it this window).
    pub fn defer_resume(&mut self) {
        self.state.resume = true;
    }
}

/// One channel's statistics over a block of samples: extremes, sum, rail count, and the
/// run of whole 4-sample groups within `span` of each other and off the rails.
struct Scan {
    lo: f64,
    hi: f64,
    sum: f64,
    clip: u64,
    rlo: f64,
    rhi: f64,
    rlen: u64,
    stuck: bool,
}

impl Scan {
    /// Add samples `it`; `rails`: the lowest and highest code; a run of `need` samples
    /// within `span` (sample units) sets `stuck`. Four samples at a time: the run (a chain
    /// from sample to sample) steps once per four.
    #[inline]
    fn scan<I: Iterator<Item = f64>>(
        &mut self,
        mut it: I,
        rails: (f64, f64),
        span: f64,
        need: u64,
    ) {
        loop {
            let mut b = [0.0f64; 4];
            let mut m = 0;
            while m < 4 {
                match it.next() {
                    Some(v) => {
                        b[m] = v;
                        m += 1;
                    }
                    None => break,
                }
            }
            if m == 0 {
                return;
            }
            // (plain comparisons: branch-free, and the samples are finite)
            let (mut bl, mut bh, mut clip) = (f64::INFINITY, f64::NEG_INFINITY, 0u64);
            for &v in &b[..m] {
                bl = if v < bl { v } else { bl };
                bh = if v > bh { v } else { bh };
                clip += ((v <= rails.0) | (v >= rails.1)) as u64;
            }
            self.sum += (b[0] + b[1]) + (b[2] + b[3]);
            self.lo = if bl < self.lo { bl } else { self.lo };
            self.hi = if bh > self.hi { bh } else { self.hi };
            self.clip += clip;
            let (a, c) = (
                if bl < self.rlo { bl } else { self.rlo },
                if bh > self.rhi { bh } else { self.rhi },
            );
            if clip == 0 && c - a <= span {
                (self.rlo, self.rhi, self.rlen) = (a, c, self.rlen + m as u64);
            } else if clip == 0 && bh - bl <= span {
                (self.rlo, self.rhi, self.rlen) = (bl, bh, m as u64);
            } else {
                (self.rlo, self.rhi, self.rlen) = (f64::INFINITY, f64::NEG_INFINITY, 0);
            }
            self.stuck |= self.rlen >= need;
            if m < 4 {
                return;
            }
        }
    }
}

/// Solve the 4×4 system `a·x = b` by Gaussian elimination with partial pivoting
/// (`None` if singular or not finite).
#[allow(clippy::needless_range_loop)] // row/column indices of a small dense matrix
fn solve4(mut a: [[f64; 4]; 4], mut b: [f64; 4]) -> Option<[f64; 4]> {
    for k in 0..4 {
        let p = (k..4).max_by(|&i, &j| libm::fabs(a[i][k]).total_cmp(&libm::fabs(a[j][k])))?;
        let pivot = libm::fabs(a[p][k]);
        if pivot.is_nan() || pivot <= 0.0 {
            return None;
        }
        a.swap(k, p);
        b.swap(k, p);
        for i in k + 1..4 {
            let f = a[i][k] / a[k][k];
            for j in k..4 {
                a[i][j] -= f * a[k][j];
            }
            b[i] -= f * b[k];
        }
    }
    let mut x = [0.0; 4];
    for k in (0..4).rev() {
        let r: f64 = (k + 1..4).map(|j| a[k][j] * x[j]).sum();
        x[k] = (b[k] - r) / a[k][k];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chain::Chain;

    fn sensing() -> Sensing {
        let c = Circuit::SEED;
        let s = Supply::SEED;
        let ch = Chain::seed_board();
        Sensing::new(&c, &s, 1e3, [Some(ch), Some(ch)], &[1e3 / 40e3], 400, 400)
    }

    /// The defaults without the tail and DC tests (for the tests that feed ramps, whose
    /// tails and means are not a transducer's).
    fn whole_windows() -> HealthConfig {
        HealthConfig {
            tail_periods: f64::INFINITY,
            leak_conductance: f64::INFINITY,
            dc_loss_fraction: 0.0,
            ..HealthConfig::default()
        }
    }

    fn view(vnet: Complex64, vm: Complex64, ca: f64) -> WindowView {
        WindowView {
            vnet,
            vm,
            vm_tones: [Complex64::new(0.0, 0.0); MAX_TONES],
            ca,
            rs: 1.0,
            g: f64::NAN,
            rs_sigma: f64::NAN,
            command: 0.0,
            start: 0,
            dt: 0.01,
        }
    }

    /// Exact Vm phasor of the network for a transducer Rs + (Ca ∥ Rp).
    fn vm_for(h: &Sensing, rs: f64, ca: f64, rp: f64) -> Complex64 {
        let w = h.omega;
        let yd = Complex64::new(1.0 / rp, w * ca);
        let za = rs + yd.inv() + h.zsup;
        let zt = Complex64::new(0.0, -1.0 / (w * h.circuit.ct));
        let zj = za * zt / (za + zt);
        let im = Complex64::new(12.0, 0.0) / (h.circuit.rm + zj);
        im * h.circuit.rm
    }

    /// Feed 400 frames ramping from `lo` to `hi` on both channels.
    fn feed(m: &mut HealthMonitor, lo: f64, hi: f64) {
        let mut x = [0.0f64; 800];
        for i in 0..400 {
            let v = lo + (hi - lo) * (i as f64 / 399.0);
            x[2 * i] = v;
            x[2 * i + 1] = v;
        }
        m.observe(&Frames::interleaved(&x, 2).unwrap(), 0);
    }

    /// Feed 400 frames of `2048 + Re(z·e^{jωs})` (absolute samples from `start`) on both
    /// channels, with `spike` codes added to sample 200 of the Vm channel.
    fn feed_sine(m: &mut HealthMonitor, z: Complex64, start: u64, spike: f64) {
        let mut x = [0.0f64; 800];
        for i in 0..400 {
            let (c, s) = crate::phase::unit_phasor(1.0 / 40.0, start + i as u64);
            let v = 2048.0 + (z * Complex64::new(c, s)).re;
            x[2 * i] = v;
            x[2 * i + 1] = v + if i == 200 { spike } else { 0.0 };
        }
        m.observe(&Frames::interleaved(&x, 2).unwrap(), start);
    }

    #[test]
    fn network_faults_from_the_impedance() {
        let h = sensing();
        let mut m = HealthMonitor::new(whole_windows(), h).unwrap();
        let vnet = Complex64::new(12.0, 0.0);
        let cases = [
            (1.0, 200e-12, f64::INFINITY, 0),
            (1.0, 200e-12, 1e6, faults::BREAKDOWN), // tan δ = 0.80
            (1.0, 200e-12, 1e8, 0),                 // tan δ = 0.008
            (1.0, 2e-12, f64::INFINITY, faults::OPEN),
            (1.0, 200e-12, 20.0, faults::SHORT),
        ];
        for (rs, ca, rp, want) in cases {
            let vm = vm_for(&h, rs, ca, rp);
            let z = m.impedance(vnet, vm);
            let exact = rs + Complex64::new(1.0 / rp, h.omega * ca).inv();
            assert!((z - exact).norm() < 1e-6 * exact.norm(), "{z} {exact}");
            feed(&mut m, 1900.0, 2200.0);
            let got = m.classify(&view(vnet, vm, ca)) & faults::ALL;
            assert_eq!(got & want, want, "rp {rp} ca {ca}: {got:#x}");
            m.reset();
        }
    }

    #[test]
    fn raw_statistics_flag_clipping_stuck_and_bursts() {
        let h = sensing();
        let vnet = Complex64::new(12.0, 0.0);
        let vm = vm_for(&h, 1.0, 200e-12, f64::INFINITY);
        let v = view(vnet, vm, 200e-12);
        let mut m = HealthMonitor::new(whole_windows(), h).unwrap();
        // a 150-code sine, modelled by the previous window: a 140-code spike passes, 160 not
        let z = Complex64::new(90.0, -120.0);
        let mut tones = [Complex64::new(0.0, 0.0); MAX_TONES];
        tones[0] = z;
        let vt = WindowView {
            vm_tones: tones,
            ..v
        };
        let mut got = [0u16; 4];
        for (k, (g, spike)) in got.iter_mut().zip([0.0, 0.0, 140.0, 160.0]).enumerate() {
            feed_sine(&mut m, z, 400 * k as u64, spike);
            *g = m.classify(&vt) & faults::HV_TRANSIENT;
        }
        assert_eq!(got, [0, 0, 0, faults::HV_TRANSIENT]);
        m.reset();
        feed(&mut m, 1900.0, 2200.0);
        assert_eq!(m.classify(&v) & faults::ALL, 0);
        m.reset();
        feed(&mut m, 2048.0, 2049.0); // 1 LSB = 0.61 mV < 2 mV
        assert_eq!(m.classify(&v) & faults::ALL, faults::STUCK);
        m.reset();
        feed(&mut m, 0.0, 4095.0); // one sample at each rail of 400: 0.5 % < 10 %
        assert_eq!(m.classify(&v) & faults::CLIPPED, 0);
        m.reset();
        for _ in 0..5 {
            feed(&mut m, 0.0, 4095.0); // 5 + 5 of 2000 samples: 0.5 %
        }
        feed(&mut m, 0.0, 0.0); // + 400 at the rail (stuck too)
        assert_eq!(m.classify(&v) & faults::CLIPPED, faults::CLIPPED);
    }

    #[test]
    fn flags_clear_after_clear_windows_and_the_safe_state_ramps() {
        let h = sensing();
        let cfg = HealthConfig {
            clear_windows: 3,
            latch: false,
            ramp_rate: 1000.0,
            ..whole_windows()
        };
        let mut m = HealthMonitor::new(cfg, h).unwrap();
        let vnet = Complex64::new(12.0, 0.0);
        let good = vm_for(&h, 1.0, 200e-12, f64::INFINITY);
        let bad = vm_for(&h, 1.0, 200e-12, 1e5);
        let mut v = view(vnet, bad, 200e-12);
        v.command = 50.0;
        let mut seen = [0u16; 8];
        for (k, s) in seen.iter_mut().enumerate() {
            feed(&mut m, 1900.0, 2200.0);
            v.vm = if k < 2 { bad } else { good };
            *s = m.classify(&v);
            if let Some(c) = m.safe_command() {
                // 1000 V/s × 10 ms = 10 V per window from 50 V
                assert_eq!(c, (50.0 - 10.0 * (k + 1) as f64).max(0.0));
            }
        }
        let bd = seen.map(|f| f & faults::BREAKDOWN != 0);
        // fires in windows 0-1, held through the next 2 clean ones, clear from window 4
        assert_eq!(bd, [true, true, true, true, false, false, false, false]);
        let safe = seen.map(|f| f & faults::SAFE_STATE != 0);
        assert_eq!(safe, [true, true, true, true, false, false, false, false]);
        assert_eq!(m.take_resume(), Some(10.0));
        assert_eq!(m.take_resume(), None);
        // latched: stays safe until cleared
        let mut m = HealthMonitor::new(HealthConfig { latch: true, ..cfg }, h).unwrap();
        for k in 0..8 {
            feed(&mut m, 1900.0, 2200.0);
            v.vm = if k < 1 { bad } else { good };
            m.classify(&v);
        }
        assert_eq!(m.safe_command(), Some(0.0));
        m.clear_latch();
        assert!(!m.is_safe());
        assert_eq!(m.take_resume(), Some(0.0));
    }

    #[test]
    fn baselines_drift_and_electrode() {
        let h = sensing();
        let cfg = HealthConfig {
            rs_rise: 100.0,
            drift_settle: 0.05,
            baseline_windows: 4,
            clear_windows: 1,
            ..whole_windows()
        };
        let mut m = HealthMonitor::new(cfg, h).unwrap();
        let vnet = Complex64::new(12.0, 0.0);
        let vm = vm_for(&h, 1.0, 200e-12, f64::INFINITY);
        let mut v = view(vnet, vm, 200e-12);
        let run = |m: &mut HealthMonitor, v: &WindowView| {
            feed(m, 1900.0, 2200.0);
            m.classify(v)
        };
        for _ in 0..12 {
            assert_eq!(run(&mut m, &v), 0);
        }
        v.ca = 220e-12; // +10 % at 0 V
        assert_eq!(run(&mut m, &v), faults::DRIFT);
        v.command = 3000.0; // not at 0 V: not compared
        assert_eq!(run(&mut m, &v), 0);
        v.rs = 150.0;
        assert_eq!(run(&mut m, &v), faults::ELECTRODE);
        v.rs_sigma = 50.0; // 4σ = 200 Ω > 149 Ω rise
        assert_eq!(run(&mut m, &v), 0);
    }

    #[test]
    fn capacitance_jumps_against_their_running_mean() {
        let h = sensing();
        let cfg = HealthConfig {
            jump_factor: 10.0,
            jump_floor: 0.01,
            baseline_windows: 8,
            clear_windows: 1,
            ..whole_windows()
        };
        let vnet = Complex64::new(12.0, 0.0);
        let vm = vm_for(&h, 1.0, 200e-12, f64::INFINITY);
        // ±0.1 pF of noise: mean |ΔCa| 0.2 pF, threshold 10 × 0.2 + 2 = 4 pF
        for (spur, want) in [(3e-12, [false; 2]), (5e-12, [true; 2])] {
            let mut m = HealthMonitor::new(cfg, h).unwrap();
            let mut got = [false; 24];
            for (k, g) in got.iter_mut().enumerate() {
                let noise = if k % 2 == 0 { 0.1e-12 } else { -0.1e-12 };
                let s = if k == 20 { spur } else { 0.0 };
                feed(&mut m, 1900.0, 2200.0);
                let f = m.classify(&view(vnet, vm, 200e-12 + noise + s));
                *g = f & faults::BREAKDOWN != 0;
            }
            // the jump in (window 20) and back out (21), nothing else
            assert_eq!(&got[20..22], &want, "spur {spur}");
            assert!(!got[..20].iter().chain(&got[22..]).any(|&b| b));
        }
    }

    #[test]
    fn the_tail_fit_recovers_the_tone_under_a_slope_and_rejects_a_burst() {
        let h = sensing();
        let mut m = HealthMonitor::new(whole_windows(), h).unwrap();
        m.cfg.tail_periods = 1.0; // the last 40 samples of each 400-sample window
        let z = Complex64::new(90.0, -120.0);
        let frames = |spike: f64| {
            let mut x = [0.0f64; 800];
            for i in 0..400 {
                let (c, s) = crate::phase::unit_phasor(1.0 / 40.0, 400 + i as u64);
                let v = 2048.0 + (z * Complex64::new(c, s)).re + 0.3 * i as f64;
                x[2 * i] = v;
                x[2 * i + 1] = v + if i == 390 { spike } else { 0.0 };
            }
            x
        };
        m.state.tail_from = 800 - 40; // the second window, [400, 800)
        let x = frames(0.0);
        m.observe(&Frames::interleaved(&x, 2).unwrap(), 400);
        let (vnet, vm) = m.tail_phasors(0).unwrap();
        for (got, k) in [(vnet, h.deembed[0]), (vm, h.deembed[1])] {
            let want = z * k;
            assert!((got - want).norm() < 1e-9 * want.norm(), "{got} {want}");
        }
        // an 80-code spike in the tail: rms ≈ 12 codes about the fit > 5 % of 150 codes
        m.reset();
        m.state.tail_from = 800 - 40;
        let x = frames(80.0);
        m.observe(&Frames::interleaved(&x, 2).unwrap(), 400);
        assert!(m.tail_phasors(0).is_none());
    }

    #[test]
    fn a_frozen_run_of_a_quarter_period_is_stuck_but_not_at_a_rail() {
        let h = sensing();
        let mut m = HealthMonitor::new(whole_windows(), h).unwrap();
        let v = view(Complex64::new(12.0, 0.0), Complex64::new(0.1, 0.0), 200e-12);
        // a 150-code sine frozen for its last `len` samples: 10 samples is a quarter period,
        // counted in whole groups of four (so 13 frozen samples always hold 10)
        for (len, code, want) in [
            (9, 2000.0, 0),
            (13, 2000.0, faults::STUCK),
            (50, 0.0, faults::CLIPPED),
        ] {
            m.reset();
            let mut x = [0.0f64; 800];
            for i in 0..400 {
                let (_, s) = crate::phase::unit_phasor(1.0 / 40.0, i as u64);
                x[2 * i] = 2048.0 + 150.0 * s;
                x[2 * i + 1] = if i >= 400 - len {
                    code
                } else {
                    2048.0 + 150.0 * s
                };
            }
            m.observe(&Frames::interleaved(&x, 2).unwrap(), 0);
            let got = m.classify(&v) & (faults::STUCK | faults::CLIPPED);
            assert_eq!(got, want, "frozen {len} at {code}");
        }
    }

    #[test]
    fn the_dc_balance_names_a_leak_and_not_a_moving_charge() {
        let h = sensing();
        let cfg = HealthConfig {
            clear_windows: 1,
            leak_windows: 1,
            tail_periods: f64::INFINITY,
            ..HealthConfig::default()
        };
        let (a, b) = h.dc[1];
        // the Vm code whose chain-input DC is −I·Rm (a current I into the junction)
        let code = |i: f64| (-i * h.circuit.rm - b) / a;
        let mut m = HealthMonitor::new(cfg, h).unwrap();
        let vm = vm_for(&h, 1.0, 200e-12, f64::INFINITY);
        let mut v = view(Complex64::new(12.0, 0.0), vm, 200e-12);
        v.command = 1000.0;
        let ramp = |m: &mut HealthMonitor, level: f64| {
            let mut x = [0.0f64; 800];
            for i in 0..400 {
                let saw = 7.5 * ((i % 40) as f64 - 19.5); // zero mean
                x[2 * i] = 2048.0 + saw;
                x[2 * i + 1] = level + saw;
            }
            m.observe(&Frames::interleaved(&x, 2).unwrap(), 0);
        };
        // Q = 200 pF × 1 kV = 200 nC: the threshold is 5 nS × 1 kV × 10 ms + 0.15 Q + 1 µA ×
        // 10 ms = 90 nC, i.e. 9 µA; a Ca rising by 200 pF at 1 kV in 10 ms carries 20 µA
        for (i, dca, want) in [
            (0.0, 0.0, 0),
            (5e-6, 0.0, 0),
            (12e-6, 0.0, faults::LEAK),
            (20e-6, 200e-12, 0),
        ] {
            m.reset();
            for _ in 0..3 {
                ramp(&mut m, code(i));
                m.classify(&v);
            }
            let mut w = v;
            w.ca += dca;
            ramp(&mut m, code(i));
            assert_eq!(m.classify(&w) & faults::LEAK, want, "{i} A, ΔCa {dca}");
            let g = m.state().leak_g;
            assert!((g * 1000.0 - (i - dca * 1000.0 / 0.01)).abs() < 1e-7, "{g}");
        }
    }

    #[test]
    fn solve4_solves() {
        let a = [
            [4.0, 1.0, 0.0, 2.0],
            [1.0, 3.0, 1.0, 0.0],
            [0.0, 1.0, 5.0, 1.0],
            [2.0, 0.0, 1.0, 6.0],
        ];
        let x = [1.0, -2.0, 0.5, 3.0];
        let b = core::array::from_fn(|i| (0..4).map(|j| a[i][j] * x[j]).sum());
        let got = solve4(a, b).unwrap();
        assert!(got.iter().zip(&x).all(|(g, w)| (g - w).abs() < 1e-12));
        assert!(solve4([[0.0; 4]; 4], b).is_none());
    }

    #[test]
    fn configuration_is_validated_by_name() {
        let bad = [
            HealthConfig {
                clip_fraction: 0.0,
                ..Default::default()
            },
            HealthConfig {
                stuck_span: f64::NAN,
                ..Default::default()
            },
            HealthConfig {
                max_tan_delta: -1.0,
                ..Default::default()
            },
            HealthConfig {
                clear_windows: 0,
                ..Default::default()
            },
            HealthConfig {
                ramp_rate: 0.0,
                ..Default::default()
            },
        ];
        for (c, n) in [
            (
                HealthConfig {
                    tail_residual: 0.0,
                    ..Default::default()
                },
                "tail_residual",
            ),
            (
                HealthConfig {
                    leak_windows: 33,
                    ..Default::default()
                },
                "leak_windows",
            ),
            (
                HealthConfig {
                    dc_loss_fraction: 1.0,
                    ..Default::default()
                },
                "dc_loss_fraction",
            ),
            (
                HealthConfig {
                    stuck_periods: f64::NAN,
                    ..Default::default()
                },
                "stuck_periods",
            ),
        ] {
            assert_eq!(HealthMonitor::new(c, sensing()).unwrap_err().parameter(), n);
        }
        let names = [
            "clip_fraction",
            "stuck_span",
            "max_tan_delta",
            "clear_windows",
            "ramp_rate",
        ];
        for (c, n) in bad.iter().zip(names) {
            assert_eq!(
                HealthMonitor::new(*c, sensing()).unwrap_err().parameter(),
                n
            );
        }
    }
}
