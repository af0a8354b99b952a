//! Time-domain simulation of the self-sensing set-up (seed Fig. 1d / S1): what the board's
//! two ADC channels would record.
//!
//! * [`network`]: the sensing network (Rm, Ct + Zener clamp, transducer Rs–(Ca(t) ∥ Rp(t))
//!   in charge form, supply output network Rpp ∥ (Rps + Cf)) as a 3-state ODE.
//! * [`source`]: drift-free sine generator (several tones, optional DDS quantisation).
//! * [`supply`]: HV supplies (ideal, Trek 50/12-like, EMCO C80-like).
//! * `adc_chain`: the [`Chain`]'s low-pass discretised exactly, ADC quantisation.
//! * [`noise`]: seeded xoshiro256++, noise settings.
//!
//! [`Simulator`] streams blocks: state (network, chains, supply, oscillators, generator)
//! is carried across calls, sample `s` of the stream is the same whatever the block sizes,
//! and nothing allocates per sample.
//!
//! ## Integrator
//! TR-BDF2 (γ = 2 − √2: a trapezoidal stage to `t + γh`, then BDF2 to `t + h`), L-stable
//! and second order, with `substeps` steps per ADC sample. Both stages solve
//! `(I − (γ/2)·h·A) x = r` in closed form ([`network`]'s `Stepper`: only the column of A
//! that holds 1/Ca changes with time, so its cofactors are constants); `h·f` at a substep
//! start is taken from the previous BDF2 stage's equation. Between samples 1/Ca, 1/Rp and the
//! HV are linear, the command linear between the instants it is given at (samples or
//! substep ends, [`Input::Substeps`]); the generator and the ripple are exact at every stage
//! point. The Zener clamp is piecewise linear and taken implicitly (its region is re-solved
//! until consistent); a substep whose three points do not share one clamp region is redone
//! as 16 micro steps of the two-stage L-stable SDIRK of Alexander (γ = 1 − 1/√2, each
//! stage L-stable), which resolves the switching (measured against ngspice: 2.4e-5 RMS
//! through a clamped 1 kV step). The loop Ct–Rs–Ca–Rps–Cf has a time constant of
//! nanoseconds, far below the step: an L-stable method damps it in one step instead of
//! ringing (the trapezoidal rule alone would).
//!
//! The kernel runs in blocks of `plan::BLOCK` substeps: what depends on the inputs alone
//! (inputs at the stage points, generator, supply and noise, reference channel, the exact
//! tones' terms, each substep composed into one affine map of its start) is prepared for
//! the block in vectorised loops (`plan`), then `Simulator::advance_block` carries the
//! state through it sequentially: one 3×3 mat-vec per substep while the junction stays
//! inside the clamp, both stages in turn (`Simulator::general_substep`) otherwise.
//!
//! Measured steady-state error of the Vm phasor against the exact AC solution (seed
//! network, Ca = 200 pF): ≈ 0.032·(2πf·h)²: 1.3e-4 / 3.1e-5 / 7.8e-6 at 1 MHz, 10 kHz with
//! 1 / 2 / 4 substeps; 1.1e-3 / 6.4e-5 / 1.0e-5 at 40 kHz, 1 kHz with 1 / 4 / 10.
pub(crate) mod adc_chain;
pub mod amplifier;
pub mod network;
pub mod noise;
mod plan;
pub mod source;
mod split;
#[cfg(test)]
mod tests;

use crate::board::Board;
use crate::error::{CoreError, Result};
use crate::phase::unit_phasor;
use adc_chain::ChainState;
use amplifier::AmplifierState;
pub use amplifier::{Amplifier, Emco, Trek};
pub use network::Network;
use network::{matvec, Coeffs, Stepper};
use noise::Lut;
pub use noise::{Noise, Table, Xoshiro256pp};
use num_complex::Complex64;
use plan::{affine_at, Plan, BLOCK};
pub use source::{Dds, Generator, Tone, MAX_TONES};
use source::{GenState, Osc, MAX_SUBSTEPS, POINTS};
use split::{re3, ToneResponse};

/// γ of TR-BDF2.
pub const GAMMA: f64 = 2.0 - core::f64::consts::SQRT_2;
const D: f64 = GAMMA / 2.0;
const K1: f64 = 1.0 / (GAMMA * (2.0 - GAMMA));
/// Micro steps per substep when the Zener clamp switches inside it.
const MICRO: usize = 16;
const K2: f64 = (1.0 - GAMMA) * (1.0 - GAMMA) / (GAMMA * (2.0 - GAMMA));

/// Everything the simulator needs, fixed for a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// The set-up: network, supply network, clamp, the Vnet and Vm channels' chains and ADCs
    /// (each sample's codes are written in that order, (Vnet, Vm)) and the sample rate
    /// `board.fs`.
    pub board: Board,
    /// Integration substeps per ADC sample (1-32).
    pub substeps: usize,
    /// The sine generator (Vnet).
    pub generator: Generator,
    /// The HV amplifier (command to HV output; its output network is `board.supply`).
    pub amplifier: Amplifier,
    /// Noise settings.
    pub noise: Noise,
    /// Integrate the sensing tones' response exactly (the state split of [`split`]:
    /// the integrator's error then no longer applies to the tones). Ignored with DDS
    /// quantisation (the DDS output is not a pure tone).
    pub exact_tones: bool,
}

