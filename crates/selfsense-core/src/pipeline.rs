//! The fused real-time path: ADC codes of both channels to the HV command, in one pass.
//!
//! Per window (one every `hop` samples):
//!
//! ```text
//! codes ─► PhaseDetector (2 ch) ─► Chain::input_phasor (de-embed each channel) ─► Solver
//!       ─► Calibration (Ca → displacement) ─► LowPass1 ─► Pid ─► command
//! ```
//!
//! With extra sensing tones configured (multi-tone), every tone has its own detector and
//! phasor solve; the per-tone impedances `Zt(ω_k) = Rs − j/(ω_k Ca)` are fitted jointly for
//! `Rs`, `Ca` and `Rp` ([`crate::identify`]), which is what reveals electrode degradation
//! (Rs rising) and dielectric breakdown (Rp collapsing) while the loop runs.
//!
//! With a health monitor switched on ([`Pipeline::set_health`], [`crate::health`]), every
//! record also carries a fault word, and under control the configured faults put the loop
//! in its safe state; [`Pipeline::gap`] tells the pipeline about lost samples.
//!
//! The samples are read once: the block is cut at the sample that completes each window,
//! the detector is fed up to there (it emits exactly that window), and the rest of the
//! chain runs on the new phasors before the next piece is fed. Nothing allocates after
//! construction; every intermediate of every window can be written to a caller's record
//! buffer or skipped.
use crate::calibrate::{CalibrationMap, Polynomial};
use crate::chain::Chain;
use crate::circuit::{Circuit, Supply};
use crate::control::{LowPass1, Pid, PidConfig};
use crate::demod::{Algorithm, DetectorConfig, Frames, PhaseDetector, Sample, WindowKind};
use crate::error::{CoreError, Result};
use crate::health::{HealthConfig, HealthMonitor, Sensing, WindowView};
use crate::identify::{FitOptions, FitStatus, Identifier, ParamStatus};
use crate::solve::{Method, Solution, Solver, Status, Unknown};
use alloc::vec::Vec;
use num_complex::Complex64;

pub(crate) mod checkpoint;

/// Most sensing tones a pipeline demodulates at once.
pub const MAX_TONES: usize = crate::health::MAX_TONES;

/// Everything a [`Pipeline`] is built from. SI units.
#[derive(Debug, Clone)]
pub struct PipelineConfig {
    /// Demodulator; `channels` must be 2 (channel 0 = Vnet, channel 1 = Vm).
    pub detector: DetectorConfig,
    /// Chain in front of the Vnet channel's ADC (`None`: samples already in volts).
    pub chain_vnet: Option<Chain>,
    /// Chain in front of the Vm channel's ADC (`None`: samples already in volts).
    pub chain_vm: Option<Chain>,
    /// The sensing network.
    pub circuit: Circuit,
    /// The HV supply's output network.
    pub supply: Supply,
    /// Capacitance solver.
    pub method: Method,
    /// Capacitance → displacement map (`None`: the controlled variable is Ca itself).
    pub calibration: Option<CalibrationMap>,
    /// Corner of the first-order low-pass on the controlled variable, Hz (`None`: none).
    pub filter_cutoff: Option<f64>,
    /// Controller; its `dt` must equal the update period `hop / fs` (`None`: sensing only).
    pub pid: Option<PidConfig>,
    /// Further sensing tones, Hz, demodulated alongside `detector.f` (empty: one tone).
    /// With any, `Rs`, `Ca` and `Rp` are identified jointly per window and `method` must be
    /// the phasor solve.
    pub extra_tones: Vec<f64>,
}

impl PipelineConfig {
    /// A complete closed loop on the seed board's network, as the benchmarks and the
    /// firmware (`firmware/`, on an emulated Cortex-M) run it: the tone `f` sampled at
    /// `fs` in windows of `window_len` samples with one update per window (hop = window),
    /// a rectangular window (choose `window_len` a whole number of cycles), no chains
    /// (the samples are the network's volts in any unit common to both channels: the
    /// solve takes their ratio), the phasor solve for Ca and Rs, the controlled variable
    /// `x = 1e8 · Ca` (m; 0.02 at 200 pF), a 50 Hz low-pass and a PID of gains 4.5e4,
    /// 9e5 /s and 1e3 s limited to 0 … 6000 V.
    pub fn seed_loop(f: f64, fs: f64, window_len: usize, algorithm: Algorithm) -> Self {
        PipelineConfig {
            detector: DetectorConfig {
                f,
                fs,
                window_len,
                hop: window_len,
                channels: 2,
                algorithm,
                window: WindowKind::Rectangular,
            },
            chain_vnet: None,
            chain_vm: None,
            circuit: Circuit::SEED,
            supply: Supply::SEED,
            method: Method::Phasor(Unknown::Rs),
            // two finite coefficients: the constructor cannot refuse them
            calibration: Polynomial::new(&[0.0, 1e8], 0.0, 1.0)
                .ok()
                .map(CalibrationMap::Polynomial),
            filter_cutoff: Some(50.0),
            pid: Some(PidConfig {
                out_min: 0.0,
                out_max: 6000.0,
                ..PidConfig::new(4.5e4, 9e5, 1e3, window_len as f64 / fs)
            }),
            extra_tones: Vec::new(),
        }
    }
}

/// Bit of a record's `status` above the solver status and the PID flags: the calibration
/// map's value overflowed for the window's Ca (`x` is NaN; coefficients far outside the
/// range of their input).
pub const CALIBRATION_OVERFLOW: u32 = 1 << 16;

/// Everything one window produced. `#[repr(C)]`: 13 × 8 bytes, so a record buffer can be
/// viewed as a `(m, 13)` float64 array (the status and the fault word as floats).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WindowRecord {
    /// Vnet phasor at the chain input, V.
    pub vnet: Complex64,
    /// Vm phasor at the chain input, V.
    pub vm: Complex64,
    /// Transducer capacitance, F (NaN when the solve failed).
    pub ca: f64,
    /// Electrode resistance, Ω (estimated or the circuit's, by method).
    pub rs: f64,
    /// Dielectric parallel resistance, Ω (`inf` for lossless methods).
    pub rp: f64,
    /// Calibrated variable (displacement, m; or Ca without a calibration).
    pub x: f64,
    /// After the low-pass.
    pub x_filtered: f64,
    /// Controller command (NaN without a controller).
    pub command: f64,
    /// Setpoint used.
    pub setpoint: f64,
    /// Solver status (low byte, [`Status`] code) plus 256 × the PID flags plus
    /// [`CALIBRATION_OVERFLOW`] when the calibration map overflowed, as a float.
    pub status: f64,
    /// The health monitor's fault word ([`crate::health::faults`] bits), as a float (0
    /// without a monitor).
    pub faults: f64,
}

