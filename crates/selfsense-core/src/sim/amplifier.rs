//! HV amplifier models (command to HV output), stepped once per integration substep; their
//! small-signal output network is the board's [`crate::circuit::Supply`].
//!
//! * [`Amplifier::Ideal`]: `vhv = gain · command` (a waveform given directly in volts).
//! * [`Amplifier::Trek`]: a Trek 50/12-like amplifier: `gain · command` through a first-order
//!   small-signal bandwidth, a slew-rate limit and an output-current limit. The current
//!   limit is applied as a slew limit `i_limit / C_load`, with `C_load` the series
//!   capacitance the source drives (Cf, Ca and Ct in series) at the present Ca.
//! * [`Amplifier::Emco`]: an EMCO C80-like DC-DC converter: `gain · control` (clamped to
//!   `[0, v_max]`) after a dead time, an active first-order rise (time constant
//!   `tau_rise`; 10-90 % rise = 2.197·tau_rise) and a passive first-order fall
//!   (`tau_fall`): it cannot sink current, so the output decays through its bleeder and load.
//!   Ripple and the oscillation near its maximum are supply noise (see `noise`).
use crate::error::check;
use crate::error::{CoreError, Result};

/// Capacity of the EMCO dead-time delay line (slots).
pub const DELAY_SLOTS: usize = 4096;
/// Time resolution of the EMCO dead time, s.
pub const DELAY_RESOLUTION: f64 = 50e-6;

/// Trek 50/12-like amplifier.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trek {
    /// Voltage gain, V/V (5000).
    pub gain: f64,
    /// Slew-rate limit, V/s (350e6).
    pub slew: f64,
    /// First-order small-signal bandwidth, Hz (assumed 20 kHz).
    pub bandwidth: f64,
    /// Output-current limit, A (12e-3).
    pub i_limit: f64,
    /// Output range limit, V (±10 kV).
    pub v_max: f64,
}

/// EMCO C80-like converter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Emco {
    /// Gain from the 0-5 V control input, V/V (≈ 1600).
    pub gain: f64,
    /// Dead time, s (17-90 ms measured).
    pub dead_time: f64,
    /// Rise time constant, s (10-90 % rise 56-122 ms → 25-56 ms).
    pub tau_rise: f64,
    /// Passive fall time constant, s (10-90 % fall 0.4-1.3 s → 0.18-0.6 s).
    pub tau_fall: f64,
    /// Largest output, V (8 kV).
    pub v_max: f64,
}

/// The HV source model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Amplifier {
    /// `vhv = gain · command`.
    Ideal {
        /// V/V
        gain: f64,
    },
    /// Trek 50/12-like.
    Trek(Trek),
    /// EMCO C80-like.
    Emco(Emco),
}

impl Trek {
    /// The output the amplifier settles to for `command`: gain times the command, within
    /// ±`v_max`, V.
    #[inline(always)]
    pub fn target(&self, command: f64) -> f64 {
        (self.gain * command).clamp(-self.v_max, self.v_max)
    }

    /// Trek 50/12 figures (the bandwidth is an assumption).
    pub const DEFAULT: Trek = Trek {
        gain: 5000.0,
        slew: 350e6,
        bandwidth: 20e3,
        i_limit: 12e-3,
        v_max: 10e3,
    };
}

impl Emco {
    /// Mid-range of the measured EMCO C80 figures.
    pub const DEFAULT: Emco = Emco {
        gain: 1600.0,
        dead_time: 40e-3,
        tau_rise: 40e-3,
        tau_fall: 0.35,
        v_max: 8e3,
    };
}

impl Amplifier {
    /// Check the fields, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        match self {
            Amplifier::Ideal { gain } => {
                if gain.is_finite() {
                    Ok(())
                } else {
                    Err(CoreError::range(
                        "gain",
                        *gain,
                        "finite",
                        f64::MIN,
                        f64::MAX,
                    ))
                }
            }
            Amplifier::Trek(t) => {
                check::positive("gain", t.gain)?;
                check::positive("slew", t.slew)?;
                if t.bandwidth.is_nan() || t.bandwidth <= 0.0 {
                    return Err(CoreError::range(
                        "bandwidth",
                        t.bandwidth,
                        "0 < bandwidth <= inf",
                        0.0,
                        f64::INFINITY,
                    ));
                }
                if t.i_limit.is_nan() || t.i_limit <= 0.0 {
                    return Err(CoreError::range(
                        "i_limit",
                        t.i_limit,
                        "0 < i_limit <= inf",
                        0.0,
                        f64::INFINITY,
                    ));
                }
                check::positive("v_max", t.v_max)
            }
            Amplifier::Emco(e) => {
                check::positive("gain", e.gain)?;
                let max_dead = DELAY_RESOLUTION * (DELAY_SLOTS - 1) as f64;
                if !(e.dead_time >= 0.0 && e.dead_time <= max_dead) {
                    return Err(CoreError::range(
                        "dead_time",
                        e.dead_time,
                        "0 <= dead_time <= 0.2 s",
                        0.0,
                        max_dead,
                    ));
                }
                check::positive("tau_rise", e.tau_rise)?;
                check::positive("tau_fall", e.tau_fall)?;
                check::positive("v_max", e.v_max)
            }
        }
    }
}