impl SimConfig {
    /// Check every part, naming the first bad parameter.
    pub fn validate(&self) -> Result<()> {
        self.board.validate()?;
        if !(1..=MAX_SUBSTEPS).contains(&self.substeps) {
            return Err(CoreError::range(
                "substeps",
                self.substeps as f64,
                "1 <= substeps <= 32",
                1.0,
                MAX_SUBSTEPS as f64,
            ));
        }
        self.network().validate()?;
        for c in [&self.board.vnet, &self.board.vm] {
            // the simulator writes unsigned 32-bit codes
            let top = u32::MAX as f64 - c.adc.max_code();
            let off = c.adc.offset_code as f64;
            if !(0.0..=top).contains(&off) {
                return Err(CoreError::range(
                    "offset_code",
                    off,
                    "0 <= offset_code <= 2^32 - 2^bits (the simulator writes unsigned 32-bit codes)",
                    0.0,
                    top,
                ));
            }
        }
        self.generator.validate(self.board.fs)?;
        self.amplifier.validate()?;
        self.noise.validate(self.board.fs * self.substeps as f64)
    }

    /// The simulator's view of the board's network.
    pub fn network(&self) -> Network {
        Network::from_board(&self.board)
    }
}

/// A per-sample input: one value for the whole block, one value per sample (the value
/// at that sample's instant; between instants inputs are interpolated linearly), or, for
/// the command only, one value per integration substep (the value at each substep's end,
/// linear inside the substep), so that a drive with content above the sample rate (a
/// replayed supply recording, a step between two samples) reaches the network as it is
/// instead of sampled at the ADC instants.
#[derive(Debug, Clone, Copy)]
pub enum Input<'a> {
    /// Constant over the block.
    Const(f64),
    /// One value per sample of the block.
    Samples(&'a [f64]),
    /// `substeps` values per sample of the block: value `k·substeps + j` holds at the end of
    /// substep `j` of sample `k`, the instant `(s_k − 1 + (j + 1)/substeps)/fs` of sample
    /// `s_k` (the last of each sample is at the sample's own instant). Accepted for
    /// [`Inputs::command`] only.
    Substeps(&'a [f64]),
}

impl Input<'_> {
    /// The value at sample `k`'s instant (`m` substeps per sample).
    #[inline(always)]
    fn at(&self, k: usize, m: usize) -> f64 {
        match *self {
            Input::Const(v) => v,
            Input::Samples(a) => a[k],
            Input::Substeps(a) => a[k * m + m - 1],
        }
    }

    fn check(
        &self,
        name: &'static str,
        n: usize,
        m: usize,
        ok: impl Fn(f64) -> bool,
        rule: &'static str,
    ) -> Result<()> {
        match *self {
            Input::Const(v) => {
                if !ok(v) {
                    return Err(CoreError::range(name, v, rule, 0.0, f64::INFINITY));
                }
            }
            Input::Samples(a) | Input::Substeps(a) => {
                let (expected, what) = match self {
                    Input::Substeps(_) => (n.saturating_mul(m), "values (one per substep)"),
                    _ => (n, "samples"),
                };
                if a.len() != expected {
                    return Err(CoreError::Shape {
                        name,
                        what,
                        expected,
                        got: a.len(),
                    });
                }
                // branch-free count of good values first (vectorises); locate the culprit
                // only on failure
                if a.iter().map(|v| ok(*v) as usize).sum::<usize>() != a.len() {
                    let i = a.iter().position(|v| !ok(*v)).unwrap_or(0);
                    if a[i].is_nan() || (name != "rp" && a[i].is_infinite()) {
                        return Err(CoreError::NotFinite { name, index: i });
                    }
                    return Err(CoreError::range(name, a[i], rule, 0.0, f64::INFINITY));
                }
            }
        }
        Ok(())
    }
}

/// The inputs of one block.
#[derive(Debug, Clone, Copy)]
pub struct Inputs<'a> {
    /// Amplifier command (volts for [`Amplifier::Ideal`] with gain 1; the amplifier's input
    /// volts for Trek and EMCO).
    pub command: Input<'a>,
    /// Transducer capacitance Ca, F (> 0).
    pub ca: Input<'a>,
    /// Transducer parallel resistance Rp, Ω (> 0, `inf` for none); interpolated in
    /// conductance.
    pub rp: Input<'a>,
}

/// Optional per-sample recordings of internals, each `n` long.
#[derive(Debug, Default)]
pub struct Record<'a> {
    /// Junction voltage vj, V.
    pub vj: Option<&'a mut [f64]>,
    /// Amplifier output node vo, V.
    pub vo: Option<&'a mut [f64]>,
    /// Transducer series current ia (j → o), A.
    pub ia: Option<&'a mut [f64]>,
    /// HV source voltage (supply model + supply noise), V.
    pub vhv: Option<&'a mut [f64]>,
    /// Vm = vg − vj at the chain input, V.
    pub vm: Option<&'a mut [f64]>,
    /// Generator voltage vg (Vnet), V.
    pub vg: Option<&'a mut [f64]>,
    /// Charge on Ca, C.
    pub q: Option<&'a mut [f64]>,
}

/// The BDF2 stage of substep `q` of the prepared block from the substep's start `x` and
/// its TR stage `xg`: its history term `r2` (kept for the next substep's `h·f`) and its
/// whole right-hand side.
#[inline(always)]
fn bdf2_rhs(p: &Plan, q: usize, x: &[f64; 3], xg: &[f64; 3]) -> ([f64; 3], [f64; 3]) {
    let r2 = [
        K1 * xg[0] - K2 * x[0],
        K1 * xg[1] - K2 * x[1],
        K1 * xg[2] - K2 * x[2],
    ];
    let b1 = [
        r2[0] + p.b1c[0][q],
        r2[1] + p.b1c[1][q],
        r2[2] + p.b1c[2][q],
    ];
    (r2, b1)
}

/// How a substep gets `d·h·f` at its start (the TR stage's explicit half).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mode {
    /// From the previous BDF2 stage's equation, which was solved with the clamp off:
    /// the substep is then one affine map of its start (`Plan::tm`, `Plan::tv`).
    Fast,
    /// From the previous BDF2 stage's right-hand side `r2p` (that stage was clamped).
    Rhs,
    /// Evaluated at the state (after construction, `settle` or micro steps).
    Reset,
}