impl WindowRecord {
    /// Names of the record's thirteen `f64` columns, in memory order.
    pub const FIELDS: [&'static str; 13] = [
        "vnet_re",
        "vnet_im",
        "vm_re",
        "vm_im",
        "ca",
        "rs",
        "rp",
        "x",
        "x_filtered",
        "command",
        "setpoint",
        "status",
        "faults",
    ];

    /// The record as thirteen numbers (the order of [`WindowRecord::FIELDS`]).
    pub fn to_array(&self) -> [f64; 13] {
        [
            self.vnet.re,
            self.vnet.im,
            self.vm.re,
            self.vm.im,
            self.ca,
            self.rs,
            self.rp,
            self.x,
            self.x_filtered,
            self.command,
            self.setpoint,
            self.status,
            self.faults,
        ]
    }
}

/// The fused pipeline for one actuator.
#[derive(Debug, Clone)]
pub struct Pipeline {
    /// One detector and one solver per tone (tone 0 is `detector.f`).
    dets: Vec<PhaseDetector>,
    solvers: Vec<Solver>,
    omegas: Vec<f64>,
    chain_vnet: Option<Chain>,
    chain_vm: Option<Chain>,
    calibration: Option<CalibrationMap>,
    filter: Option<LowPass1>,
    pid: Option<Pid>,
    f: f64,
    setpoint: f64,
    last: WindowRecord,
    /// What the health monitor knows of the hardware, and the monitor (off by default).
    sensing: Sensing,
    health: Option<HealthMonitor>,
    /// HV command applied by the user when there is no controller, V (NaN: unknown).
    drive: f64,
    dt: f64,
    /// The loop state at the start of the current block, put back when it is rejected
    /// (the detectors keep their own, [`PhaseDetector::save`]).
    saved: Saved,
}

/// What [`Pipeline::process`] puts back when it rejects a block.
#[derive(Debug, Clone, Copy)]
struct Saved {
    filter: Option<LowPass1>,
    pid: Option<Pid>,
    health: Option<HealthMonitor>,
    last: WindowRecord,
}

impl Pipeline {
    /// Validate the whole configuration once and build the pipeline.
    pub fn new(cfg: &PipelineConfig) -> Result<Self> {
        if cfg.detector.channels != 2 {
            return Err(CoreError::range(
                "channels",
                cfg.detector.channels as f64,
                "channels == 2 (Vnet, Vm)",
                2.0,
                2.0,
            ));
        }
        for ch in [cfg.chain_vnet, cfg.chain_vm].into_iter().flatten() {
            ch.validate()?;
        }
        let f = cfg.detector.f;
        if 1 + cfg.extra_tones.len() > MAX_TONES {
            return Err(CoreError::Shape {
                name: "tones",
                what: "tones (at most 8)",
                expected: MAX_TONES,
                got: 1 + cfg.extra_tones.len(),
            });
        }
        let multi = !cfg.extra_tones.is_empty();
        if multi && cfg.method != Method::Phasor(Unknown::Rs) {
            return Err(CoreError::range(
                "method",
                0.0,
                "method == 'phasor' (estimate 'rs') with several tones",
                0.0,
                0.0,
            ));
        }
        let mut dets = Vec::with_capacity(1 + cfg.extra_tones.len());
        let mut solvers = Vec::with_capacity(dets.capacity());
        let mut omegas = Vec::with_capacity(dets.capacity());
        for &fk in core::iter::once(&f).chain(cfg.extra_tones.iter()) {
            dets.push(PhaseDetector::new(DetectorConfig {
                f: fk,
                ..cfg.detector
            })?);
            solvers.push(Solver::new(&cfg.circuit, &cfg.supply, fk, cfg.method)?);
            omegas.push(core::f64::consts::TAU * fk);
        }
        if multi {
            Identifier::new(&omegas, FitOptions::default())?; // validated once, here
        }
        let dt = cfg.detector.hop as f64 / cfg.detector.fs;
        let filter = cfg
            .filter_cutoff
            .map(|fc| LowPass1::new(fc, dt))
            .transpose()
            .map_err(|e| match e {
                // the caller knows this corner as `filter_cutoff`
                CoreError::OutOfRange {
                    name: "cutoff",
                    value,
                    rule,
                    lo,
                    hi,
                } => CoreError::OutOfRange {
                    name: "filter_cutoff",
                    value,
                    rule,
                    lo,
                    hi,
                },
                e => e,
            })?;
        let pid = match cfg.pid {
            Some(p) => {
                if (p.dt - dt).abs() > 1e-9 * dt {
                    return Err(CoreError::range(
                        "pid.dt",
                        p.dt,
                        "pid.dt == hop / fs",
                        dt,
                        dt,
                    ));
                }
                Some(Pid::new(p)?)
            }
            None => None,
        };
        let sensing = Sensing::new(
            &cfg.circuit,
            &cfg.supply,
            f,
            [cfg.chain_vnet, cfg.chain_vm],
            &omegas
                .iter()
                .map(|w| w / core::f64::consts::TAU / cfg.detector.fs)
                .collect::<Vec<f64>>(),
            cfg.detector.window_len as u64,
            cfg.detector.hop as u64,
        );
        Ok(Pipeline {
            dets,
            solvers,
            omegas,
            chain_vnet: cfg.chain_vnet,
            chain_vm: cfg.chain_vm,
            calibration: cfg.calibration,
            filter,
            pid,
            f,
            setpoint: f64::NAN,
            last: WindowRecord {
                ca: f64::NAN,
                x: f64::NAN,
                x_filtered: f64::NAN,
                command: f64::NAN,
                ..Default::default()
            },
            sensing,
            health: None,
            drive: f64::NAN,
            dt,
            saved: Saved {
                filter,
                pid,
                health: None,
                last: WindowRecord::default(),
            },
        })
    }

    /// Remember the state a rejected block must leave ([`Pipeline::rollback`]).
    #[inline]
    fn save(&mut self) {
        self.dets.iter_mut().for_each(PhaseDetector::save);
        self.saved.filter = self.filter;
        self.saved.pid = self.pid;
        if self.health.is_some() {
            self.saved.health = self.health;
        }
        self.saved.last = self.last;
    }

    /// Put back what [`Pipeline::save`] remembered.
    fn rollback(&mut self) {
        self.dets.iter_mut().for_each(PhaseDetector::rollback);
        self.filter = self.saved.filter;
        self.pid = self.saved.pid;
        if self.health.is_some() {
            self.health = self.saved.health;
        }
        self.last = self.saved.last;
    }

