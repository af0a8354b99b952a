//! The thresholds and safe-state settings of the monitor, and their validation.

use super::*;
use crate::error::{check, CoreError, Result};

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_validate() {
        assert_eq!(HealthConfig::default().validate(), Ok(()));
    }
}