/// The stages of a substep redone with the Zener clamp ([`Simulator::clamped_substep`]).
struct Clamped {
    xg: [f64; 3],
    r2: [f64; 3],
    x1: [f64; 3],
    /// Vm at the TR point when the substep was redone in micro steps.
    vmg: Option<f64>,
}

/// The error of a simulated state that overflowed to NaN or inf.
const OVERFLOW: CoreError = CoreError::NonPhysical {
    name: "config",
    reason: "the simulated state overflowed to NaN/inf: fs, the supply or the network is \
             outside the simulator's numeric range",
};

/// The block-streaming simulator.
#[derive(Clone, Debug)]
pub struct Simulator {
    cfg: SimConfig,
    co: Coeffs,
    stepper: Stepper,
    micro: Stepper,
    m: usize,
    h: f64,
    offsets: [f64; MAX_SUBSTEPS * POINTS],
    gen: GenState,
    ripple: Option<Osc>,
    amplifier: AmplifierState,
    sig: ChainState,
    refc: ChainState,
    rng: Xoshiro256pp,
    // state at the last emitted sample
    x: [f64; 3],
    s: u64,
    started: bool,
    prev_cmd: f64,
    prev_c: f64,
    prev_gp: f64,
    prev_vg: f64,
    prev_vhv: f64,
    inv_cf: f64,
    prev_smooth: f64,
    lf_state: f64,
    prev_amp: f64,
    /// rhs of the last BDF2 stage (kept when the stage was clamped), and how the next
    /// substep gets `d·h·f` at its start
    r2p: [f64; 3],
    mode: Mode,
    lf_a: f64,
    lf_b: f64,
    amp_sigma: f64,
    supply_scale: f64,
    lf_lut: Lut,
    ripple_lut: Lut,
    /// Tones integrated exactly (0: split off), their response constants, the phasor
    /// `X` per volt at the last emitted sample and the tone phasor at the instant of `x`
    /// (`x` holds the rest only, see [`split`]).
    n_split: usize,
    resp: [ToneResponse; MAX_TONES],
    xp: [[Complex64; 3]; MAX_TONES],
    ex: [Complex64; MAX_TONES],
    /// d·e at the point where the last BDF2 stage equation (`r2p`) holds
    de_end: [f64; 3],
    /// per tone: phasor at the sample start and the change of X over the sample
    tz: [Complex64; MAX_TONES],
    tdx: [[Complex64; 3]; MAX_TONES],
    /// per tone: rotation from the sample start to point index `p` (1 at `p = 0`); `−D/m`
    trot: [[Complex64; MAX_SUBSTEPS * POINTS + 1]; MAX_TONES],
    ke: f64,
    buf: [f64; MAX_SUBSTEPS * POINTS],
    /// The block prepass (`plan`).
    plan: Plan,
}

