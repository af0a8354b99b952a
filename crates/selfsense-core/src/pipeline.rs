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
//! The samples are read once: the block is cut at the sample that completes each window,
//! the detector is fed up to there (it emits exactly that window), and the rest of the
//! chain runs on the new phasors before the next piece is fed. Nothing allocates after
//! construction; every intermediate of every window can be written to a caller's record
//! buffer or skipped.
use crate::calibrate::CalibrationMap;
use crate::chain::Chain;
use crate::circuit::{Circuit, Supply};
use crate::control::{LowPass1, Pid, PidConfig};
use crate::demod::{DetectorConfig, Frames, PhaseDetector, Sample};
use crate::error::{CoreError, Result};
use crate::identify::{FitOptions, FitStatus, Identifier};
use crate::solve::{Method, Solver, Status, Unknown};
use alloc::vec::Vec;
use num_complex::Complex64;

/// Most sensing tones a pipeline demodulates at once.
pub const MAX_TONES: usize = 8;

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

/// Everything one window produced. `#[repr(C)]`: 12 × 8 bytes, so a record buffer can be
/// viewed as a `(m, 12)` float64 array (the status in the last column, as a float).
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
    /// Solver status (low byte, [`Status`] code) plus 256 × the PID flags, as a float.
    pub status: f64,
}

impl WindowRecord {
    /// Names of the record's twelve `f64` columns, in memory order.
    pub const FIELDS: [&'static str; 12] = [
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
    ];

    /// The record as twelve numbers (the order of [`WindowRecord::FIELDS`]).
    pub fn to_array(&self) -> [f64; 12] {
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
        })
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
    }

    /// A window whose solve failed: NaN all the way down, the command held.
    fn failed(&mut self, vnet: Complex64, vm: Complex64, status: Status) -> WindowRecord {
        let (command, pid_flags) = match self.pid.as_mut() {
            Some(p) => {
                let o = p.step(self.setpoint, f64::NAN, 0.0);
                (o.u, o.flags)
            }
            None => (f64::NAN, 0),
        };
        let n = f64::NAN;
        self.last = WindowRecord {
            vnet,
            vm,
            ca: n,
            rs: n,
            rp: n,
            x: n,
            x_filtered: n,
            command,
            setpoint: self.setpoint,
            status: (status as u16 | (pid_flags as u16) << 8) as f64,
        };
        self.last
    }

    /// Feed a block of two-channel frames. Each completed window runs the whole chain; its
    /// record goes to `records[i]` while there is room (pass an empty slice to keep only
    /// [`Pipeline::last`]). Returns the number of windows completed.
    pub fn process<S: Sample>(
        &mut self,
        x: &Frames<'_, S>,
        records: &mut [WindowRecord],
    ) -> Result<usize> {
        if x.channels() != 2 {
            return Err(CoreError::Shape {
                name: "x",
                what: "channels",
                expected: 2,
                got: x.channels(),
            });
        }
        if let Some(i) = x.first_non_finite() {
            return Err(CoreError::NotFinite {
                name: "x",
                index: i,
            });
        }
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
            for (det, p) in self.dets.iter_mut().zip(ph.iter_mut()) {
                let got = det.process(&piece, p)?;
                debug_assert_eq!(got, 1);
            }
            done = end;
            let rec = self.window(&ph[..self.dets.len()]);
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
            for det in self.dets.iter_mut() {
                let got = det.process(&rest, &mut [])?;
                debug_assert_eq!(got, 0);
            }
        }
        Ok(m)
    }

    /// The per-window chain after the detectors: `ph[k] = [Vnet, Vm]` of tone `k`.
    #[inline]
    fn window(&mut self, ph: &[[Complex64; 2]]) -> WindowRecord {
        let deembed =
            |c: Option<Chain>, z: Complex64, f: f64| c.map_or(z, |c| c.input_phasor(z, f));
        let f0 = self.f;
        let vnet = deembed(self.chain_vnet, ph[0][0], f0);
        let vm = deembed(self.chain_vm, ph[0][1], f0);
        let mut s = self.solvers[0].solve_one(vnet, vm);
        if self.dets.len() > 1 {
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
                Ok(_) => return self.failed(vnet, vm, failed),
                Err(_) => return self.failed(vnet, vm, Status::NotFinite),
            };
            if fit.status != FitStatus::Ok {
                return self.failed(vnet, vm, Status::NotCapacitive);
            }
            s.ca = fit.ca;
            s.rs = fit.rs;
            s.rp = if fit.g > 0.0 {
                1.0 / fit.g
            } else {
                f64::INFINITY
            };
        }
        let x = match (&self.calibration, s.status) {
            (Some(cal), Status::Ok) => cal.eval(s.ca),
            (None, Status::Ok) => s.ca,
            _ => f64::NAN,
        };
        // A failed solve gives NaN all the way down: the filter keeps its state and the
        // controller holds its last command (and flags it).
        let x_filtered = match self.filter.as_mut() {
            Some(f) if x.is_finite() => f.step(x),
            _ => x,
        };
        let (command, pid_flags) = match self.pid.as_mut() {
            Some(p) => {
                let o = p.step(self.setpoint, x_filtered, 0.0);
                (o.u, o.flags)
            }
            None => (f64::NAN, 0),
        };
        self.last = WindowRecord {
            vnet,
            vm,
            ca: s.ca,
            rs: s.rs,
            rp: s.rp,
            x,
            x_filtered,
            command,
            setpoint: self.setpoint,
            status: (s.status as u16 | (pid_flags as u16) << 8) as f64,
        };
        self.last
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
    use crate::calibrate::Polynomial;
    use crate::demod::{Algorithm, WindowKind};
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
            circuit: Circuit {
                rm: 31.1e3,
                ct: 220e-12,
                rs: 1.0,
                rp: f64::INFINITY,
            },
            supply: Supply {
                rps: 70.7,
                rpp: 6.4e9,
                cf: 3000e-12,
            },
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