    /// Switch the health monitor on (validated; history starts afresh) or off (`None`).
    pub fn set_health(&mut self, cfg: Option<HealthConfig>) -> Result<()> {
        self.health = cfg
            .map(|c| HealthMonitor::new(c, self.sensing))
            .transpose()?;
        Ok(())
    }

    /// The health monitor, if on.
    pub fn health(&self) -> Option<&HealthMonitor> {
        self.health.as_ref()
    }

    /// The health monitor, if on (e.g. to clear a latched safe state).
    pub fn health_mut(&mut self) -> Option<&mut HealthMonitor> {
        self.health.as_mut()
    }

    /// The HV command on the supply, V, for pipelines without a controller (the monitor's
    /// 0 V baseline needs it; with a controller its own command is used).
    pub fn set_drive(&mut self, v: f64) {
        self.drive = v;
    }

    /// The HV command set with [`Pipeline::set_drive`], V.
    pub fn drive(&self) -> f64 {
        self.drive
    }

    /// Declare `n` samples lost from the stream: the detectors are advanced over them (fed
    /// the last window's mean per channel with the monitor on, zeros without), so the
    /// absolute phase reference of the following samples stays right; windows overlapping
    /// the gap carry [`crate::health::faults::LOST_SAMPLES`]. Records of the windows the gap
    /// completes go to `records` as in [`Pipeline::process`]; returns their number.
    pub fn gap(&mut self, n: u64, records: &mut [WindowRecord]) -> Result<usize> {
        const CHUNK: usize = 256;
        let start = self.dets[0].samples_seen();
        let fill = match self.health.as_mut() {
            Some(h) => h.lose(start, n),
            None => [0.0; 2],
        };
        let mut buf = [0.0f64; 2 * CHUNK];
        for fr in buf.chunks_exact_mut(2) {
            fr.copy_from_slice(&fill);
        }
        let (mut left, mut done) = (n, 0usize);
        while left > 0 {
            let k = left.min(CHUNK as u64) as usize;
            let fr = Frames::interleaved(&buf[..2 * k], 2)?;
            let rest = records.get_mut(done..).unwrap_or(&mut []);
            done += self.feed(&fr, rest, false)?;
            left -= k as u64;
        }
        Ok(done)
    }

    /// Set the reference the controller tracks (units of the calibrated variable).
    pub fn set_setpoint(&mut self, r: f64) {
        self.setpoint = r;
    }

    /// The last window's record.
    pub fn last(&self) -> &WindowRecord {
        &self.last
    }

    /// The (first tone's) detector: sample counters, window spans.
    pub fn detector(&self) -> &PhaseDetector {
        &self.dets[0]
    }

    /// Number of sensing tones.
    pub fn tones(&self) -> usize {
        self.dets.len()
    }

    /// The controller, if any (e.g. for manual mode or reading its integral).
    pub fn pid_mut(&mut self) -> Option<&mut Pid> {
        self.pid.as_mut()
    }

    /// Windows that feeding `n` more frames completes.
    pub fn windows_for(&self, n: usize) -> usize {
        self.dets[0].outputs_for(n)
    }

    /// Forget the stream and the loop state.
    pub fn reset(&mut self) {
        self.dets.iter_mut().for_each(PhaseDetector::reset);
        if let Some(f) = self.filter.as_mut() {
            f.reset();
        }
        if let Some(p) = self.pid.as_mut() {
            p.reset();
        }
        if let Some(h) = self.health.as_mut() {
            h.reset();
        }
    }

    /// Feed a block of two-channel frames. Each completed window runs the whole chain; its
    /// record goes to `records[i]` while there is room (pass an empty slice to keep only
    /// [`Pipeline::last`]). Returns the number of windows completed.
    pub fn process<S: Sample>(
        &mut self,
        x: &Frames<'_, S>,
        records: &mut [WindowRecord],
    ) -> Result<usize> {
        self.feed(x, records, true)
    }

    /// [`Pipeline::process`]; `observe`: the samples are real (not a gap's fill) and go to
    /// the health monitor's statistics.
    ///
    /// A rejected block leaves the pipeline where it was: the samples are checked first
    /// (NaN, infinities, magnitudes beyond [`crate::demod::MAX_SAMPLE`]), the state is
    /// remembered, and when a window still goes wrong (the caller changed the samples
    /// while the call ran, or the sums overflowed) every detector, the filter, the
    /// controller, the health monitor and [`Pipeline::last`] are put back before the
    /// error returns. `records` may have been written in part.
    fn feed<S: Sample>(
        &mut self,
        x: &Frames<'_, S>,
        records: &mut [WindowRecord],
        observe: bool,
    ) -> Result<usize> {
        if x.channels() != 2 {
            return Err(CoreError::Shape {
                name: "x",
                what: "channels",
                expected: 2,
                got: x.channels(),
            });
        }
        if let Some(i) = x.first_beyond(crate::demod::MAX_SAMPLE) {
            return Err(crate::demod::detector::bad_sample(x, i));
        }
        self.save();
        match self.feed_checked(x, records, observe) {
            Ok(m)
                if self.dets.iter().all(PhaseDetector::accumulators_finite)
                    && self
                        .health
                        .as_ref()
                        .is_none_or(|h| h.state().samples_clean()) =>
            {
                Ok(m)
            }
            r => {
                self.rollback();
                Err(match x.first_beyond(crate::demod::MAX_SAMPLE) {
                    Some(i) => crate::demod::detector::bad_sample(x, i),
                    None => r.err().unwrap_or(CoreError::Overflow {
                        name: "x",
                        index: 0,
                    }),
                })
            }
        }
    }

    /// The windows of a checked block ([`Pipeline::feed`]).
    fn feed_checked<S: Sample>(
        &mut self,
        x: &Frames<'_, S>,
        records: &mut [WindowRecord],
        observe: bool,
    ) -> Result<usize> {
        let det0 = &self.dets[0];
        let m = det0.outputs_for(x.len());
        let n_win = det0.config().window_len as u64;
        let hop = det0.config().hop as u64;
        let mut done = 0usize; // frames of `x` fed so far
        let mut ph = [[Complex64::new(0.0, 0.0); 2]; MAX_TONES];
        for w in 0..m {
            // the sample index that completes the next window, relative to this block
            let d = &self.dets[0];
            let end = (d.windows_emitted() * hop + n_win - d.samples_seen()) as usize + done;
            let piece = x.slice(done, end).ok_or(CoreError::Shape {
                name: "x",
                what: "frames",
                expected: end,
                got: x.len(),
            })?;
            let (start, seen) = (d.windows_emitted() * hop, d.samples_seen());
            if let (true, Some(h)) = (observe, self.health.as_mut()) {
                h.observe(&piece, seen);
            }
            for (det, p) in self.dets.iter_mut().zip(ph.iter_mut()) {
                let got = det.feed(&piece, p)?;
                debug_assert_eq!(got, 1);
            }
            done = end;
            let rec = self.window(&ph[..self.dets.len()], start);
            if let Some(r) = records.get_mut(w) {
                *r = rec;
            }
        }
        if done < x.len() {
            let rest = x.slice(done, x.len()).ok_or(CoreError::Shape {
                name: "x",
                what: "frames",
                expected: x.len(),
                got: done,
            })?;
            let seen = self.dets[0].samples_seen();
            if let (true, Some(h)) = (observe, self.health.as_mut()) {
                h.observe(&rest, seen);
            }
            for det in self.dets.iter_mut() {
                let got = det.feed(&rest, &mut [])?;
                debug_assert_eq!(got, 0);
            }
        }
        Ok(m)
    }