impl Simulator {
    /// Build a simulator; the state starts at zero (call [`Simulator::settle`] for the
    /// steady state).
    pub fn new(cfg: SimConfig) -> Result<Self> {
        cfg.validate()?;
        let m = cfg.substeps;
        let h = 1.0 / (cfg.board.fs * m as f64);
        let mut offsets = [1.0; MAX_SUBSTEPS * POINTS];
        for j in 0..m {
            offsets[POINTS * j] = (j as f64 + GAMMA) / m as f64;
            offsets[POINTS * j + 1] = (j + 1) as f64 / m as f64;
        }
        let npts = m * POINTS;
        let gen = GenState::new(&cfg.generator, cfg.board.fs, &offsets[..npts]);
        let ripple = if cfg.noise.ripple.n > 0 {
            Some(Osc::new(
                core::f64::consts::SQRT_2,
                cfg.noise.ripple_frequency,
                0.0,
                cfg.board.fs,
                &offsets[..npts],
            ))
        } else {
            None
        };
        let lf_a = libm::exp(-core::f64::consts::TAU * cfg.noise.lf_cutoff * h);
        let network = cfg.network();
        let co = Coeffs::new(&network);
        let g = &cfg.generator;
        let split_ok = cfg.exact_tones
            && g.dds.is_none()
            && (0..g.n_tones).all(|i| g.actual_frequency(i) > 0.0);
        let n_split = if split_ok { g.n_tones } else { 0 };
        let mut resp = [ToneResponse::ZERO; MAX_TONES];
        for (i, r) in resp.iter_mut().enumerate().take(n_split) {
            *r = ToneResponse::new(&co, g.actual_frequency(i));
        }
        let mut trot = [[Complex64::new(1.0, 0.0); MAX_SUBSTEPS * POINTS + 1]; MAX_TONES];
        for (i, r) in trot.iter_mut().enumerate().take(n_split) {
            for p in 0..npts {
                r[p + 1] = gen.stage(i, p);
            }
        }
        Ok(Simulator {
            cfg,
            co: Coeffs::new(&network),
            stepper: Stepper::new(&Coeffs::new(&network), D * h),
            micro: Stepper::new(&Coeffs::new(&network), D * h / MICRO as f64),
            m,
            h,
            offsets,
            gen,
            ripple,
            amplifier: AmplifierState::new(cfg.amplifier, h),
            sig: ChainState::new(&cfg.board.vm, h, GAMMA),
            refc: ChainState::new(&cfg.board.vnet, h, GAMMA),
            rng: Xoshiro256pp::new(cfg.noise.seed),
            x: [0.0; 3],
            s: 0,
            started: false,
            prev_cmd: 0.0,
            prev_c: 0.0,
            prev_gp: 0.0,
            prev_vg: 0.0,
            prev_vhv: 0.0,
            inv_cf: 1.0 / network.cf,
            prev_smooth: 0.0,
            lf_state: 0.0,
            prev_amp: 0.0,
            r2p: [0.0; 3],
            mode: Mode::Reset,
            lf_a,
            lf_b: libm::sqrt(1.0 - lf_a * lf_a),
            amp_sigma: cfg.noise.amp_density * libm::sqrt(0.5 / h),
            supply_scale: cfg.noise.supply_scale,
            lf_lut: Lut::new(&cfg.noise.lf),
            ripple_lut: Lut::new(&cfg.noise.ripple),
            n_split,
            resp,
            xp: [[Complex64::new(0.0, 0.0); 3]; MAX_TONES],
            ex: [Complex64::new(0.0, 0.0); MAX_TONES],
            de_end: [0.0; 3],
            tz: [Complex64::new(0.0, 0.0); MAX_TONES],
            tdx: [[Complex64::new(0.0, 0.0); 3]; MAX_TONES],
            trot,
            ke: -D / m as f64,
            buf: [0.0; MAX_SUBSTEPS * POINTS],
            plan: Plan::new(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    /// Index of the next sample to be emitted.
    pub fn sample_index(&self) -> u64 {
        self.s
    }

    /// Network state `[vj, q, vcf]` at the last emitted sample (or the initial state).
    pub fn state(&self) -> [f64; 3] {
        self.total(&self.x)
    }

    /// The network state from the integrated rest `x` (adds the exact tone part).
    #[inline(always)]
    fn total(&self, x: &[f64; 3]) -> [f64; 3] {
        let mut t = *x;
        for i in 0..self.n_split {
            let a = re3(&self.xp[i], self.ex[i]);
            for k in 0..3 {
                t[k] += a[k];
            }
        }
        t
    }

    /// Multiplier of the supply noise (load dependence), from the next sample on.
    pub fn set_supply_scale(&mut self, scale: f64) -> Result<()> {
        if !(scale.is_finite() && scale >= 0.0) {
            return Err(CoreError::range(
                "supply_scale",
                scale,
                "0 <= supply_scale < inf",
                0.0,
                f64::INFINITY,
            ));
        }
        self.supply_scale = scale;
        Ok(())
    }

    /// Put network, chains and supply in the periodic steady state for constant
    /// `command`, `ca`, `rp` at the next sample's instant (Zener and noise ignored), so a
    /// run starts without a transient. Errors if the DC operating point is undefined
    /// (`rp` and `rpp` both infinite), or if the steady state is outside the float64 range
    /// (`CoreError::NonPhysical` naming `config`); the simulator is then as it was.
    pub fn settle(&mut self, command: f64, ca: f64, rp: f64) -> Result<()> {
        if !(ca.is_finite() && ca > 0.0) {
            return Err(CoreError::range(
                "ca",
                ca,
                "0 < ca < inf",
                0.0,
                f64::INFINITY,
            ));
        }
        if rp.is_nan() || rp <= 0.0 {
            return Err(CoreError::range(
                "rp",
                rp,
                "0 < rp <= inf",
                0.0,
                f64::INFINITY,
            ));
        }
        if !command.is_finite() {
            return Err(CoreError::NotFinite {
                name: "command",
                index: 0,
            });
        }
        // a network outside the numeric range (Rm = 1e-250 Ω) gives a NaN steady state:
        // refused with the simulator as it was, as a block that overflows is
        let saved = self.clone();
        let r = self.settle_unchecked(command, ca, rp).and_then(|()| {
            if self.state().iter().all(|v| v.is_finite()) {
                self.check_finite()
            } else {
                Err(OVERFLOW)
            }
        });
        if r.is_err() {
            *self = saved;
        }
        r
    }

    /// [`Simulator::settle`] once its arguments are checked, without the check of the
    /// result.
    fn settle_unchecked(&mut self, command: f64, ca: f64, rp: f64) -> Result<()> {
        self.amplifier.settle(command);
        let vhv = self.amplifier.output();
        let (c, gp) = (1.0 / ca, 1.0 / rp);
        let g = &self.cfg.generator;
        let dc = self
            .co
            .phasor(
                0.0,
                c,
                gp,
                Complex64::new(g.offset, 0.0),
                Complex64::new(vhv, 0.0),
            )
            .ok_or(CoreError::range(
                "rp",
                rp,
                "rp or rpp finite (DC operating point)",
                0.0,
                f64::INFINITY,
            ))?;
        let mut x = [dc[0].re, dc[1].re, dc[2].re];
        let mut us = [g.offset - x[0], 0.0];
        let mut ur = [g.offset, 0.0];
        for i in 0..g.n_tones {
            let t = g.tones[i];
            let f = g.actual_frequency(i);
            let (cs, sn) = unit_phasor(f / self.cfg.board.fs, self.s);
            let vg = Complex64::from_polar(t.amplitude, t.phase) * Complex64::new(cs, sn);
            let xp = self
                .co
                .phasor(f, c, gp, vg, Complex64::new(0.0, 0.0))
                .unwrap_or([Complex64::new(0.0, 0.0); 3]);
            if i < self.n_split {
                // the tone part is carried exactly, outside the integrated state
                self.xp[i] = self.resp[i].at(c, gp);
                self.ex[i] = vg;
            } else {
                for k in 0..3 {
                    x[k] += xp[k].re;
                }
            }
            let jw = Complex64::new(0.0, core::f64::consts::TAU * f);
            let hs = self.cfg.board.vm.lowpass(f);
            let um = (vg - xp[0]) * hs;
            us[0] += um.re;
            us[1] += (jw * um).re;
            let ur_ = vg * self.cfg.board.vnet.lowpass(f);
            ur[0] += ur_.re;
            ur[1] += (jw * ur_).re;
        }
        self.x = x;
        self.mode = Mode::Reset;
        self.sig.x = us;
        self.refc.x = ur;
        self.prev_vhv = vhv;
        self.started = false;
        Ok(())
    }

    /// Check a [`Simulator::process`] call without running it: the inputs' lengths and
    /// values, the output and recording lengths (the first bad one named). `process` does
    /// this itself; a caller that splits a long call into blocks checks the whole call
    /// first.
    pub fn check_call(
        &self,
        n: usize,
        inputs: &Inputs<'_>,
        codes: &[u32],
        record: &Record<'_>,
    ) -> Result<()> {
        let m = self.m;
        inputs
            .command
            .check("command", n, m, |v| v.abs() < f64::INFINITY, "finite")?;
        for (name, input) in [("ca", &inputs.ca), ("rp", &inputs.rp)] {
            if let Input::Substeps(_) = input {
                return Err(CoreError::NonPhysical {
                    name,
                    reason: "values per substep are accepted for the command only: give one \
                             value per sample",
                });
            }
        }
        inputs.ca.check(
            "ca",
            n,
            m,
            |v| (v > 0.0) & (v < f64::INFINITY),
            "0 < ca < inf",
        )?;
        inputs.rp.check("rp", n, m, |v| v > 0.0, "0 < rp <= inf")?;
        if Some(codes.len()) != n.checked_mul(2) {
            return Err(CoreError::Shape {
                name: "codes",
                what: "elements (2 per sample)",
                expected: n.saturating_mul(2),
                got: codes.len(),
            });
        }
        macro_rules! chk {
            ($f:ident) => {
                if let Some(r) = &record.$f {
                    if r.len() != n {
                        return Err(CoreError::Shape {
                            name: stringify!($f),
                            what: "samples",
                            expected: n,
                            got: r.len(),
                        });
                    }
                }
            };
        }
        chk!(vj);
        chk!(vo);
        chk!(ia);
        chk!(vhv);
        chk!(vm);
        chk!(vg);
        chk!(q);
        Ok(())
    }

    /// Simulate `n` samples: `codes[2k]` (Vnet channel) and `codes[2k + 1]` (Vm channel)
    /// are the ADC codes of sample `k` (the pipeline's (Vnet, Vm) order); `record` optionally receives internals.
    /// Inputs are validated before any state changes.
    pub fn process(
        &mut self,
        n: usize,
        inputs: &Inputs<'_>,
        codes: &mut [u32],
        record: &mut Record<'_>,
    ) -> Result<()> {
        self.check_call(n, inputs, codes, record)?;
        let recording = record.vj.is_some()
            || record.vo.is_some()
            || record.ia.is_some()
            || record.vhv.is_some()
            || record.vm.is_some()
            || record.vg.is_some()
            || record.q.is_some();
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                unsafe {
                    if recording {
                        self.run_avx2::<true>(n, inputs, codes, record);
                    } else {
                        self.run_avx2::<false>(n, inputs, codes, record);
                    }
                }
                return self.check_finite();
            }
        }
        if recording {
            self.run::<true>(n, inputs, codes, record);
        } else {
            self.run::<false>(n, inputs, codes, record);
        }
        self.check_finite()
    }

    /// After a block: every number the codes come from must still be finite. Parameters
    /// that validate but lie far outside the simulator's numeric range (e.g. `fs` of
    /// 1e-300 Hz, a supply gain of 1e300) overflow the integrator; the codes of such a
    /// block are garbage, so it is an error (the state stays broken until
    /// [`Simulator::settle`]).
    fn check_finite(&self) -> Result<()> {
        let ok = self
            .x
            .iter()
            .chain(&self.sig.x)
            .chain(&self.refc.x)
            .all(|v| v.is_finite())
            && self.prev_vhv.is_finite()
            && self.prev_vg.is_finite();
        if ok {
            Ok(())
        } else {
            Err(OVERFLOW)
        }
    }

    /// The same loop compiled for AVX2 (VEX three-operand encoding: fewer instructions;
    /// no FMA contraction, so results are bit-identical to the baseline build).
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2<const REC: bool>(
        &mut self,
        n: usize,
        inputs: &Inputs<'_>,
        codes: &mut [u32],
        record: &mut Record<'_>,
    ) {
        self.run::<REC>(n, inputs, codes, record)
    }

    #[inline(always)]
    fn run<const REC: bool>(
        &mut self,
        n: usize,
        inputs: &Inputs<'_>,
        codes: &mut [u32],
        record: &mut Record<'_>,
    ) {
        let mut k0 = 0;
        if !self.started && n > 0 {
            self.start::<REC>(inputs, codes, record);
            k0 = 1;
        }
        let per_block = BLOCK / self.m;
        while k0 < n {
            let nk = per_block.min(n - k0);
            if self.m == 1 {
                self.prepare::<true>(inputs, k0, nk);
                self.advance_block::<true, REC>(k0, nk, codes, record);
            } else {
                self.prepare::<false>(inputs, k0, nk);
                self.advance_block::<false, REC>(k0, nk, codes, record);
            }
            k0 += nk;
        }
    }

    /// The first sample after construction or [`Simulator::settle`]: no step, the tone
    /// part moves to this sample's Ca, Rp and the rest takes the difference, so the
    /// network state itself is continuous.
    fn start<const REC: bool>(
        &mut self,
        inputs: &Inputs<'_>,
        codes: &mut [u32],
        record: &mut Record<'_>,
    ) {
        self.started = true;
        let ca = inputs.ca.at(0, 1);
        let c = 1.0 / ca;
        let gp = 1.0 / inputs.rp.at(0, 1);
        self.prev_vg = self.gen.eval(self.s, &self.offsets[..0], &mut self.buf);
        self.prev_vhv = self.amplifier.output();
        self.prev_smooth = self.prev_vhv;
        for i in 0..self.n_split {
            let xn = self.resp[i].at(c, gp);
            let z = self.gen.tone(i, self.s);
            let d = [
                xn[0] - self.xp[i][0],
                xn[1] - self.xp[i][1],
                xn[2] - self.xp[i][2],
            ];
            let a = re3(&d, z);
            for (x, a) in self.x.iter_mut().zip(&a) {
                *x -= a;
            }
            self.xp[i] = xn;
            self.ex[i] = z;
        }
        self.prev_cmd = inputs.command.at(0, self.m);
        self.prev_c = c;
        self.prev_gp = gp;
        let mut ysig = self.sig.output();
        let mut yref = self.refc.output();
        // drawn Vm first, then Vnet (the generator's order; adc_rms is (Vnet, Vm))
        if self.cfg.noise.adc_rms[1] > 0.0 {
            ysig += self.cfg.noise.adc_rms[1] * self.rng.normal();
        }
        if self.cfg.noise.adc_rms[0] > 0.0 {
            yref += self.cfg.noise.adc_rms[0] * self.rng.normal();
        }
        codes[1] = self.sig.quantize(ysig);
        codes[0] = self.refc.quantize(yref);
        if REC {
            self.record(0, &self.x, c, self.prev_vg, self.prev_vhv, record);
        }
        self.s += 1;
    }

    /// Write the internals of sample `k` of the call from the integrated rest `x` there
    /// (`self.xp`, `self.ex` at that sample), `c` = 1/Ca, the generator `vg` and the HV
    /// `vhv`.
    #[inline(always)]
    fn record(&self, k: usize, x: &[f64; 3], c: f64, vg: f64, vhv: f64, record: &mut Record<'_>) {
        let x = self.total(x);
        if let Some(r) = record.vj.as_deref_mut() {
            r[k] = x[0];
        }
        if let Some(r) = record.vo.as_deref_mut() {
            r[k] = self.co.vo(&x, c, vhv);
        }
        if let Some(r) = record.ia.as_deref_mut() {
            r[k] = self.co.is(&x, c, vhv);
        }
        if let Some(r) = record.vhv.as_deref_mut() {
            r[k] = vhv;
        }
        if let Some(r) = record.vm.as_deref_mut() {
            r[k] = vg - x[0];
        }
        if let Some(r) = record.vg.as_deref_mut() {
            r[k] = vg;
        }
        if let Some(r) = record.q.as_deref_mut() {
            r[k] = x[1];
        }
    }

    /// The tones' state of sample `k` of the prepared block (start phasor `tz`, change of
    /// X over the sample `tdx`, X at its end `xp`, the phasor at its end `ex`), for
    /// [`Simulator::tone_state`] and the recordings.
    fn load_tone_sample(&mut self, k: usize) {
        let p = &self.plan;
        let (c0, gp0) = (p.c[k], p.gp[k]);
        let npts = self.m * POINTS;
        for i in 0..self.n_split {
            let xo = self.resp[i].at(c0, gp0);
            let xn = self.resp[i].at(p.c[k + 1], p.gp[k + 1]);
            self.tz[i] = p.z(i, k);
            self.tdx[i] = [xn[0] - xo[0], xn[1] - xo[1], xn[2] - xo[2]];
            self.xp[i] = xn;
            self.ex[i] = self.tz[i] * self.gen.stage(i, npts - 1);
        }
    }

    /// The tones' part of the whole state `[vj, q, vcf]` at stage point `p` (`None`: the
    /// sample start) of offset `o`, inside the sample [`Simulator::load_tone_sample`]
    /// loaded.
    fn tone_state(&self, p: Option<usize>, o: f64) -> [f64; 3] {
        let mut a = [0.0; 3];
        for i in 0..self.n_split {
            let e = match p {
                Some(p) => self.tz[i] * self.gen.stage(i, p),
                None => self.tz[i],
            };
            // X at offset o: the new X minus the rest of the change
            let d = self.tdx[i];
            let xn = self.xp[i];
            let xi = [
                xn[0] - d[0] * (1.0 - o),
                xn[1] - d[1] * (1.0 - o),
                xn[2] - d[2] * (1.0 - o),
            ];
            let v = re3(&xi, e);
            for k in 0..3 {
                a[k] += v[k];
            }
        }
        a
    }

    /// A substep in which the Zener clamp switched (substep `j` of sample `k` of the
    /// block, from the rest `x`; 1/Ca, 1/Rp, generator and HV at its start and end). A
    /// single implicit step cannot split a stiff transient's charge between the Zener and
    /// Ct at the kink (nor undo the trapezoidal stage's sign flip of a stiff component
    /// there), so the substep is redone as MICRO steps of the L-stable two-stage SDIRK
    /// (Alexander, γ = 1 − 1/√2: stage 1 backward Euler), inputs linear inside, on the
    /// whole state (the tone part added at the start, removed at the end). Returns the
    /// rest at the substep's end and Vm at its TR point.
    #[allow(clippy::too_many_arguments)]
    fn micro_substep(
        &mut self,
        k: usize,
        j: usize,
        x: &[f64; 3],
        c: [f64; 2],
        gp: [f64; 2],
        vg: [f64; 2],
        vh: [f64; 2],
    ) -> ([f64; 3], f64) {
        self.load_tone_sample(k);
        let kk = (1.0 - D) / D;
        let lin = |a: [f64; 2], t: f64| a[0] + (a[1] - a[0]) * t;
        let start = if j == 0 {
            self.tone_state(None, 0.0)
        } else {
            let p = POINTS * (j - 1) + 1;
            self.tone_state(Some(p), self.offsets[p])
        };
        let mut xm = [x[0] + start[0], x[1] + start[1], x[2] + start[2]];
        let vm0 = vg[0] - xm[0];
        for i in 0..MICRO {
            let ts = (i as f64 + D) / MICRO as f64;
            let te = (i + 1) as f64 / MICRO as f64;
            let xs = self.micro.solve(
                lin(c, ts),
                lin(gp, ts),
                lin(vg, ts),
                lin(vh, ts),
                &xm,
                xm[0],
            );
            let rs = [
                xm[0] + kk * (xs[0] - xm[0]),
                xm[1] + kk * (xs[1] - xm[1]),
                xm[2] + kk * (xs[2] - xm[2]),
            ];
            xm = self.micro.solve(
                lin(c, te),
                lin(gp, te),
                lin(vg, te),
                lin(vh, te),
                &rs,
                xs[0],
            );
        }
        let p = POINTS * j + 1;
        let end = self.tone_state(Some(p), self.offsets[p]);
        (
            [xm[0] - end[0], xm[1] - end[1], xm[2] - end[2]],
            vm0 + (vg[1] - xm[0] - vm0) * GAMMA,
        )
    }

    /// 1/Ca, 1/Rp, the generator and the HV at the start of substep `j` of sample `k` of
    /// the prepared block (`k = nk`: the block's end): the previous substep's end values,
    /// except that a sample starts at its own instant's 1/Ca, 1/Rp (as the per-sample
    /// kernel had them).
    fn substep_start(&self, k: usize, j: usize, nk: usize) -> (f64, f64, f64, f64) {
        let p = &self.plan;
        // the previous substep in time: the same sample's, the sample before's last, or
        // none (the block's start)
        let prev = if j > 0 {
            Some((j - 1) * nk + k)
        } else if k > 0 {
            Some((self.m - 1) * nk + k - 1)
        } else {
            None
        };
        let (vg, vh) = match prev {
            Some(q) => (p.vg1[q], p.vh1[q]),
            None => (p.vg_start, p.vh_start),
        };
        match prev {
            Some(q) if j > 0 => (p.ce[q], p.gpe[q], vg, vh),
            _ => (p.c[k], p.gp[k], vg, vh),
        }
    }

    /// The substep `j` of sample `k` of the block when the junction is beyond the Zener
    /// clamp at one of its points (`xg`, `x1`: the stages without the clamp, `bg` the TR
    /// stage's right-hand side): each stage is re-solved with the clamp where its start
    /// or solution is beyond it, and a substep whose three points do not share one
    /// clamp region is redone in micro steps ([`Simulator::micro_substep`]; `vmg` is then
    /// set).
    #[allow(clippy::too_many_arguments)]
    #[cold]
    fn clamped_substep(
        &mut self,
        k: usize,
        j: usize,
        nk: usize,
        x: &[f64; 3],
        bg: &[f64; 3],
        mut xg: [f64; 3],
        mut x1: [f64; 3],
    ) -> Clamped {
        let q = j * nk + k;
        let p = &self.plan;
        let st = &self.stepper;
        let (vac0, vac_g, vac_1) = (p.vac0[q], p.vacg[q], p.vac1[q]);
        if st.clamped(x[0] + vac0) || st.clamped(xg[0] + vac_g) {
            xg = st.solve_b(p.cg[q], p.gpg[q], bg, x[0] + vac0, vac_g);
        }
        let (r2, b1) = bdf2_rhs(p, q, x, &xg);
        x1 = if st.clamped(xg[0] + vac_g) || st.clamped(x1[0] + vac_1) {
            st.solve_b(p.ce[q], p.gpe[q], &b1, xg[0] + vac_g, vac_1)
        } else {
            matvec(&st.inverse(p.ce[q], p.gpe[q]), &b1)
        };
        let mut vmg = None;
        if st.zener_crossed(x[0] + vac0, xg[0] + vac_g, x1[0] + vac_1) {
            let (c0, gp0, vg0, vh0) = self.substep_start(k, j, nk);
            let ends = ([p.ce[q], p.gpe[q]], p.vg1[q], p.vh1[q]);
            let (xm1, vm) = self.micro_substep(
                k,
                j,
                x,
                [c0, ends.0[0]],
                [gp0, ends.0[1]],
                [vg0, ends.1],
                [vh0, ends.2],
            );
            x1 = xm1;
            vmg = Some(vm);
        }
        Clamped { xg, r2, x1, vmg }
    }

    /// Substep `j` of sample `k` of the block the general way, from `x` with `d·h·f`
    /// obtained as `mode` says (`r2p`: the previous BDF2 stage's right-hand side for
    /// [`Mode::Rhs`]): both stages solved in turn, redone with the Zener clamp where the
    /// junction is beyond it ([`Simulator::clamped_substep`]). Returns the state at the
    /// substep's end, Vm at its TR point, the next substep's mode, the BDF2 stage's
    /// right-hand side, and whether micro steps moved the tones' state.
    #[cold]
    #[inline(never)]
    fn general_substep(
        &mut self,
        k: usize,
        j: usize,
        nk: usize,
        x: &[f64; 3],
        mode: Mode,
        r2p: &[f64; 3],
    ) -> ([f64; 3], f64, Mode, [f64; 3], bool) {
        let q = j * nk + k;
        let p = &self.plan;
        let st = &self.stepper;
        let (vac0, vac_g, vac_1) = (p.vac0[q], p.vacg[q], p.vac1[q]);
        // d·h·f at the substep start: from the previous BDF2 stage, whose implicit equation
        // gives it exactly (x1 − d·h·f1 = r2; with exact tones corrected for the new
        // sample's e), or evaluated after a reset.
        let hf = match mode {
            Mode::Fast | Mode::Rhs => {
                let r2 = if mode == Mode::Fast {
                    // that stage was M·x − b1c = r2 at the previous substep's end
                    let mx = st.apply(p.cp[q], p.gpp[q], x);
                    [
                        mx[0] - p.b1p[0][q],
                        mx[1] - p.b1p[1][q],
                        mx[2] - p.b1p[2][q],
                    ]
                } else {
                    *r2p
                };
                [
                    x[0] - r2[0] + p.dd[0][q],
                    x[1] - r2[1] + p.dd[1][q],
                    x[2] - r2[2] + p.dd[2][q],
                ]
            }
            Mode::Reset => {
                let (c0, gp0, vg0, vh0) = self.substep_start(k, j, nk);
                let fvg0 = if self.n_split == 0 {
                    vg0
                } else {
                    self.cfg.generator.offset
                };
                let f0 = self.co.deriv(x, c0, gp0, fvg0, vh0, vac0);
                let dh = D * self.h;
                [
                    dh * f0[0] + p.de0[0][q],
                    dh * f0[1] + p.de0[1][q],
                    dh * f0[2] + p.de0[2][q],
                ]
            }
        };
        let r = [x[0] + hf[0], x[1] + hf[1], x[2] + hf[2]];
        let bg = [r[0] + p.bgc[0][q], r[1] + p.bgc[1][q], r[2] + p.bgc[2][q]];
        let xg = matvec(&st.inverse(p.cg[q], p.gpg[q]), &bg);
        let (r2, b1) = bdf2_rhs(p, q, x, &xg);
        let x1 = matvec(&st.inverse(p.ce[q], p.gpe[q]), &b1);
        let vgg = p.vgg[q];
        let zv = st.zener_v();
        let (vj0, vjg, vj1) = (x[0] + vac0, xg[0] + vac_g, x1[0] + vac_1);
        if libm::fabs(vj0) <= zv && libm::fabs(vjg) <= zv && libm::fabs(vj1) <= zv {
            return (x1, vgg - vjg, Mode::Fast, r2, false);
        }
        let c = self.clamped_substep(k, j, nk, x, &bg, xg, x1);
        match c.vmg {
            Some(vmg) => (c.x1, vmg, Mode::Reset, c.r2, true),
            None => (c.x1, vgg - (c.xg[0] + vac_g), Mode::Rhs, c.r2, false),
        }
    }

    /// The sequential pass over the block [`Simulator::prepare`] made (samples `k0 ..
    /// k0 + nk` of the call): the network state through every substep, the signal chain,
    /// the codes. A substep whose previous BDF2 stage was unclamped is one affine map of
    /// its start (`Plan::tm`, `Plan::tv`, both stages composed); it stands if the junction
    /// is inside the clamp at the substep's three points, and is otherwise redone the
    /// general way ([`Simulator::general_substep`]).
    #[inline(always)]
    fn advance_block<const ONE: bool, const REC: bool>(
        &mut self,
        k0: usize,
        nk: usize,
        codes: &mut [u32],
        record: &mut Record<'_>,
    ) {
        // ONE: one substep per sample (the accuracy default with exact tones), the same
        // arithmetic with the substep count and the offsets known at compile time
        let m = if ONE { 1 } else { self.m };
        let mut x = self.x;
        let mut r2p = self.r2p;
        let mut mode = self.mode;
        let mut moved = false;
        let p = &self.plan;
        let (mut vg0, mut amp0) = (p.vg_start, p.amp_start);
        let zv = self.stepper.zener_v();
        // the signal chain's state in locals (registers) over the block
        let mut sig = self.sig;
        let out = &mut codes[2 * k0..2 * (k0 + nk)];
        for k in 0..nk {
            for j in 0..m {
                let q = j * nk + k;
                let p = &self.plan;
                let (vac0, vac_g, vac_1) = (p.vac0[q], p.vacg[q], p.vac1[q]);
                let (vgg, vg1, amp1, ampg) = (p.vgg[q], p.vg1[q], p.amp1[q], p.ampg[q]);
                let vj0 = x[0] + vac0;
                let mut step = None;
                if mode == Mode::Fast {
                    let x1 = affine_at(&p.tm, &p.tv, q, &x);
                    let g = &p.gr;
                    let vjg = g[0][q] * x[0] + g[1][q] * x[1] + g[2][q] * x[2] + g[3][q] + vac_g;
                    let vj1 = x1[0] + vac_1;
                    if libm::fabs(vj0) <= zv && libm::fabs(vjg) <= zv && libm::fabs(vj1) <= zv {
                        step = Some((x1, vgg - vjg));
                    }
                }
                let (x1, vmg) = match step {
                    Some(s) => s,
                    None => {
                        let (x1, vmg, next, r2, micro) =
                            self.general_substep(k, j, nk, &x, mode, &r2p);
                        mode = next;
                        r2p = r2;
                        moved |= micro;
                        (x1, vmg)
                    }
                };
                sig.step(vg0 - vj0 + amp0, vmg + ampg, vg1 - (x1[0] + vac_1) + amp1);
                x = x1;
                vg0 = vg1;
                amp0 = amp1;
            }
            // outputs at this sample's instant
            let ysig = sig.output() + self.plan.nsig[k];
            out[2 * k + 1] = sig.quantize(ysig);
            out[2 * k] = self.plan.cref[k];
            if REC {
                self.load_tone_sample(k);
                moved = true;
                let vh = self.substep_start(k + 1, 0, nk).3;
                self.record(k0 + k, &x, self.plan.c[k + 1], vg0, vh, record);
            }
        }
        if moved {
            // `load_tone_sample` (recordings, micro steps) moved `xp`, `ex`: back to the
            // block's end
            self.load_tone_sample(nk - 1);
        }
        self.x = x;
        self.r2p = r2p;
        self.sig = sig;
        self.mode = mode;
        self.s += nk as u64;
    }
}
