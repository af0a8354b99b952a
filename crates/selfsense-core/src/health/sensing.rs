//! What the monitor is given: the hardware at construction, the window at each classification.

use super::*;
use crate::chain::Chain;
use crate::circuit::{Circuit, Supply};
use num_complex::Complex64;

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
        let rails = chains.map(|c| c.map(|c| c.adc.code_range()));
        let one = Complex64::new(1.0, 0.0);
        let deembed = chains.map(|c| c.map_or(one, |c| c.input_phasor(one, f)));
        // DC: the low-pass passes it at unit gain; the level shift and the voltage of code
        // 0 come off before the gain
        let dc = chains.map(|c| {
            c.map_or((1.0, 0.0), |c| {
                let k = c.gain * c.attenuation;
                (c.adc.lsb() / k, (c.adc.volts_at_zero() - c.offset) / k)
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
    pub(super) fn tail_len(&self, cfg: &HealthConfig) -> u64 {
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
    pub(super) fn stuck_len(&self, cfg: &HealthConfig) -> u64 {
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