    /// The per-window chain after the detectors: `ph[k] = [Vnet, Vm]` of tone `k`; the
    /// window's first sample is `start` (absolute).
    #[inline]
    fn window(&mut self, ph: &[[Complex64; 2]], start: u64) -> WindowRecord {
        let f0 = self.f;
        let vnet = deembed(self.chain_vnet, ph[0][0], f0);
        let vm = deembed(self.chain_vm, ph[0][1], f0);
        let (s, g, rs_sigma, determined) = self.estimate(ph, vnet, vm);
        let faults = match self.health.as_mut() {
            Some(h) => h.classify(&WindowView {
                vnet,
                vm,
                vm_tones: {
                    let mut t = [Complex64::new(0.0, 0.0); MAX_TONES];
                    for (d, p) in t.iter_mut().zip(ph) {
                        *d = p[1];
                    }
                    t
                },
                ca: s.ca,
                rs: s.rs,
                g,
                rs_sigma,
                command: if self.pid.is_some() {
                    self.last.command
                } else {
                    self.drive
                },
                start,
                dt: self.dt,
            }),
            None => 0,
        };
        // a calibration map that overflows for this Ca gives NaN, flagged in the status
        let (x, cal_overflow) = match (&self.calibration, s.status) {
            (Some(cal), Status::Ok) => match cal.try_eval(s.ca) {
                Ok(v) => (v, false),
                Err(_) => (f64::NAN, true),
            },
            (None, Status::Ok) => (s.ca, false),
            _ => (f64::NAN, false),
        };
        // A failed solve (or a window the monitor holds) gives NaN to the filter and the
        // controller: the filter keeps its state, the controller holds (and flags it).
        let held = self
            .health
            .as_ref()
            .is_some_and(|h| h.raw() & h.config().hold_mask != 0);
        let x_ctl = if held { f64::NAN } else { x };
        let x_filtered = match self.filter.as_mut() {
            Some(f) if x_ctl.is_finite() => f.step(x_ctl),
            _ => x_ctl,
        };
        let (command, pid_flags) = match self.pid.as_mut() {
            Some(p) => control(p, self.health.as_mut(), self.setpoint, x_filtered),
            None => (f64::NAN, 0),
        };
        self.last = WindowRecord {
            vnet,
            vm,
            ca: s.ca,
            // the record's Rs and Rp only where the window's data determine them (the
            // health monitor above weighs the estimate by its standard deviation)
            rs: if determined[0] { s.rs } else { f64::NAN },
            rp: if determined[1] { s.rp } else { f64::NAN },
            x,
            x_filtered,
            command,
            setpoint: self.setpoint,
            status: (s.status as u32
                | (pid_flags as u32) << 8
                | if cal_overflow {
                    CALIBRATION_OVERFLOW
                } else {
                    0
                }) as f64,
            faults: faults as f64,
        };
        self.last
    }

    /// Ca, Rs, Rp of one window: the tone-0 solve, or with several tones the joint fit
    /// (then also its G, S, the standard deviation of Rs, Ω (NaN otherwise), and whether
    /// the window's data determine Rs and G ([`crate::identify::ParamStatus::Ok`]; always
    /// with one tone, whose Rs is the measurement's own)).
    #[inline]
    fn estimate(
        &self,
        ph: &[[Complex64; 2]],
        vnet: Complex64,
        vm: Complex64,
    ) -> (Solution, f64, f64, [bool; 2]) {
        let mut s = self.solvers[0].solve_one(vnet, vm);
        if self.dets.len() == 1 {
            return (s, f64::NAN, f64::NAN, [true, true]);
        }
        // Zt per tone from its phasor solve, then the joint (Rs, Ca, G) fit
        let mut zt = [Complex64::new(0.0, 0.0); MAX_TONES];
        // the first tone whose solve failed names the window's status
        let mut failed = s.status;
        for (k, (p, solver)) in ph.iter().zip(&self.solvers).enumerate() {
            let fk = self.omegas[k] / core::f64::consts::TAU;
            let sk = if k == 0 {
                s
            } else {
                solver.solve_one(
                    deembed(self.chain_vnet, p[0], fk),
                    deembed(self.chain_vm, p[1], fk),
                )
            };
            if failed == Status::Ok {
                failed = sk.status;
            }
            zt[k] = Complex64::new(sk.rs, -1.0 / (self.omegas[k] * sk.ca));
        }
        let fit = match Identifier::new(&self.omegas, FitOptions::default()) {
            Ok(id) if failed == Status::Ok => id.fit(&zt[..self.dets.len()], None),
            Ok(_) => return (Solution::failed(failed), f64::NAN, f64::NAN, [true, true]),
            Err(_) => {
                return (
                    Solution::failed(Status::NotFinite),
                    f64::NAN,
                    f64::NAN,
                    [true, true],
                )
            }
        };
        if fit.status != FitStatus::Ok {
            return (
                Solution::failed(Status::NotCapacitive),
                f64::NAN,
                f64::NAN,
                [true, true],
            );
        }
        s.ca = fit.ca;
        s.rs = fit.rs;
        s.rp = if fit.g > 0.0 {
            1.0 / fit.g
        } else {
            f64::INFINITY
        };
        let determined = [
            fit.rs_status == ParamStatus::Ok,
            fit.g_status == ParamStatus::Ok,
        ];
        (s, fit.g, libm::sqrt(fit.cov[0][0]), determined)
    }
}

/// A channel's phasor at the chain input (unchanged without a chain).
#[inline]
fn deembed(c: Option<Chain>, z: Complex64, f: f64) -> Complex64 {
    c.map_or(z, |c| c.input_phasor(z, f))
}