/// Runtime state of the supply.
#[derive(Clone, Debug)]
pub(crate) struct AmplifierState {
    kind: Amplifier,
    h: f64,
    v: f64,
    // Trek: ramp-invariant first-order pole, y⁺ = y + k_bw·(u0 − y) + w_bw·(u1 − u0)
    k_bw: f64,
    w_bw: f64,
    /// target at the start of the next substep (Trek)
    u0: f64,
    // EMCO
    k_rise: f64,
    k_fall: f64,
    ring: [f64; DELAY_SLOTS],
    head: usize,
    delay: usize,
    every: u32,
    count: u32,
}

impl AmplifierState {
    /// `h`: substep, s.
    pub fn new(kind: Amplifier, h: f64) -> Self {
        let mut s = AmplifierState {
            kind,
            h,
            v: 0.0,
            k_bw: 1.0,
            w_bw: 1.0,
            u0: 0.0,
            k_rise: 1.0,
            k_fall: 1.0,
            ring: [0.0; DELAY_SLOTS],
            head: 0,
            delay: 0,
            every: 1,
            count: 0,
        };
        match kind {
            Amplifier::Trek(t) => {
                // exact for a command linear inside the substep (ramp-invariant), so the
                // model's output does not depend on the substep count
                if t.bandwidth.is_finite() {
                    let ah = core::f64::consts::TAU * t.bandwidth * h;
                    s.k_bw = -libm::expm1(-ah);
                    s.w_bw = 1.0 - s.k_bw / ah;
                }
            }
            Amplifier::Emco(e) => {
                s.every = libm::round(DELAY_RESOLUTION / h).max(1.0) as u32;
                let slot = s.every as f64 * h;
                s.delay = (libm::round(e.dead_time / slot) as usize).min(DELAY_SLOTS - 1);
                s.k_rise = 1.0 - libm::exp(-h / e.tau_rise);
                s.k_fall = 1.0 - libm::exp(-h / e.tau_fall);
            }
            Amplifier::Ideal { .. } => {}
        }
        s
    }

    /// Settle to the steady output for a constant `command` (delay line filled).
    pub fn settle(&mut self, command: f64) {
        self.v = self.target(command);
        self.u0 = self.v;
        if let Amplifier::Emco(_) = self.kind {
            self.ring = [command; DELAY_SLOTS];
        }
    }

    #[inline(always)]
    fn target(&self, command: f64) -> f64 {
        match self.kind {
            Amplifier::Ideal { gain } => gain * command,
            Amplifier::Trek(t) => t.target(command),
            Amplifier::Emco(e) => (e.gain * command).clamp(0.0, e.v_max),
        }
    }

    /// Present output, V.
    #[inline(always)]
    pub fn output(&self) -> f64 {
        self.v
    }

    /// Advance one substep with `command` at its end; `elastance` is the inverse of the
    /// series capacitance the source drives, 1/F. Returns the output at the end of the
    /// substep.
    #[inline(always)]
    pub fn step(&mut self, command: f64, elastance: f64) -> f64 {
        match self.kind {
            Amplifier::Ideal { gain } => self.v = gain * command,
            Amplifier::Trek(t) => self.trek_step(&t, command, elastance),
            Amplifier::Emco(_) => {
                self.count += 1;
                if self.count >= self.every {
                    self.count = 0;
                    self.head = (self.head + 1) % DELAY_SLOTS;
                    self.ring[self.head] = command;
                }
                let delayed = self.ring[(self.head + DELAY_SLOTS - self.delay) % DELAY_SLOTS];
                let target = self.target(delayed);
                let k = if target > self.v {
                    self.k_rise
                } else {
                    self.k_fall
                };
                self.v += (target - self.v) * k;
            }
        }
        self.v
    }

    /// The Trek model's substep (see [`AmplifierState::step`]).
    #[inline(always)]
    fn trek_step(&mut self, t: &Trek, command: f64, elastance: f64) {
        let target = t.target(command);
        let dv = (self.u0 - self.v) * self.k_bw + (target - self.u0) * self.w_bw;
        self.u0 = target;
        let lim = t.slew.min(t.i_limit * elastance) * self.h;
        self.v += dv.clamp(-lim, lim);
    }

    /// The Trek parameters, if the model is the Trek one.
    #[inline(always)]
    pub fn trek(&self) -> Option<Trek> {
        match self.kind {
            Amplifier::Trek(t) => Some(t),
            _ => None,
        }
    }

    /// [`AmplifierState::step`] for a Trek model `t` (the model's own parameters, from
    /// [`AmplifierState::trek`]), without the dispatch on the kind.
    #[inline(always)]
    pub fn step_trek(&mut self, t: &Trek, command: f64, elastance: f64) -> f64 {
        self.trek_step(t, command, elastance);
        self.v
    }
}