/// One controller step under the health monitor: in the safe state the command is the
/// monitor's ramp and the controller is held (integrator frozen); leaving it, the
/// controller restarts bumplessly from the ramped command (through its manual mode).
#[inline]
fn control(p: &mut Pid, h: Option<&mut HealthMonitor>, r: f64, y: f64) -> (f64, u8) {
    if let Some(h) = h {
        if let Some(u) = h.safe_command() {
            return (u, p.step(r, f64::NAN, 0.0).flags);
        }
        if let Some(u0) = h.take_resume() {
            if !p.is_manual() {
                if !y.is_finite() {
                    h.defer_resume();
                    return (u0, p.step(r, f64::NAN, 0.0).flags);
                }
                p.set_manual(u0);
                let o = p.step(r, y, 0.0);
                p.set_auto();
                return (o.u, o.flags);
            }
        }
    }
    let o = p.step(r, y, 0.0);
    (o.u, o.flags)
}

impl WindowRecord {
    /// The record from its numbers (the order of [`WindowRecord::FIELDS`]).
    pub fn from_array(a: [f64; 13]) -> Self {
        WindowRecord {
            vnet: Complex64::new(a[0], a[1]),
            vm: Complex64::new(a[2], a[3]),
            ca: a[4],
            rs: a[5],
            rp: a[6],
            x: a[7],
            x_filtered: a[8],
            command: a[9],
            setpoint: a[10],
            status: a[11],
            faults: a[12],
        }
    }
}

/// Checkpoints ([`crate::state`]): every component's state, validated as a whole.
impl Pipeline {
    /// Fingerprint of the whole configuration: every detector (and its tables), both
    /// chains, every solver (method and circuit constants), the calibration, the filter
    /// and the controller.
    pub fn fingerprint(&self) -> u64 {
        use crate::state::Fingerprint;
        let mut h = Fingerprint::new().tag("Pipeline").f64(self.f);
        for d in &self.dets {
            h = h.u64(d.fingerprint());
        }
        for (name, c) in [("chain_vnet", self.chain_vnet), ("chain_vm", self.chain_vm)] {
            h = h.tag(name);
            if let Some(c) = c {
                h = h
                    .f64s(&[
                        c.gain,
                        c.attenuation,
                        c.cutoff,
                        c.q,
                        c.offset,
                        c.adc.v_min,
                        c.adc.v_max,
                    ])
                    .u64(c.adc.bits as u64);
                if c.adc.offset_code != 0 {
                    // (only when set: the fingerprints of straight-binary chains stay)
                    h = h.tag("offset_code").u64(c.adc.offset_code as u64);
                }
            }
        }
        for (s, w) in self.solvers.iter().zip(&self.omegas) {
            let m = match s.method() {
                Method::A1Printed => 0,
                Method::A1 => 1,
                Method::A1Exact => 2,
                Method::Phasor(Unknown::Rs) => 3,
                Method::Phasor(Unknown::Rp) => 4,
            };
            h = h.tag("solver").u64(m).f64s(&[
                *w, s.omega, s.inv_rm, s.wct, s.rs, s.zsup.re, s.zsup.im, s.zsup_mag, s.cos_rho,
                s.sin_rho, s.a1_mag, s.a1_rho,
            ]);
        }
        h = h.tag("calibration");
        h = match &self.calibration {
            None => h,
            Some(CalibrationMap::Polynomial(p)) => {
                h.u64(1).f64s(p.coeffs()).f64(p.centre()).f64(p.scale())
            }
            Some(CalibrationMap::Exponential(e)) => {
                h.u64(2).f64s(&[e.a, e.b, e.c, e.centre, e.scale])
            }
            Some(CalibrationMap::Monotone(m)) => h.u64(3).f64s(m.x()).f64s(m.y()).f64s(m.slopes()),
        };
        h = h
            .tag("filter")
            .u64(self.filter.map_or(0, |f| f.fingerprint()));
        h = h.tag("pid").u64(self.pid.map_or(0, |p| p.fingerprint()));
        h = h.tag("health");
        if let Some(m) = &self.health {
            let c = m.config();
            h = h
                .f64s(&[
                    c.clip_fraction,
                    c.stuck_span,
                    c.stuck_periods,
                    c.transient_crest,
                    c.open_ca,
                    c.short_impedance,
                    c.max_tan_delta,
                    c.tail_periods,
                    c.tail_residual,
                    c.leak_conductance,
                    c.leak_charge,
                    c.leak_current,
                    c.dc_loss_fraction,
                    c.jump_factor,
                    c.jump_floor,
                    c.rs_rise,
                    c.drift_fraction,
                    c.zero_command,
                    c.drift_settle,
                    c.ramp_rate,
                ])
                .u64(c.leak_windows as u64)
                .u64(c.baseline_windows as u64)
                .u64(c.clear_windows as u64)
                .u64(c.hold_mask as u64)
                .u64(c.safe_mask as u64)
                .u64(c.latch as u64);
        }
        h.finish()
    }

    /// A snapshot of the whole pipeline: each tone's detector, the filter, the controller,
    /// the setpoint and the last record.
    pub fn state(&self) -> crate::state::PipelineState {
        crate::state::PipelineState {
            fingerprint: self.fingerprint(),
            detectors: self.dets.iter().map(PhaseDetector::state).collect(),
            filter: self.filter.map(|f| f.state()),
            pid: self.pid.map(|p| p.state()),
            setpoint: self.setpoint,
            drive: self.drive,
            health: self.health.as_ref().map(|h| *h.state()),
            last: self.last,
        }
    }

    /// Resume from a snapshot taken by [`Pipeline::state`] of a pipeline with the same
    /// configuration: feeding the rest of the stream gives records bit-identical to the
    /// uninterrupted pipeline's. Every component is checked before anything changes, so on
    /// error the pipeline is as it was.
    pub fn restore(&mut self, s: &crate::state::PipelineState) -> Result<()> {
        use crate::state::invalid;
        if s.fingerprint != self.fingerprint() {
            return Err(invalid(
                "it was taken from a Pipeline with another configuration (detector, circuit, supply, method, chains, calibration, filter or controller)",
            ));
        }
        if s.detectors.len() != self.dets.len() {
            return Err(invalid("wrong number of detectors (sensing tones)"));
        }
        for (d, ds) in self.dets.iter().zip(&s.detectors) {
            d.check_state(ds)?;
        }
        let d0 = &s.detectors[0];
        if s.detectors
            .iter()
            .any(|d| (d.samples_seen, d.windows_emitted) != (d0.samples_seen, d0.windows_emitted))
        {
            return Err(invalid("the tones' detectors are not at the same sample"));
        }
        match (&self.filter, &s.filter) {
            (Some(f), Some(fs)) => f.check_state(fs)?,
            (None, None) => {}
            _ => return Err(invalid("a low-pass state is missing or unexpected")),
        }
        match (&self.pid, &s.pid) {
            (Some(p), Some(ps)) => p.check_state(ps)?,
            (None, None) => {}
            _ => return Err(invalid("a controller state is missing or unexpected")),
        }
        if s.setpoint.is_infinite() {
            return Err(invalid("the setpoint is infinite"));
        }
        if s.drive.is_infinite() {
            return Err(invalid("the drive is infinite"));
        }
        if self.health.is_some() != s.health.is_some() {
            return Err(invalid("a health-monitor state is missing or unexpected"));
        }
        // everything checked: apply (these cannot fail now)
        for (d, ds) in self.dets.iter_mut().zip(&s.detectors) {
            d.restore(ds)?;
        }
        if let (Some(f), Some(fs)) = (self.filter.as_mut(), &s.filter) {
            f.restore(fs)?;
        }
        if let (Some(p), Some(ps)) = (self.pid.as_mut(), &s.pid) {
            p.restore(ps)?;
        }
        self.setpoint = s.setpoint;
        self.drive = s.drive;
        if let (Some(m), Some(hs)) = (self.health.as_mut(), &s.health) {
            m.set_state(*hs);
        }
        self.last = s.last;
        Ok(())
    }
}

/// Run many pipelines (an array of actuators, each with its own configuration and state) on
/// their own blocks, in parallel across the current rayon pool. Each pipeline sees exactly
/// what it would see run alone, so the results are identical to running them one by one.
#[cfg(feature = "parallel")]
pub fn process_batch<S: Sample>(
    pipelines: &mut [Pipeline],
    inputs: &[Frames<'_, S>],
    records: &mut [&mut [WindowRecord]],
) -> Result<()> {
    use rayon::prelude::*;
    if inputs.len() != pipelines.len() || records.len() != pipelines.len() {
        return Err(CoreError::Shape {
            name: "x",
            what: "actuators",
            expected: pipelines.len(),
            got: if inputs.len() != pipelines.len() {
                inputs.len()
            } else {
                records.len()
            },
        });
    }
    pipelines
        .par_iter_mut()
        .zip(inputs.par_iter())
        .zip(records.par_iter_mut())
        .map(|((p, x), r)| p.process(x, r).map(|_| ()))
        .collect::<Result<()>>()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solve::{Network, Unknown};
    use alloc::vec;
    use alloc::vec::Vec;

    fn config() -> PipelineConfig {
        let chain = Chain::seed_board();
        let (fs, f, hop) = (40e3, 1e3, 400);
        PipelineConfig {
            detector: DetectorConfig {
                f,
                fs,
                window_len: 400,
                hop,
                channels: 2,
                algorithm: Algorithm::TableIq,
                window: WindowKind::Rectangular,
            },
            chain_vnet: Some(chain),
            chain_vm: Some(chain),
            circuit: Circuit::SEED,
            supply: Supply::SEED,
            method: Method::Phasor(Unknown::Rs),
            calibration: Some(CalibrationMap::Polynomial(
                Polynomial::new(&[0.0, 1e9], 0.0, 1.0).unwrap(),
            )),
            filter_cutoff: Some(5.0),
            pid: Some(PidConfig::new(0.045, 0.9, 0.001, hop as f64 / fs)),
            extra_tones: Vec::new(),
        }
    }

    /// ADC codes of both channels for a constant Ca, from the exact forward model.
    fn codes(cfg: &PipelineConfig, ca: f64, n: usize) -> Vec<f64> {
        let vnet = Complex64::new(12.0, 0.0);
        let net = Network::new(&cfg.circuit, &cfg.supply, cfg.detector.f, vnet).unwrap();
        let p = net.phasors(ca);
        let mut x = Vec::with_capacity(2 * n);
        // both channels through the same chain: phasor in codes = V · H(f) / LSB
        let chain = cfg.chain_vm.unwrap();
        let h = chain.response(cfg.detector.f) / chain.adc.lsb();
        let (a, b) = (vnet * h, p.vm * h);
        for m in 0..n {
            let (c, s) = crate::phase::unit_phasor(cfg.detector.f / cfg.detector.fs, m as u64);
            let e = Complex64::new(c, s);
            x.push((a * e).re);
            x.push((b * e).re);
        }
        x
    }

    #[test]
    fn fused_pipeline_equals_the_composed_pieces() {
        let cfg = config();
        let x = codes(&cfg, 200e-12, 4000);
        let mut pipe = Pipeline::new(&cfg).unwrap();
        pipe.set_setpoint(0.25);
        let mut recs = vec![WindowRecord::default(); 10];
        let fr = Frames::interleaved(&x, 2).unwrap();
        assert_eq!(pipe.process(&fr, &mut recs).unwrap(), 10);
        // compose by hand
        let mut det = PhaseDetector::new(cfg.detector).unwrap();
        let mut ph = vec![Complex64::new(0.0, 0.0); 20];
        det.process(&fr, &mut ph).unwrap();
        let solver = Solver::new(&cfg.circuit, &cfg.supply, 1e3, cfg.method).unwrap();
        let mut lp = LowPass1::new(5.0, 0.01).unwrap();
        let mut pid = Pid::new(cfg.pid.unwrap()).unwrap();
        for (w, r) in recs.iter().enumerate() {
            let vnet = cfg.chain_vnet.unwrap().input_phasor(ph[2 * w], 1e3);
            let vm = cfg.chain_vm.unwrap().input_phasor(ph[2 * w + 1], 1e3);
            let s = solver.solve_one(vnet, vm);
            let xv = cfg.calibration.unwrap().eval(s.ca);
            let xf = lp.step(xv);
            let u = pid.step(0.25, xf, 0.0).u;
            assert_eq!((r.ca, r.x, r.x_filtered, r.command), (s.ca, xv, xf, u));
            assert!((r.ca - 200e-12).abs() < 1e-9 * 200e-12, "{}", r.ca);
            assert_eq!(r.status as u16 & 0xff, 0);
        }
    }

    #[test]
    fn chunking_does_not_change_the_records() {
        let cfg = config();
        let x = codes(&cfg, 150e-12, 5000);
        let mut a = Pipeline::new(&cfg).unwrap();
        let mut ra = vec![WindowRecord::default(); 12];
        a.process(&Frames::interleaved(&x, 2).unwrap(), &mut ra)
            .unwrap();
        let mut b = Pipeline::new(&cfg).unwrap();
        let mut rb = Vec::new();
        let mut i = 0;
        for size in [1usize, 0, 399, 400, 1, 1234, 7].iter().cycle() {
            if i >= 5000 {
                break;
            }
            let e = (i + size).min(5000);
            let mut r = vec![WindowRecord::default(); 8];
            let m = b
                .process(&Frames::interleaved(&x[2 * i..2 * e], 2).unwrap(), &mut r)
                .unwrap();
            rb.extend_from_slice(&r[..m]);
            i = e;
        }
        assert_eq!(rb.len(), 12);
        for (p, q) in ra.iter().zip(&rb) {
            assert!((p.ca - q.ca).abs() < 1e-12 * p.ca);
        }
    }

    #[cfg(feature = "parallel")]
    #[test]
    fn batch_equals_one_by_one() {
        let base = config();
        let cas = [100e-12, 180e-12, 260e-12, 340e-12, 420e-12];
        let data: Vec<Vec<f64>> = cas.iter().map(|&c| codes(&base, c, 2000)).collect();
        let mut pipes: Vec<Pipeline> = cas
            .iter()
            .map(|_| {
                let mut p = Pipeline::new(&base).unwrap();
                p.set_setpoint(0.3);
                p
            })
            .collect();
        let mut alone = pipes.clone();
        let frames: Vec<Frames<'_, f64>> = data
            .iter()
            .map(|d| Frames::interleaved(d, 2).unwrap())
            .collect();
        let mut bufs = vec![vec![WindowRecord::default(); 5]; cas.len()];
        let mut views: Vec<&mut [WindowRecord]> =
            bufs.iter_mut().map(|b| b.as_mut_slice()).collect();
        process_batch(&mut pipes, &frames, &mut views).unwrap();
        for (i, p) in alone.iter_mut().enumerate() {
            let mut r = vec![WindowRecord::default(); 5];
            p.process(&frames[i], &mut r).unwrap();
            assert_eq!(r, bufs[i]);
            assert!((r[4].ca - cas[i]).abs() < 1e-9 * cas[i]);
        }
        let mut short: Vec<&mut [WindowRecord]> = Vec::new();
        assert_eq!(
            process_batch(&mut pipes, &frames, &mut short)
                .unwrap_err()
                .parameter(),
            "x"
        );
    }

    #[test]
    fn multi_tone_identifies_rs_ca_and_rp() {
        let mut cfg = config();
        cfg.calibration = None;
        cfg.pid = None;
        cfg.filter_cutoff = None;
        cfg.chain_vnet = None;
        cfg.chain_vm = None;
        cfg.extra_tones = vec![3_100.0, 7_300.0]; // integer cycles in 400 samples at 40 kHz
        let truth = Circuit {
            rs: 20e3,
            rp: 2e6,
            ..cfg.circuit
        };
        let tones = [1e3, 3_100.0, 7_300.0];
        let vm: Vec<Complex64> = tones
            .iter()
            .map(|&f| {
                Network::new(&truth, &cfg.supply, f, Complex64::new(4.0, 0.0))
                    .unwrap()
                    .phasors(300e-12)
                    .vm
            })
            .collect();
        let n = 4000;
        let mut x = Vec::with_capacity(2 * n);
        for m in 0..n {
            let (mut a, mut b) = (0.0, 0.0);
            for (k, &f) in tones.iter().enumerate() {
                let (c, s) = crate::phase::unit_phasor(f / 40e3, m as u64);
                let e = Complex64::new(c, s);
                a += (Complex64::new(4.0, 0.0) * e).re;
                b += (vm[k] * e).re;
            }
            x.push(a);
            x.push(b);
        }
        let mut p = Pipeline::new(&cfg).unwrap();
        assert_eq!(p.tones(), 3);
        let mut r = vec![WindowRecord::default(); 10];
        assert_eq!(
            p.process(&Frames::interleaved(&x, 2).unwrap(), &mut r)
                .unwrap(),
            10
        );
        for w in &r {
            assert!((w.ca - 300e-12).abs() < 1e-9 * 300e-12, "ca {}", w.ca);
            assert!((w.rs - 20e3).abs() < 1e-5 * 20e3, "rs {}", w.rs);
            assert!((w.rp - 2e6).abs() < 1e-5 * 2e6, "rp {}", w.rp);
        }
        // single-tone phasor solve on the same data is biased by the lossy dielectric
        let mut one = config();
        (
            one.calibration,
            one.pid,
            one.filter_cutoff,
            one.chain_vnet,
            one.chain_vm,
        ) = (None, None, None, None, None);
        let mut q = Pipeline::new(&one).unwrap();
        let mut r1 = vec![WindowRecord::default(); 10];
        q.process(&Frames::interleaved(&x, 2).unwrap(), &mut r1)
            .unwrap();
        assert!((r1[3].ca / 300e-12 - 1.0).abs() > 0.01);
        let mut bad = cfg.clone();
        bad.method = Method::A1Exact;
        assert_eq!(Pipeline::new(&bad).unwrap_err().parameter(), "method");
    }

    /// Fuzz finding (pipeline target): when the first tone solved but a later one did
    /// not, the multi-tone window was recorded with NaN outputs and status `Ok` (the
    /// first tone's); it now carries the failing tone's status.
    #[test]
    fn a_failed_extra_tone_names_the_window_status() {
        let mut cfg = config();
        (
            cfg.calibration,
            cfg.pid,
            cfg.filter_cutoff,
            cfg.chain_vnet,
            cfg.chain_vm,
        ) = (None, None, None, None, None);
        cfg.extra_tones = vec![3_100.0];
        let vm = Network::new(&cfg.circuit, &cfg.supply, 1e3, Complex64::new(4.0, 0.0))
            .unwrap()
            .phasors(300e-12)
            .vm;
        // a physical 1 kHz measurement; at 3.1 kHz only Vm has a tone (|Vm| > |Vnet|)
        let x: Vec<f64> = (0..800)
            .flat_map(|m| {
                let (c, s) = crate::phase::unit_phasor(1e3 / 40e3, m as u64);
                let e = Complex64::new(c, s);
                let (c3, _) = crate::phase::unit_phasor(3_100.0 / 40e3, m as u64);
                [(Complex64::new(4.0, 0.0) * e).re, (vm * e).re + 0.5 * c3]
            })
            .collect();
        let mut p = Pipeline::new(&cfg).unwrap();
        let mut r = vec![WindowRecord::default(); 2];
        p.process(&Frames::interleaved(&x, 2).unwrap(), &mut r)
            .unwrap();
        for w in &r {
            assert!(w.ca.is_nan());
            assert_eq!(
                w.status as u16 & 0xff,
                Status::VmNotBelowVnet as u16,
                "{w:?}"
            );
        }
    }

    #[test]
    fn configuration_is_validated_once_by_name() {
        let mut c = config();
        c.pid = Some(PidConfig::new(1.0, 0.0, 0.0, 0.02));
        assert_eq!(Pipeline::new(&c).unwrap_err().parameter(), "pid.dt");
        let mut c = config();
        c.detector.channels = 3;
        assert_eq!(Pipeline::new(&c).unwrap_err().parameter(), "channels");
        let mut c = config();
        c.filter_cutoff = Some(-1.0);
        assert_eq!(Pipeline::new(&c).unwrap_err().parameter(), "filter_cutoff");
    }

    #[test]
    fn a_declared_gap_keeps_the_phase_reference_and_flags_its_windows() {
        use crate::health::{faults, HealthConfig};
        let mut cfg = config();
        (cfg.pid, cfg.filter_cutoff, cfg.calibration) = (None, None, None);
        let health = HealthConfig {
            clear_windows: 1,
            ..HealthConfig::default()
        };
        let x = codes(&cfg, 200e-12, 4000);
        (cfg.chain_vnet, cfg.chain_vm) = (None, None); // volts: no ADC rails around 0
                                                       // reference: the whole stream
        let mut a = Pipeline::new(&cfg).unwrap();
        a.set_health(Some(health)).unwrap();
        let mut ra = vec![WindowRecord::default(); 10];
        a.process(&Frames::interleaved(&x, 2).unwrap(), &mut ra)
            .unwrap();
        // samples 1000..1777 lost: windows 2, 3 and 4 overlap them
        let mut b = Pipeline::new(&cfg).unwrap();
        b.set_health(Some(health)).unwrap();
        let mut rb = vec![WindowRecord::default(); 10];
        let mut k = b
            .process(&Frames::interleaved(&x[..2000], 2).unwrap(), &mut rb)
            .unwrap();
        k += b.gap(777, &mut rb[k..]).unwrap();
        k += b
            .process(
                &Frames::interleaved(&x[2 * 1777..], 2).unwrap(),
                &mut rb[k..],
            )
            .unwrap();
        assert_eq!(k, 10);
        assert_eq!(b.detector().samples_seen(), 4000);
        for (w, (p, q)) in ra.iter().zip(&rb).enumerate() {
            let lost = q.faults as u16 & faults::LOST_SAMPLES != 0;
            assert_eq!(lost, (2..=4).contains(&w), "window {w}");
            if !lost {
                assert_eq!((p.vnet, p.vm, p.ca), (q.vnet, q.vm, q.ca), "window {w}");
                assert_eq!(q.faults, 0.0, "window {w}");
            }
        }
        // without a monitor the gap is filled with zeros and nothing is flagged
        let mut c = Pipeline::new(&cfg).unwrap();
        let mut rc = vec![WindowRecord::default(); 10];
        c.process(&Frames::interleaved(&x[..2000], 2).unwrap(), &mut rc)
            .unwrap();
        assert_eq!(c.gap(777, &mut rc).unwrap(), 2); // windows 2 and 3
        assert_eq!(rc[0].faults, 0.0);
    }

    #[test]
    fn the_safe_state_ramps_the_command_and_freezes_the_integrator() {
        use crate::health::{faults, HealthConfig};
        let mut cfg = config();
        cfg.calibration = None; // control Ca itself (F), command in V
        cfg.filter_cutoff = None;
        cfg.pid = Some(PidConfig::new(0.0, 1e12, 0.0, 0.01));
        let good = codes(&cfg, 200e-12, 8000);
        let open = codes(&cfg, 1e-12, 4000);
        (cfg.chain_vnet, cfg.chain_vm) = (None, None); // volts: no ADC rails around 0
        let mut p = Pipeline::new(&cfg).unwrap();
        p.set_health(Some(HealthConfig {
            ramp_rate: 1000.0,
            latch: true,
            ..HealthConfig::default()
        }))
        .unwrap();
        p.set_setpoint(250e-12);
        p.pid_mut().unwrap().set_integral(50.0);
        let mut r = [WindowRecord::default(); 2];
        p.process(&Frames::interleaved(&good[..1600], 2).unwrap(), &mut r)
            .unwrap();
        let (u0, i0) = (r[1].command, p.pid_mut().unwrap().integral());
        assert!(u0 > 50.0 && r[1].faults == 0.0, "{u0} {}", r[1].faults);
        // the transducer opens (1 pF): safe state, 1000 V/s × 10 ms = 10 V per window
        let mut r = [WindowRecord::default(); 10];
        p.process(&Frames::interleaved(&open, 2).unwrap(), &mut r)
            .unwrap();
        for (k, w) in r.iter().enumerate() {
            let f = w.faults as u16;
            assert_ne!(f & faults::OPEN, 0);
            assert_ne!(f & faults::SAFE_STATE, 0);
            assert!((w.command - (u0 - 10.0 * (k + 1) as f64).max(0.0)).abs() < 1e-9);
        }
        assert_eq!(p.pid_mut().unwrap().integral(), i0);
        // latched: healthy again but still safe until cleared, then bumpless from 0 V
        let mut r = [WindowRecord::default(); 20];
        p.process(&Frames::interleaved(&good, 2).unwrap(), &mut r)
            .unwrap();
        assert!(r.iter().all(|w| w.command == 0.0));
        p.health_mut().unwrap().clear_latch();
        let mut r = [WindowRecord::default(); 2];
        p.process(&Frames::interleaved(&good[..1600], 2).unwrap(), &mut r)
            .unwrap();
        assert_eq!(r[0].command, 0.0);
        assert_eq!(r[0].faults, 0.0);
        assert!(r[1].command > 0.0 && r[1].command < 1.0, "{}", r[1].command);
    }

    #[test]
    fn failed_solves_hold_the_command() {
        let cfg = config();
        let mut p = Pipeline::new(&cfg).unwrap();
        p.set_setpoint(0.2);
        let x = codes(&cfg, 200e-12, 800);
        p.process(&Frames::interleaved(&x, 2).unwrap(), &mut [])
            .unwrap();
        let held = p.last().command;
        let zeros = vec![0.0f64; 800]; // no signal
        let mut r = [WindowRecord::default(); 1];
        p.process(&Frames::interleaved(&zeros, 2).unwrap(), &mut r)
            .unwrap();
        assert!(r[0].ca.is_nan());
        assert_eq!(r[0].command, held);
        assert_eq!(r[0].status as u16 & 0xff, Status::NoSignal as u16);
        assert!(r[0].x_filtered.is_nan());
        assert_ne!(
            (r[0].status as u16) >> 8 & crate::control::flags::NAN_HOLD as u16,
            0
        );
    }
}
