//! The streaming single-bin DFT phase detector.
use super::frames::{Frames, Sample};
use super::kernels;
use super::window::WindowKind;
use crate::error::{check, CoreError, Result};
use crate::phase::{frac_cycles, unit_phasor};
use crate::state::{invalid, DetectorState, Fingerprint};
use alloc::vec;
use alloc::vec::Vec;
use num_complex::Complex64;

/// How a window's single DFT bin is computed. All give the same phasor up to rounding
/// (the `f32` and Q15 kernels up to their precision, stated on each).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Algorithm {
    /// Goertzel's second-order recursion with the exact phase finish: needs no table
    /// (only the window weights when the window is not rectangular); one recursion per
    /// channel, latency-bound.
    Goertzel,
    /// Table-driven I/Q demodulation: a dot product of the samples with a precomputed
    /// `w[n]·e^{-jωn}` table; vectorised, the fast path.
    TableIq,
    /// [`Algorithm::TableIq`] with an `f32` table and `f32` sums (two lanes per channel),
    /// for MCUs with a single-precision FPU (Cortex-M4F): the window's sums are rounded
    /// to `f32` (about `N · 2^-24` of `Σ|t·x|` at worst, 6e-8 relative for a clean
    /// window in practice); the phase reference is an exact integer phase with its cosine
    /// and sine in `f32` (within 3e-7; a common factor of both channels, which the solve's
    /// ratio cancels), and everything after the bin is `f64`.
    TableIqF32,
    /// Exact integer I/Q for int16 ADC codes: the table quantised to Q15 (scaled so that
    /// its largest entry is 32767; each entry within half a step of the `f64` table's),
    /// int16 × int16 products summed exactly in 64-bit integers (one `SMLAL` per
    /// multiply-accumulate on a Cortex-M4/M7), so every machine and every way of cutting
    /// the stream gives the same bits. Takes `i16` samples only; windows up to 2^23
    /// samples. The phase reference as in [`Algorithm::TableIqF32`]; everything after the
    /// bin is `f64`.
    TableIqQ15,
}

impl Algorithm {
    /// Whether the algorithm is one of the table-driven I/Q kernels.
    fn is_table(self) -> bool {
        !matches!(self, Algorithm::Goertzel)
    }
}

/// Largest window of the Q15 kernel: its sums (each product below 2^30) stay below 2^53,
/// where their `f64` accumulators are exact.
const MAX_Q15_LEN: usize = 1 << 23;

/// Parameters of a [`PhaseDetector`]. SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectorConfig {
    /// Sensing frequency `f`, Hz; `0 < f < fs/2`.
    pub f: f64,
    /// Sample rate `fs`, Hz; finite and positive.
    pub fs: f64,
    /// Window length `N`, samples; `N >= 2`.
    pub window_len: usize,
    /// Hop `H` between window starts, samples; `1 <= H <= N`.
    pub hop: usize,
    /// Number of channels demodulated in lockstep, `C >= 1`.
    pub channels: usize,
    /// Algorithm.
    pub algorithm: Algorithm,
    /// Window function.
    pub window: WindowKind,
}

impl DetectorConfig {
    /// Validate every field; the first invalid one is reported by name.
    pub fn validate(&self) -> Result<()> {
        check::positive_rule("fs", self.fs, "0 < fs < inf")?;
        let nyq = self.fs / 2.0;
        if !(self.f.is_finite() && self.f > 0.0 && self.f < nyq) {
            return Err(CoreError::range("f", self.f, "0 < f < fs/2", 0.0, nyq));
        }
        // f/fs must be representable well away from DC (not underflowing to 0).
        let ratio = self.f / self.fs;
        if ratio.is_nan() || ratio < 1e-12 {
            return Err(CoreError::range(
                "f",
                self.f,
                "f >= 1e-12 * fs",
                1e-12 * self.fs,
                nyq,
            ));
        }
        const MAX_LEN: usize = 1 << 24;
        if !(2..=MAX_LEN).contains(&self.window_len) {
            return Err(CoreError::range(
                "window_length",
                self.window_len as f64,
                "2 <= window_length <= 2^24",
                2.0,
                MAX_LEN as f64,
            ));
        }
        if !(1..=self.window_len).contains(&self.hop) {
            return Err(CoreError::range(
                "hop",
                self.hop as f64,
                "1 <= hop <= window_length",
                1.0,
                self.window_len as f64,
            ));
        }
        if self.algorithm == Algorithm::TableIqQ15 && self.window_len > MAX_Q15_LEN {
            return Err(CoreError::range(
                "window_length",
                self.window_len as f64,
                "2 <= window_length <= 2^23 for the 'iq_q15' demodulator",
                2.0,
                MAX_Q15_LEN as f64,
            ));
        }
        const MAX_CH: usize = 1 << 16;
        if !(1..=MAX_CH).contains(&self.channels) {
            return Err(CoreError::range(
                "channels",
                self.channels as f64,
                "1 <= channels <= 65536",
                1.0,
                MAX_CH as f64,
            ));
        }
        // Concurrent windows × channels accumulators must stay a sane allocation.
        let slots = self.window_len.div_ceil(self.hop);
        if slots.saturating_mul(self.channels) > (1 << 26) {
            return Err(CoreError::range(
                "hop",
                self.hop as f64,
                "ceil(window_length / hop) * channels <= 2^26",
                1.0,
                self.window_len as f64,
            ));
        }
        self.window.validate()
    }
}

/// Streaming single-bin DFT demodulator for `C` channels in lockstep.
///
/// Window `k` covers the absolute samples `[k·H, k·H + N)` of the stream (sample 0 is the
/// first sample ever fed) and is emitted as soon as its last sample arrives. Its phasor is
///
/// ```text
/// X_k = (2 / Σ w) · Σ_{n=0}^{N-1} w[n] · x[kH + n] · exp(-j·2π·(f/fs)·(kH + n))
/// ```
///
/// minus the window's constant part: a constant `d` in the samples (the ADC's level
/// shift) adds `d·W` to the bin, `W = Σ w[n]·e^{-jωn}` being the window's own transform
/// at the bin (zero only for windows with a null at the DC spacing; Kaiser windows have
/// none: Kaiser(8) read Ca −0.94 % low on the seed board's codes). From the bin `P` and
/// the weighted sum `S = Σ w[n]·x[n]` the detector estimates the constant jointly with
/// the tone, `d = (S − (2/Σw)·Re(P·W̄)) / (Σw − (2/Σw)·|W|²)`, and reports `P − d·W`: any
/// constant cancels and a pure tone is untouched, for every window (left out below about
/// half a cycle per window, where the two cannot be told apart). The correction is folded
/// into the I/Q table (no cost per sample); Goertzel keeps each window's weighted sum
/// beside its recursion.
///
/// so a tone `A·cos(2π f m / fs + φ)` gives `A·e^{jφ}` in every window (exactly for an
/// integer number of cycles per window with a rectangular window; otherwise up to the
/// leakage of the tone's negative-frequency image, which the window suppresses). The
/// reference phase comes from the absolute sample index ([`crate::phase`]), so it does not
/// drift over arbitrarily long streams, and state is carried between calls: feeding a
/// stream in chunks of any sizes gives the same outputs as feeding it at once.
#[derive(Debug, Clone)]
pub struct PhaseDetector {
    cfg: DetectorConfig,
    /// Normalised frequency f/fs, cycles per sample.
    r: f64,
    /// The same in units of 2^-64 cycles ([`crate::phase::phase_step`]), for the phase
    /// reference of the reduced-precision kernels.
    step: u64,
    /// `2 / Σ w`.
    scale: f64,
    /// Goertzel: 2cos(ω).
    coef: f64,
    /// Goertzel finish: `e^{-jω(N-1)}` and `e^{-jω}`.
    fin_a: Complex64,
    fin_b: Complex64,
    /// Table I/Q: `w[n]cos(ωn)`, `-w[n]sin(ωn)`, each entry repeated `expand` times
    /// (the channel count when it is small, see [`kernels::iq_interleaved`]).
    tre: Vec<f64>,
    tim: Vec<f64>,
    expand: usize,
    /// [`Algorithm::TableIqF32`]: the same table in `f32`, expanded the same way.
    tre32: Vec<f32>,
    tim32: Vec<f32>,
    /// [`Algorithm::TableIqQ15`]: the table as Q15 integers, `(re, im)` interleaved and
    /// not expanded; `q` is its scale (`tq ≈ q · t`), `q_scale = scale / q` the phasor's
    /// normalisation of its sums.
    tq: Vec<i16>,
    q: f64,
    q_scale: f64,
    /// Goertzel window weights (empty for rectangular).
    weights: Vec<f64>,
    /// The DC correction: `u = W/Σw` (`W` the window's transform at the bin) and
    /// `1/(1 − 2|u|²)` (0: no correction); folded into the I/Q table, applied at the
    /// Goertzel finish.
    dc_u: Complex64,
    dc_g: f64,
    /// Accumulators per slot: I/Q, `channels` × `[re, im]`; Goertzel, `channels` ×
    /// `[s1, s2]` then `channels` × `[Σ w·x, 0]` (the window's weighted sum).
    state: Vec<[f64; 2]>,
    slots: usize,
    /// Samples consumed so far (absolute index of the next sample).
    total: u64,
    /// Index of the next window to be emitted.
    next: u64,
    /// The accumulators and the stream position at the start of the current call
    /// ([`PhaseDetector::save`]), put back when the call is rejected.
    backup: Vec<[f64; 2]>,
    saved: (u64, u64),
}

/// Largest sample magnitude the detectors take, `|x| <= 1e300`: a window of up to 2^24
/// samples with weights of at most 1 then sums to at most 1.7e307, inside float64.
/// Larger finite samples are refused naming the element ([`CoreError::SampleTooLarge`]).
pub const MAX_SAMPLE: f64 = 1e300;

/// The error for sample `i` of `x`, which [`Frames::first_beyond`] found: NaN or
/// infinite, or finite and beyond [`MAX_SAMPLE`].
pub(crate) fn bad_sample<S: Sample>(x: &Frames<'_, S>, i: usize) -> CoreError {
    match x.get(i) {
        Some(v) if v.is_finite() => CoreError::SampleTooLarge {
            name: "x",
            index: i,
            value: v,
            limit: MAX_SAMPLE,
        },
        _ => CoreError::NotFinite {
            name: "x",
            index: i,
        },
    }
}

impl PhaseDetector {
    /// A detector with a named window.
    pub fn new(cfg: DetectorConfig) -> Result<Self> {
        cfg.validate()?;
        let rect = cfg.window == WindowKind::Rectangular;
        let w: Vec<f64> = if rect && cfg.algorithm == Algorithm::Goertzel {
            Vec::new() // needs no weights at all
        } else {
            (0..cfg.window_len)
                .map(|i| cfg.window.weight(i, cfg.window_len))
                .collect()
        };
        Self::build(cfg, w, rect)
    }

    /// A detector with caller-given window weights (`weights.len() == window_len`, finite,
    /// non-negative, positive sum). `cfg.window` is ignored.
    pub fn with_weights(cfg: DetectorConfig, weights: &[f64]) -> Result<Self> {
        let mut c = cfg;
        c.window = WindowKind::Rectangular;
        c.validate()?;
        if weights.len() != cfg.window_len {
            return Err(CoreError::Shape {
                name: "window",
                what: "weights",
                expected: cfg.window_len,
                got: weights.len(),
            });
        }
        if let Some(i) = weights.iter().position(|w| !w.is_finite()) {
            return Err(CoreError::NotFinite {
                name: "window",
                index: i,
            });
        }
        if let Some(&w) = weights.iter().find(|w| **w < 0.0) {
            return Err(CoreError::range(
                "window",
                w,
                "weights >= 0",
                0.0,
                f64::INFINITY,
            ));
        }
        let rect = weights.iter().all(|&w| w == 1.0);
        Self::build(cfg, weights.to_vec(), rect)
    }

    fn build(cfg: DetectorConfig, w: Vec<f64>, rect: bool) -> Result<Self> {
        let sum: f64 = if w.is_empty() {
            cfg.window_len as f64
        } else {
            w.iter().sum()
        };
        // The phasors are scaled by 2/Σw: a sum so small that this overflows (e.g. one
        // subnormal weight) would turn every phasor into inf·0 = NaN.
        if !(sum > 0.0 && sum.is_finite() && (2.0 / sum).is_finite()) {
            return Err(CoreError::range(
                "window",
                sum,
                "2 / f64::MAX < sum of weights < inf",
                2.0 / f64::MAX,
                f64::INFINITY,
            ));
        }
        let n = cfg.window_len;
        let r = cfg.f / cfg.fs;
        let (c1, s1) = unit_phasor(r, 1);
        let (cn, sn) = unit_phasor(r, (n - 1) as u64);
        let expand = if cfg.channels <= MAX_EXPAND {
            cfg.channels
        } else {
            1
        };
        // The window's own transform at the bin, W = Σ w[n]·e^{-jωn}: a constant d in the
        // samples (the ADC's level shift) adds d·W to the bin P = Σ w[n]·x[n]·e^{-jωn}.
        // With the weighted sum S = Σ w[n]·x[n] the window holds d and the tone's phasor a
        // as P = d·W + a·Σw/2 and S = d·Σw + Re(a·conj(W)) (the tone's image aside, as
        // in P itself), which give d = (S − k·Re(P·conj(W))) / (Σw − k·|W|²), k = 2/Σw,
        // and the bin without the constant, P − d·W: any constant cancels and a pure tone
        // is untouched, whatever the window. Below about half a cycle per window (the
        // denominator under Σw/4) the tone and a constant cannot be told apart and the
        // bin is left as it is.
        let mut wsum = Complex64::new(0.0, 0.0);
        for i in 0..n {
            let wi = if w.is_empty() { 1.0 } else { w[i] };
            let (c, s) = unit_phasor(r, i as u64);
            wsum += Complex64::new(wi * c, -wi * s);
        }
        // in terms of u = W/Σw (|u| <= 1, nothing overflows): d·W = u·(S − 2·Re(P·ū))·g,
        // g = 1/(1 − 2|u|²)
        let u = wsum / sum;
        let den = 1.0 - 2.0 * u.norm_sqr();
        let dc_g = if den >= 0.25 { 1.0 / den } else { 0.0 };
        let (tre, tim, weights) = match cfg.algorithm {
            Algorithm::TableIq | Algorithm::TableIqF32 | Algorithm::TableIqQ15 => {
                // folded into the table (no cost per sample):
                // t'[n] = t[n] − u·(w[n] − 2·Re(t[n]·ū))·g, t[n] = w[n]·e^{-jωn}
                let mut tre = Vec::with_capacity(n * expand);
                let mut tim = Vec::with_capacity(n * expand);
                for (i, wi) in w.iter().enumerate() {
                    let (c, s) = unit_phasor(r, i as u64);
                    let t = Complex64::new(wi * c, -wi * s);
                    let t = t - u * ((wi - 2.0 * (t * u.conj()).re) * dc_g);
                    for _ in 0..expand {
                        tre.push(t.re);
                        tim.push(t.im);
                    }
                }
                (tre, tim, Vec::new())
            }
            Algorithm::Goertzel => (Vec::new(), Vec::new(), if rect { Vec::new() } else { w }),
        };
        // the reduced-precision tables, from the f64 one (which they then replace)
        let (mut tre, mut tim) = (tre, tim);
        let (mut tre32, mut tim32, mut tq, mut q) = (Vec::new(), Vec::new(), Vec::new(), 1.0);
        match cfg.algorithm {
            Algorithm::TableIqF32 => {
                tre32 = tre.iter().map(|&v| v as f32).collect();
                tim32 = tim.iter().map(|&v| v as f32).collect();
                (tre, tim) = (Vec::new(), Vec::new());
            }
            Algorithm::TableIqQ15 => {
                let peak = tre
                    .iter()
                    .chain(tim.iter())
                    .fold(0.0f64, |m, v| m.max(libm::fabs(*v)));
                // an all-zero table (no tone left after the DC correction) stays zero
                q = if peak > 0.0 { 32767.0 / peak } else { 1.0 };
                tq = Vec::with_capacity(2 * n);
                for j in 0..n {
                    let k = j * expand;
                    tq.push(libm::round(tre[k] * q) as i16);
                    tq.push(libm::round(tim[k] * q) as i16);
                }
                (tre, tim) = (Vec::new(), Vec::new());
            }
            _ => {}
        }
        let slots = n.div_ceil(cfg.hop);
        // Goertzel keeps each window's weighted sum beside its recursion: `per` entries
        // per channel and slot ([s1, s2] then [Σ w·x, 0])
        let per = if cfg.algorithm.is_table() { 1 } else { 2 };
        Ok(PhaseDetector {
            cfg,
            r,
            step: crate::phase::phase_step(r),
            scale: 2.0 / sum,
            q_scale: 2.0 / sum / q,
            coef: 2.0 * c1,
            fin_a: Complex64::new(cn, -sn),
            fin_b: Complex64::new(c1, -s1),
            tre,
            tim,
            expand,
            tre32,
            tim32,
            tq,
            q,
            weights,
            dc_u: u,
            dc_g,
            state: vec![[0.0; 2]; slots * cfg.channels * per],
            slots,
            total: 0,
            next: 0,
            backup: vec![[0.0; 2]; slots * cfg.channels * per],
            saved: (0, 0),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DetectorConfig {
        &self.cfg
    }

    /// Samples (frames) consumed so far.
    pub fn samples_seen(&self) -> u64 {
        self.total
    }

    /// Windows emitted so far.
    pub fn windows_emitted(&self) -> u64 {
        self.next
    }

    /// First absolute sample index covered by window `k` (`k·H`); `None` past 2^64.
    pub fn window_start(&self, k: u64) -> Option<u64> {
        k.checked_mul(self.cfg.hop as u64)
    }

    /// Number of windows that feeding `n` more frames will emit (the stream's sample count
    /// saturates at 2^64 − 1).
    pub fn outputs_for(&self, n: usize) -> usize {
        let t1 = self.total.saturating_add(n as u64);
        let nw = self.cfg.window_len as u64;
        if t1 < nw {
            return 0;
        }
        let last = (t1 - nw) / self.cfg.hop as u64; // last window index that completes
        (last + 1).saturating_sub(self.next) as usize
    }

    /// Forget all history: the next sample fed is sample 0 again.
    pub fn reset(&mut self) {
        self.total = 0;
        self.next = 0;
        self.state.iter_mut().for_each(|s| *s = [0.0; 2]);
    }

    /// Feed a block of frames; write the phasors of the windows it completes to `out`,
    /// row-major `(m, C)`, and return `m`.
    ///
    /// `out` must hold at least `outputs_for(x.len()) * C` values. Float input is checked
    /// for NaN, infinities and magnitudes beyond [`MAX_SAMPLE`] *before* any state
    /// changes, and every phasor and accumulator is checked after: a rejected block leaves
    /// the detector exactly as it was, even when the samples change while the call runs
    /// (another thread writing into the buffer): the state is put back and the call fails,
    /// naming the element found bad on a second look, or with [`CoreError::Overflow`]
    /// when none is (the sums overflowed, or the bad value was changed back meanwhile).
    /// What is *not* guaranteed under concurrent writes is which values a successful call
    /// read: each sample may be read more than once (overlapping windows), so copy the
    /// block first for a consistent view.
    pub fn process<S: Sample>(
        &mut self,
        x: &Frames<'_, S>,
        out: &mut [Complex64],
    ) -> Result<usize> {
        self.check_block(x, out.len())?;
        if let Some(i) = x.first_beyond(MAX_SAMPLE) {
            return Err(bad_sample(x, i));
        }
        self.save();
        match self.feed(x, out) {
            Ok(m) if self.accumulators_finite() => Ok(m),
            r => {
                self.rollback();
                Err(match x.first_beyond(MAX_SAMPLE) {
                    Some(i) => bad_sample(x, i),
                    None => r.err().unwrap_or(CoreError::Overflow {
                        name: "x",
                        index: 0,
                    }),
                })
            }
        }
    }

    /// The checks of [`PhaseDetector::process`] that need no pass over the samples.
    fn check_block<S: Sample>(&self, x: &Frames<'_, S>, out_len: usize) -> Result<()> {
        let ch = self.cfg.channels;
        if self.cfg.algorithm == Algorithm::TableIqQ15 && S::as_i16_slice(&[]).is_none() {
            return Err(CoreError::SampleType {
                name: "x",
                expected: "int16 ADC codes (the 'iq_q15' demodulator is integer-only)",
            });
        }
        if x.channels() != ch {
            return Err(CoreError::Shape {
                name: "x",
                what: "channels",
                expected: ch,
                got: x.channels(),
            });
        }
        let m = self.outputs_for(x.len());
        if out_len < m * ch {
            return Err(CoreError::Shape {
                name: "out",
                what: "elements",
                expected: m * ch,
                got: out_len,
            });
        }
        if self.total.checked_add(x.len() as u64).is_none() {
            return Err(CoreError::range(
                "x",
                x.len() as f64,
                "samples_seen + len(x) < 2^64",
                0.0,
                (u64::MAX - self.total) as f64,
            ));
        }
        Ok(())
    }

    /// Remember the accumulators and the stream position ([`PhaseDetector::rollback`]).
    #[inline]
    pub(crate) fn save(&mut self) {
        self.backup.copy_from_slice(&self.state);
        self.saved = (self.total, self.next);
    }

    /// Put back what [`PhaseDetector::save`] remembered.
    #[inline]
    pub(crate) fn rollback(&mut self) {
        self.state.copy_from_slice(&self.backup);
        (self.total, self.next) = self.saved;
    }

    /// Whether every window accumulator is finite.
    #[inline]
    pub(crate) fn accumulators_finite(&self) -> bool {
        self.state
            .iter()
            .all(|s| s[0].is_finite() && s[1].is_finite())
    }

    /// The work of [`PhaseDetector::process`] without the pass over the samples and
    /// without the snapshot (the pipeline does both once per block); fails on the first
    /// non-finite phasor, leaving the state partly advanced for the caller to roll back.
    pub(crate) fn feed<S: Sample>(
        &mut self,
        x: &Frames<'_, S>,
        out: &mut [Complex64],
    ) -> Result<usize> {
        self.check_block(x, out.len())?;
        let ch = self.cfg.channels;
        let m = self.outputs_for(x.len());
        let t0 = self.total;
        let t1 = t0 + x.len() as u64;
        let n_win = self.cfg.window_len as u64;
        let hop = self.cfg.hop as u64;
        let flat = x.as_interleaved();
        let mut emitted = 0usize;
        let mut k = self.next;
        while k * hop < t1 {
            let start = k * hop;
            let a = start.max(t0);
            let b = (start + n_win).min(t1);
            let slot = (k % self.slots as u64) as usize;
            let per = self.state.len() / (self.slots * ch);
            let acc = &mut self.state[slot * ch * per..(slot + 1) * ch * per];
            if a == start {
                acc.iter_mut().for_each(|s| *s = [0.0; 2]);
            }
            let (i0, i1) = ((a - t0) as usize, (b - t0) as usize); // frames in this block
            let j0 = (a - start) as usize; // offset in the window
            accumulate(
                self.cfg.algorithm,
                self.coef,
                Table {
                    re: &self.tre,
                    im: &self.tim,
                    re32: &self.tre32,
                    im32: &self.tim32,
                    q15: &self.tq,
                    expand: self.expand,
                },
                &self.weights,
                x,
                flat,
                i0,
                i1,
                j0,
                acc,
            );
            if start + n_win <= t1 {
                let rot = match self.cfg.algorithm {
                    Algorithm::TableIqF32 | Algorithm::TableIqQ15 => {
                        rotation_fixed(self.step, self.q_scale, start)
                    }
                    _ => rotation(self.r, self.scale, start),
                };
                let dst = &mut out[emitted * ch..(emitted + 1) * ch];
                let (rec, dc) = acc.split_at(ch);
                for (c, (o, s)) in dst.iter_mut().zip(rec.iter()).enumerate() {
                    let partial = match self.cfg.algorithm {
                        Algorithm::TableIq | Algorithm::TableIqF32 | Algorithm::TableIqQ15 => {
                            Complex64::new(s[0], s[1])
                        }
                        Algorithm::Goertzel => {
                            let p = self.fin_a * (Complex64::new(s[0], 0.0) - self.fin_b * s[1]);
                            let u = self.dc_u;
                            p - u * ((dc[c][0] - 2.0 * (p * u.conj()).re) * self.dc_g)
                        }
                    };
                    *o = rot * partial;
                    if !(o.re.is_finite() && o.im.is_finite()) {
                        // the samples were checked: the input changed during the call,
                        // or the window's sums overflowed (custom weights, Goertzel)
                        return Err(CoreError::Overflow {
                            name: "x",
                            index: i0 * ch,
                        });
                    }
                }
                emitted += 1;
                self.next = k + 1;
            }
            k += 1;
        }
        self.total = t1;
        debug_assert_eq!(emitted, m);
        Ok(emitted)
    }
}

/// Checkpoints ([`crate::state`]).
impl PhaseDetector {
    /// Fingerprint of the configuration and of every table derived from it (window
    /// weights included, so two custom windows never alias).
    pub fn fingerprint(&self) -> u64 {
        let c = &self.cfg;
        let (wk, beta) = match c.window {
            WindowKind::Kaiser(b) => (6u64, b),
            WindowKind::Rectangular => (0, 0.0),
            WindowKind::Hann => (1, 0.0),
            WindowKind::Hamming => (2, 0.0),
            WindowKind::Blackman => (3, 0.0),
            WindowKind::BlackmanHarris => (4, 0.0),
            WindowKind::FlatTop => (5, 0.0),
        };
        let h = Fingerprint::new()
            .tag("PhaseDetector")
            .f64(c.f)
            .f64(c.fs)
            .u64(c.window_len as u64)
            .u64(c.hop as u64)
            .u64(c.channels as u64)
            .u64(match c.algorithm {
                Algorithm::TableIq => 0,
                Algorithm::Goertzel => 1,
                Algorithm::TableIqF32 => 2,
                Algorithm::TableIqQ15 => 3,
            })
            .u64(wk)
            .f64(beta)
            .f64(self.scale)
            .tag("tables")
            .f64s(&self.tre)
            .f64s(&self.tim)
            .f64s(&self.weights)
            .tag("reduced")
            .f64(self.q)
            .u64(self.tre32.len() as u64)
            .u64(self.tq.len() as u64);
        let h = self
            .tre32
            .iter()
            .chain(self.tim32.iter())
            .fold(h, |h, &v| h.u64(v.to_bits() as u64));
        self.tq
            .iter()
            .fold(h, |h, &v| h.u64(v as u16 as u64))
            .finish()
    }

    /// A snapshot of the stream position and of every window accumulator.
    pub fn state(&self) -> DetectorState {
        DetectorState {
            fingerprint: self.fingerprint(),
            samples_seen: self.total,
            windows_emitted: self.next,
            accumulators: self.state.clone(),
        }
    }

    /// Check that `s` can be restored into this detector (see [`PhaseDetector::restore`]).
    pub fn check_state(&self, s: &DetectorState) -> Result<()> {
        if s.fingerprint != self.fingerprint() {
            return Err(invalid(
                "it was taken from a PhaseDetector with another configuration (f, fs, window, hop, channels or algorithm)",
            ));
        }
        if s.accumulators.len() != self.state.len() {
            return Err(invalid("wrong number of accumulators"));
        }
        if s.accumulators.iter().flatten().any(|v| !v.is_finite()) {
            return Err(invalid("an accumulator is NaN or infinite"));
        }
        // far below any reachable stream (2^63 samples: 292 000 years at 1 MHz), so that
        // the window arithmetic cannot overflow
        if s.samples_seen > u64::MAX / 2 {
            return Err(invalid("samples_seen is beyond 2^63"));
        }
        // window `next` is still open and window `next - 1` is complete
        let (n, h) = (self.cfg.window_len as u64, self.cfg.hop as u64);
        let end = |k: u64| k.checked_mul(h).and_then(|a| a.checked_add(n));
        let open = end(s.windows_emitted).is_some_and(|e| e > s.samples_seen);
        let closed = s.windows_emitted == 0
            || end(s.windows_emitted - 1).is_some_and(|e| e <= s.samples_seen);
        if !(open && closed) {
            return Err(invalid("windows_emitted is inconsistent with samples_seen"));
        }
        Ok(())
    }

    /// Resume from a snapshot taken by [`PhaseDetector::state`] of a detector with the same
    /// configuration: the next sample fed continues that stream, and the outputs are
    /// bit-identical to those of the uninterrupted detector. On error nothing changes.
    pub fn restore(&mut self, s: &DetectorState) -> Result<()> {
        self.check_state(s)?;
        self.total = s.samples_seen;
        self.next = s.windows_emitted;
        self.state.copy_from_slice(&s.accumulators);
        Ok(())
    }
}

/// `scale · e^{-jω·start}`: normalisation and absolute phase reference of a window.
#[inline]
fn rotation(r: f64, scale: f64, start: u64) -> Complex64 {
    let theta = core::f64::consts::TAU * frac_cycles(r, start);
    Complex64::new(scale * libm::cos(theta), -scale * libm::sin(theta))
}

/// [`rotation`] for the reduced-precision kernels: the phase `frac(r · start)` as the
/// integer `step · start` modulo 2^64 ([`crate::phase::phase_step`]; exact for tones above
/// fs/4096) and its cosine and sine in `f32` ([`crate::phase::turn_cos_sin_f32`], within
/// 3e-7): integer and single-precision work, where the `f64` phase and its sine and
/// cosine are soft-float routines on a Cortex-M4F. Both channels are rotated alike, so
/// the solve, which takes their ratio, keeps the kernel's precision.
#[inline]
fn rotation_fixed(step: u64, scale: f64, start: u64) -> Complex64 {
    let (c, s) = crate::phase::turn_cos_sin_f32(step.wrapping_mul(start));
    Complex64::new(scale * c as f64, -scale * s as f64)
}

/// Channel counts up to this use the expanded-table interleaved I/Q kernel.
const MAX_EXPAND: usize = 4;

/// The I/Q tables of the configured precision (the others are empty).
struct Table<'a> {
    /// `f64` table, real and imaginary parts, each entry repeated `expand` times.
    re: &'a [f64],
    im: &'a [f64],
    /// The `f32` table, expanded the same way.
    re32: &'a [f32],
    im32: &'a [f32],
    /// The Q15 table, `(re, im)` interleaved, not expanded.
    q15: &'a [i16],
    /// Channel expansion of the float tables.
    expand: usize,
}

/// Accumulate frames `[i0, i1)` of `x` into the window accumulators `acc` (one per
/// channel), the first of them being sample `j0` of the window.
#[allow(clippy::too_many_arguments)]
#[inline]
fn accumulate<S: Sample>(
    alg: Algorithm,
    coef: f64,
    table: Table<'_>,
    weights: &[f64],
    x: &Frames<'_, S>,
    flat: Option<&[S]>,
    i0: usize,
    i1: usize,
    j0: usize,
    acc: &mut [[f64; 2]],
) {
    let len = i1 - i0;
    let c = x.channels();
    let wsl = if weights.is_empty() {
        weights
    } else {
        &weights[j0..j0 + len]
    };
    let (tre, tim, e) = (table.re, table.im, table.expand);
    // Goertzel: the recursions, then the weighted sums (empty for I/Q)
    let (acc, dc) = acc.split_at_mut(c);
    match (flat, alg) {
        (Some(flat), Algorithm::TableIq) if e == c => {
            let xs = &flat[i0 * c..i1 * c];
            let (tr, ti) = (&tre[j0 * c..(j0 + len) * c], &tim[j0 * c..(j0 + len) * c]);
            match c {
                1 => dispatch::iq::<S, 1, 16>(tr, ti, xs, acc),
                2 => dispatch::iq::<S, 2, 16>(tr, ti, xs, acc),
                3 => dispatch::iq::<S, 3, 12>(tr, ti, xs, acc),
                _ => dispatch::iq::<S, 4, 16>(tr, ti, xs, acc),
            }
        }
        (Some(flat), Algorithm::TableIqF32) if e == c => {
            let xs = &flat[i0 * c..i1 * c];
            let r = j0 * c..(j0 + len) * c;
            let (tr, ti) = (&table.re32[r.clone()], &table.im32[r]);
            match c {
                1 => kernels::iq_interleaved::<f32, S, 1, 2>(tr, ti, xs, acc),
                2 => kernels::iq_interleaved::<f32, S, 2, 4>(tr, ti, xs, acc),
                3 => kernels::iq_interleaved::<f32, S, 3, 6>(tr, ti, xs, acc),
                _ => kernels::iq_interleaved::<f32, S, 4, 8>(tr, ti, xs, acc),
            }
        }
        (Some(flat), Algorithm::TableIqQ15) if c <= MAX_EXPAND => {
            // S is i16 (check_block)
            let xs = S::as_i16_slice(&flat[i0 * c..i1 * c]).unwrap_or(&[]);
            let tq = &table.q15[2 * j0..2 * (j0 + len)];
            match c {
                1 => kernels::iq_q15_interleaved::<1>(tq, xs, acc),
                2 => kernels::iq_q15_two(tq, xs, acc),
                3 => kernels::iq_q15_interleaved::<3>(tq, xs, acc),
                _ => kernels::iq_q15_interleaved::<4>(tq, xs, acc),
            }
        }
        (Some(flat), Algorithm::Goertzel) if c <= MAX_EXPAND => {
            let xs = &flat[i0 * c..i1 * c];
            match c {
                1 => kernels::goertzel_interleaved::<S, 1>(coef, wsl, xs, acc, dc),
                2 => kernels::goertzel_interleaved::<S, 2>(coef, wsl, xs, acc, dc),
                3 => kernels::goertzel_interleaved::<S, 3>(coef, wsl, xs, acc, dc),
                _ => kernels::goertzel_interleaved::<S, 4>(coef, wsl, xs, acc, dc),
            }
        }
        _ => {
            for (ci, a) in acc.iter_mut().enumerate() {
                let full = x.channel(ci);
                let off = (i0 * full.stride).min(full.data.len());
                let ch = super::frames::Channel {
                    data: &full.data[off..],
                    stride: full.stride,
                };
                match alg {
                    Algorithm::TableIq => {
                        let (tr, ti) = (&tre[j0 * e..], &tim[j0 * e..]);
                        match kernels::strided_lanes(c) {
                            16 => kernels::iq_strided::<f64, S, 16>(tr, ti, e, ch, len, a),
                            8 => kernels::iq_strided::<f64, S, 8>(tr, ti, e, ch, len, a),
                            _ => kernels::iq_strided::<f64, S, 4>(tr, ti, e, ch, len, a),
                        }
                    }
                    Algorithm::TableIqF32 => {
                        let (tr, ti) = (&table.re32[j0 * e..], &table.im32[j0 * e..]);
                        // two lanes per channel, as the interleaved f32 kernel
                        kernels::iq_strided::<f32, S, 2>(tr, ti, e, ch, len, a)
                    }
                    Algorithm::TableIqQ15 => {
                        let data = S::as_i16_slice(ch.data).unwrap_or(&[]);
                        let tq = &table.q15[2 * j0..];
                        kernels::iq_q15_strided(tq, data, ch.stride, len, a)
                    }
                    Algorithm::Goertzel => {
                        kernels::goertzel_strided(coef, wsl, ch, len, a, &mut dc[ci])
                    }
                }
            }
        }
    }
}

/// Runtime selection of the AVX2-compiled copy of the I/Q kernel (same arithmetic, wider
/// registers). Without `std` (no CPU-feature detection) the portable copy is used.
mod dispatch {
    use super::super::frames::Sample;
    use super::kernels;

    #[inline]
    pub(super) fn iq<S: Sample, const C: usize, const L: usize>(
        tre: &[f64],
        tim: &[f64],
        x: &[S],
        acc: &mut [[f64; 2]],
    ) {
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        {
            if L == 16
                && core::any::TypeId::of::<S>() == core::any::TypeId::of::<i16>()
                && std::arch::is_x86_feature_detected!("avx512bw")
            {
                // SAFETY: S is i16 (same size and layout), checked just above, and the CPU
                // supports AVX-512F/BW.
                let xi = unsafe { core::slice::from_raw_parts(x.as_ptr() as *const i16, x.len()) };
                match C {
                    1 => unsafe { kernels::iq_i16_avx512::<1>(tre, tim, xi, acc) },
                    2 => unsafe { kernels::iq_i16_avx512::<2>(tre, tim, xi, acc) },
                    4 => unsafe { kernels::iq_i16_avx512::<4>(tre, tim, xi, acc) },
                    _ => kernels::iq_interleaved::<f64, S, C, L>(tre, tim, x, acc),
                }
                return;
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU supports AVX-512F, checked just above.
                unsafe { iq_avx512::<S, C, L>(tre, tim, x, acc) };
                return;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2, checked just above.
                unsafe { iq_avx2::<S, C, L>(tre, tim, x, acc) };
                return;
            }
        }
        kernels::iq_interleaved::<f64, S, C, L>(tre, tim, x, acc)
    }

    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx2")]
    unsafe fn iq_avx512<S: Sample, const C: usize, const L: usize>(
        tre: &[f64],
        tim: &[f64],
        x: &[S],
        acc: &mut [[f64; 2]],
    ) {
        kernels::iq_interleaved::<f64, S, C, L>(tre, tim, x, acc)
    }

    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    #[target_feature(enable = "avx2")]
    unsafe fn iq_avx2<S: Sample, const C: usize, const L: usize>(
        tre: &[f64],
        tim: &[f64],
        x: &[S],
        acc: &mut [[f64; 2]],
    ) {
        kernels::iq_interleaved::<f64, S, C, L>(tre, tim, x, acc)
    }
}

/// Parse a demodulator by name (ASCII case ignored): `"iq"` (aliases `"table"`,
/// `"table_iq"`), `"goertzel"`, `"iq_f32"` or `"iq_q15"`.
impl core::str::FromStr for Algorithm {
    type Err = crate::error::UnknownOption;

    fn from_str(s: &str) -> core::result::Result<Self, Self::Err> {
        use crate::error::option_eq as is;
        if is(s, "iq") || is(s, "table") || is(s, "table_iq") {
            Ok(Algorithm::TableIq)
        } else if is(s, "goertzel") {
            Ok(Algorithm::Goertzel)
        } else if is(s, "iq_f32") {
            Ok(Algorithm::TableIqF32)
        } else if is(s, "iq_q15") {
            Ok(Algorithm::TableIqQ15)
        } else {
            Err(crate::error::UnknownOption {
                name: "algorithm",
                allowed: "'iq', 'goertzel', 'iq_f32' or 'iq_q15'",
            })
        }
    }
}

impl Algorithm {
    /// The canonical name [`str::parse`] reads back.
    pub fn name(self) -> &'static str {
        match self {
            Algorithm::TableIq => "iq",
            Algorithm::Goertzel => "goertzel",
            Algorithm::TableIqF32 => "iq_f32",
            Algorithm::TableIqQ15 => "iq_q15",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demod::frames::Channel;

    fn cfg(alg: Algorithm, n: usize, h: usize, c: usize, w: WindowKind) -> DetectorConfig {
        DetectorConfig {
            f: 1_000.0,
            fs: 40_000.0,
            window_len: n,
            hop: h,
            channels: c,
            algorithm: alg,
            window: w,
        }
    }

    /// `C` channels of tones `a_c cos(2π f m / fs + φ_c)`, interleaved.
    fn tones(len: usize, c: usize, r: f64) -> Vec<f64> {
        let mut x = Vec::with_capacity(len * c);
        for m in 0..len {
            for ch in 0..c {
                let th = core::f64::consts::TAU * frac_cycles(r, m as u64) + 0.3 * ch as f64 - 1.0;
                x.push((1.0 + ch as f64) * libm::cos(th) + 0.01 * (m % 7) as f64);
            }
        }
        x
    }

    fn run<S: Sample>(det: &mut PhaseDetector, x: &Frames<'_, S>) -> Vec<Complex64> {
        let mut out = vec![Complex64::new(0.0, 0.0); det.outputs_for(x.len()) * x.channels()];
        let m = det.process(x, &mut out).unwrap();
        assert_eq!(out.len(), m * x.channels());
        out
    }

    #[test]
    fn integer_cycle_tone_is_exact_for_every_window_and_algorithm() {
        for alg in [Algorithm::TableIq, Algorithm::Goertzel] {
            for w in [
                WindowKind::Rectangular,
                WindowKind::Hann,
                WindowKind::BlackmanHarris,
            ] {
                let (n, h) = (400, 150); // 10 cycles per window; hop not a whole number of cycles
                let mut x = Vec::new();
                for m in 0..4000u64 {
                    let th = core::f64::consts::TAU * frac_cycles(0.025, m) + 0.7;
                    x.extend_from_slice(&[3.0 * libm::cos(th), 0.5 * libm::cos(th - 2.0)]);
                }
                let mut d = PhaseDetector::new(cfg(alg, n, h, 2, w)).unwrap();
                let out = run(&mut d, &Frames::interleaved(&x, 2).unwrap());
                assert_eq!(out.len() / 2, (4000 - n) / h + 1);
                for z in out.chunks(2) {
                    assert!(
                        (z[0] - Complex64::from_polar(3.0, 0.7)).norm() < 1e-11,
                        "{alg:?} {w:?} {}",
                        z[0]
                    );
                    assert!(
                        (z[1] - Complex64::from_polar(0.5, -1.3)).norm() < 1e-11,
                        "{alg:?} {w:?} {}",
                        z[1]
                    );
                }
            }
        }
    }

    /// Two-channel frames fed in pieces of 0, 1, 0, 2, 17, 1, 400, 3, 999, ... frames.
    fn run_in_pieces<S: Sample>(det: &mut PhaseDetector, x: &[S]) -> Vec<Complex64> {
        let n = x.len() / 2;
        let mut got = Vec::new();
        let sizes = [0usize, 1, 0, 2, 17, 1, 400, 3, 999];
        let (mut i, mut k) = (0, 0);
        while i < n {
            let s = sizes[k % sizes.len()].min(n - i);
            got.extend(run(
                det,
                &Frames::interleaved(&x[2 * i..2 * (i + s)], 2).unwrap(),
            ));
            i += s;
            k += 1;
        }
        got
    }

    #[test]
    fn chunked_equals_whole_for_any_chunk_sizes() {
        let r = 1_234.5 / 40_000.0;
        let x = tones(3000, 2, r);
        for alg in [Algorithm::TableIq, Algorithm::Goertzel] {
            for (n, h) in [(2, 1), (333, 333), (333, 100), (500, 7)] {
                let c = DetectorConfig {
                    f: 1_234.5,
                    ..cfg(alg, n, h, 2, WindowKind::Hann)
                };
                let whole = run(
                    &mut PhaseDetector::new(c).unwrap(),
                    &Frames::interleaved(&x, 2).unwrap(),
                );
                let got = run_in_pieces(&mut PhaseDetector::new(c).unwrap(), &x);
                assert_eq!(got.len(), whole.len());
                for (a, b) in got.iter().zip(&whole) {
                    assert!(
                        (a - b).norm() <= 1e-12 * 2.0,
                        "{alg:?} n={n} h={h}: {a} vs {b}"
                    );
                }
            }
        }
    }

    #[test]
    fn goertzel_equals_table_iq() {
        let x = tones(2000, 3, 0.0173);
        for w in [WindowKind::Rectangular, WindowKind::Kaiser(8.0)] {
            let c = DetectorConfig {
                f: 0.0173 * 40_000.0,
                ..cfg(Algorithm::TableIq, 256, 64, 3, w)
            };
            let a = run(
                &mut PhaseDetector::new(c).unwrap(),
                &Frames::interleaved(&x, 3).unwrap(),
            );
            let c = DetectorConfig {
                algorithm: Algorithm::Goertzel,
                ..c
            };
            let b = run(
                &mut PhaseDetector::new(c).unwrap(),
                &Frames::interleaved(&x, 3).unwrap(),
            );
            for (p, q) in a.iter().zip(&b) {
                assert!((p - q).norm() < 1e-11, "{p} vs {q}");
            }
        }
    }

    #[test]
    fn strided_and_interleaved_layouts_give_the_same_bits() {
        // 1-4 channels (the interleaved kernels' range): the strided kernel adds its lanes
        // in the interleaved kernel's order, so a Fortran-ordered or strided array gives
        // exactly the phasors of the contiguous one, whatever the window and the chunking
        for channels in 1..=4 {
            let x = tones(997, channels, 0.0313);
            let c = DetectorConfig {
                f: 0.0313 * 40_000.0,
                ..cfg(Algorithm::TableIq, 101, 37, channels, WindowKind::Hann)
            };
            let a = run(
                &mut PhaseDetector::new(c).unwrap(),
                &Frames::interleaved(&x, channels).unwrap(),
            );
            let mut f = vec![0.0; x.len()];
            for m in 0..997 {
                for ch in 0..channels {
                    f[ch * 997 + m] = x[m * channels + ch];
                }
            }
            let b = run(
                &mut PhaseDetector::new(c).unwrap(),
                &Frames::strided(&f, 997, channels, 1, 997).unwrap(),
            );
            assert_eq!(a.len(), b.len());
            for (u, v) in a.iter().zip(&b) {
                assert_eq!(u.re.to_bits(), v.re.to_bits(), "{channels} channels");
                assert_eq!(u.im.to_bits(), v.im.to_bits(), "{channels} channels");
            }
        }
    }

    #[test]
    fn layouts_agree() {
        let x = tones(1000, 5, 0.031);
        let c = DetectorConfig {
            f: 0.031 * 40_000.0,
            ..cfg(Algorithm::TableIq, 100, 50, 5, WindowKind::Hann)
        };
        let a = run(
            &mut PhaseDetector::new(c).unwrap(),
            &Frames::interleaved(&x, 5).unwrap(),
        );
        // Fortran order: channel-major
        let mut f = vec![0.0; 5000];
        for m in 0..1000 {
            for ch in 0..5 {
                f[ch * 1000 + m] = x[m * 5 + ch];
            }
        }
        let b = run(
            &mut PhaseDetector::new(c).unwrap(),
            &Frames::strided(&f, 1000, 5, 1, 1000).unwrap(),
        );
        let chans: Vec<Channel<'_, f64>> = (0..5)
            .map(|ch| Channel {
                data: &f[ch * 1000..],
                stride: 1,
            })
            .collect();
        let p = run(
            &mut PhaseDetector::new(c).unwrap(),
            &Frames::planar(&chans, 1000).unwrap(),
        );
        for ((u, v), w) in a.iter().zip(&b).zip(&p) {
            assert!((u - v).norm() < 1e-13 && (u - w).norm() < 1e-13);
        }
        // the expanded-table path (C <= 4) agrees with the strided path
        let c4 = DetectorConfig { channels: 4, ..c };
        let x4: Vec<f64> = x.chunks(5).flat_map(|r| r[..4].to_vec()).collect();
        let e = run(
            &mut PhaseDetector::new(c4).unwrap(),
            &Frames::interleaved(&x4, 4).unwrap(),
        );
        for (row_e, row_a) in e.chunks(4).zip(a.chunks(5)) {
            for ch in 0..4 {
                assert!((row_e[ch] - row_a[ch]).norm() < 1e-13);
            }
        }
    }

    #[test]
    fn rejected_block_leaves_state_unchanged() {
        let x = tones(900, 2, 0.025);
        let c = cfg(Algorithm::TableIq, 400, 400, 2, WindowKind::Rectangular);
        let mut d = PhaseDetector::new(c).unwrap();
        let first = run(&mut d, &Frames::interleaved(&x[..600], 2).unwrap());
        let mut bad = x[600..1000].to_vec();
        bad[13] = f64::NAN;
        let mut out = vec![Complex64::new(0.0, 0.0); 4];
        let e = d
            .process(&Frames::interleaved(&bad, 2).unwrap(), &mut out)
            .unwrap_err();
        assert_eq!(
            e,
            CoreError::NotFinite {
                name: "x",
                index: 13
            }
        );
        assert_eq!(d.samples_seen(), 300);
        let rest = run(&mut d, &Frames::interleaved(&x[600..], 2).unwrap());
        let whole = run(
            &mut PhaseDetector::new(c).unwrap(),
            &Frames::interleaved(&x, 2).unwrap(),
        );
        assert_eq!(first.len() + rest.len(), whole.len());
        for (a, b) in first.iter().chain(&rest).zip(&whole) {
            assert!((a - b).norm() < 1e-13);
        }
    }

    #[test]
    fn invalid_configuration_names_the_parameter() {
        let ok = cfg(Algorithm::TableIq, 400, 400, 2, WindowKind::Rectangular);
        let bad = |c: DetectorConfig| PhaseDetector::new(c).unwrap_err().parameter();
        assert_eq!(bad(DetectorConfig { f: 20_000.0, ..ok }), "f");
        assert_eq!(bad(DetectorConfig { f: -1.0, ..ok }), "f");
        assert_eq!(bad(DetectorConfig { f: f64::NAN, ..ok }), "f");
        assert_eq!(bad(DetectorConfig { fs: 0.0, ..ok }), "fs");
        assert_eq!(
            bad(DetectorConfig {
                window_len: 1,
                ..ok
            }),
            "window_length"
        );
        assert_eq!(bad(DetectorConfig { hop: 0, ..ok }), "hop");
        assert_eq!(bad(DetectorConfig { hop: 401, ..ok }), "hop");
        assert_eq!(bad(DetectorConfig { channels: 0, ..ok }), "channels");
        assert_eq!(
            bad(DetectorConfig {
                window: WindowKind::Kaiser(-2.0),
                ..ok
            }),
            "beta"
        );
        assert_eq!(
            PhaseDetector::with_weights(ok, &[1.0; 3])
                .unwrap_err()
                .parameter(),
            "window"
        );
        assert_eq!(
            PhaseDetector::with_weights(ok, &[0.0; 400])
                .unwrap_err()
                .parameter(),
            "window"
        );
        let mut d = PhaseDetector::new(ok).unwrap();
        let x = [0.0f64; 9];
        let mut out: [Complex64; 0] = [];
        assert_eq!(
            d.process(&Frames::interleaved(&x, 3).unwrap(), &mut out)
                .unwrap_err()
                .parameter(),
            "x"
        );
        let x = [0.0f64; 800];
        assert_eq!(
            d.process(&Frames::interleaved(&x, 2).unwrap(), &mut out)
                .unwrap_err()
                .parameter(),
            "out"
        );
    }

    /// Fuzz finding (detector target): weights summing to a subnormal made 2/Σw infinite
    /// and every phasor NaN from finite input; such weights are now refused.
    #[test]
    fn weights_whose_normalisation_overflows_are_refused() {
        let c = cfg(Algorithm::Goertzel, 2, 1, 1, WindowKind::Rectangular);
        for w in [[0.0, 5e-324], [1e-310, 0.0]] {
            let e = PhaseDetector::with_weights(c, &w).unwrap_err();
            assert_eq!(e.parameter(), "window");
        }
        let mut d = PhaseDetector::with_weights(c, &[0.0, 1e-300]).unwrap();
        let out = run(
            &mut d,
            &Frames::interleaved(&[1e-300f64, 0.0, 0.0], 1).unwrap(),
        );
        assert!(
            out.iter().all(|z| z.re.is_finite() && z.im.is_finite()),
            "{out:?}"
        );
    }

    const EVERY_WINDOW: [WindowKind; 8] = [
        WindowKind::Rectangular,
        WindowKind::Hann,
        WindowKind::Hamming,
        WindowKind::Blackman,
        WindowKind::BlackmanHarris,
        WindowKind::FlatTop,
        WindowKind::Kaiser(8.0),
        WindowKind::Kaiser(14.0),
    ];

    #[test]
    fn a_constant_offset_leaves_every_window_and_algorithm_unbiased() {
        // the ADC's level shift: 13 times the tone's amplitude; integer and non-integer
        // cycles per window, overlapping windows
        let r = 0.025;
        for alg in [Algorithm::TableIq, Algorithm::Goertzel] {
            for w in EVERY_WINDOW {
                for (n, h) in [(400usize, 400usize), (410, 137)] {
                    let c = cfg(alg, n, h, 2, w);
                    let plain = tones(3000, 2, r);
                    let shifted: Vec<f64> = plain.iter().map(|v| v + 13.0).collect();
                    let a = run(
                        &mut PhaseDetector::new(c).unwrap(),
                        &Frames::interleaved(&plain, 2).unwrap(),
                    );
                    let b = run(
                        &mut PhaseDetector::new(c).unwrap(),
                        &Frames::interleaved(&shifted, 2).unwrap(),
                    );
                    for (p, q) in a.iter().zip(&b) {
                        let rel = (p - q).norm() / p.norm();
                        assert!(rel <= 1e-9, "{alg:?} {w:?} n={n}: {rel:e}");
                    }
                    // a constant alone gives (almost) nothing
                    let dc = [1.25e3f64; 2 * 500];
                    let z = run(
                        &mut PhaseDetector::new(c).unwrap(),
                        &Frames::interleaved(&dc, 2).unwrap(),
                    );
                    assert!(z.iter().all(|z| z.norm() <= 1e-9), "{alg:?} {w:?} {z:?}");
                }
            }
        }
    }

    #[test]
    fn samples_beyond_the_limit_are_refused_by_index_with_the_state_unchanged() {
        let c = cfg(Algorithm::TableIq, 400, 400, 2, WindowKind::Hann);
        let mut d = PhaseDetector::new(c).unwrap();
        let x = tones(300, 2, 0.025);
        run(&mut d, &Frames::interleaved(&x, 2).unwrap());
        let before = d.state();
        let mut big = tones(200, 2, 0.025);
        big[7] = 1e305;
        let mut out = vec![Complex64::new(0.0, 0.0); 2];
        let e = d
            .process(&Frames::interleaved(&big, 2).unwrap(), &mut out)
            .unwrap_err();
        assert_eq!(
            e,
            CoreError::SampleTooLarge {
                name: "x",
                index: 7,
                value: 1e305,
                limit: MAX_SAMPLE
            }
        );
        assert_eq!(d.state(), before);
        // at the limit the phasors stay finite
        big[7] = MAX_SAMPLE;
        d.process(&Frames::interleaved(&big, 2).unwrap(), &mut out)
            .unwrap();
        assert!(out.iter().all(|z| z.re.is_finite() && z.im.is_finite()));
    }

    #[test]
    fn a_window_whose_sums_overflow_is_refused_with_the_state_put_back() {
        // finite custom weights and finite samples whose products overflow: the call
        // fails and the detector is where it was (the path a concurrent write takes)
        for alg in [Algorithm::TableIq, Algorithm::Goertzel] {
            let c = cfg(alg, 4, 2, 1, WindowKind::Rectangular);
            let mut d = PhaseDetector::with_weights(c, &[1e300, 1e300, 1e300, 1e300]).unwrap();
            run(
                &mut d,
                &Frames::interleaved(&[1.0f64, 2.0, 3.0], 1).unwrap(),
            );
            let before = d.state();
            let x = [1e300f64, 1e300, 1e300, 1e300];
            let mut out = vec![Complex64::new(0.0, 0.0); 2];
            let e = d
                .process(&Frames::interleaved(&x, 1).unwrap(), &mut out)
                .unwrap_err();
            assert!(
                matches!(e, CoreError::Overflow { name: "x", .. }),
                "{alg:?} {e:?}"
            );
            assert_eq!(d.state(), before, "{alg:?}");
            assert_eq!(d.samples_seen(), 3);
        }
    }

    #[test]
    fn outputs_for_counts_completed_windows() {
        let mut d =
            PhaseDetector::new(cfg(Algorithm::TableIq, 10, 3, 1, WindowKind::Rectangular)).unwrap();
        assert_eq!(d.outputs_for(9), 0);
        assert_eq!(d.outputs_for(10), 1);
        assert_eq!(d.outputs_for(13), 2);
        let x = [1.0f64; 11];
        let mut out = [Complex64::new(0.0, 0.0); 1];
        assert_eq!(
            d.process(&Frames::interleaved(&x, 1).unwrap(), &mut out)
                .unwrap(),
            1
        );
        assert_eq!(d.outputs_for(1), 0); // window 1 = [3, 13) needs samples 11, 12
        assert_eq!(d.outputs_for(2), 1);
        assert_eq!(d.window_start(5), Some(15));
        assert_eq!(d.window_start(u64::MAX), None);
    }

    /// `C` channels of tones with a little dither as int16 codes near full scale.
    fn codes(len: usize, c: usize, r: f64) -> Vec<i16> {
        let full = 32_000.0 / (c as f64 + 0.1);
        tones(len, c, r)
            .iter()
            .map(|v| libm::round(v * full) as i16)
            .collect()
    }

    #[test]
    fn reduced_precision_kernels_stay_within_their_error_bounds() {
        // against the f64 table kernel on the same codes: the Q15 table is within half a
        // step (0.5/q) of the f64 one, so each part of a window's bin is off by at most
        // 0.5/q · Σ|x|; the f32 table and sums by at most (n + 4)·2^-24 · Σ|t||x| (the
        // standard bound for a sum of n rounded products, two lanes per channel)
        let r = 1_234.5 / 40_000.0;
        for c in [1usize, 2, 3, 5] {
            let x = codes(2000, c, r);
            let peak = x.iter().map(|v| (*v as f64).abs()).fold(0.0, f64::max);
            for w in [
                WindowKind::Rectangular,
                WindowKind::Hann,
                WindowKind::Kaiser(8.0),
            ] {
                for (n, h) in [(400, 150), (333, 333), (2, 1)] {
                    let base = DetectorConfig {
                        f: 1_234.5,
                        ..cfg(Algorithm::TableIq, n, h, c, w)
                    };
                    let fr = Frames::interleaved(&x, c).unwrap();
                    let want = run(&mut PhaseDetector::new(base).unwrap(), &fr);
                    for alg in [Algorithm::TableIqF32, Algorithm::TableIqQ15] {
                        let mut d = PhaseDetector::new(DetectorConfig {
                            algorithm: alg,
                            ..base
                        })
                        .unwrap();
                        let tmax = d
                            .tre32
                            .iter()
                            .chain(&d.tim32)
                            .map(|v| v.abs() as f64)
                            .chain(d.tq.iter().map(|v| (*v as f64).abs() / d.q))
                            .fold(0.0, f64::max);
                        let per_part = match alg {
                            Algorithm::TableIqQ15 => 0.5 / d.q * n as f64 * peak,
                            _ => (n + 4) as f64 * f64::powi(2.0, -24) * n as f64 * tmax * peak,
                        };
                        // the rotation's own error on top (its f32 cosine and sine are
                        // each within 3e-7: √2 · 3e-7 of the phasor at most)
                        let bound = d.scale * per_part * core::f64::consts::SQRT_2 * 1.000_001
                            + want.iter().map(|z| z.norm()).fold(0.0, f64::max) * 4.3e-7;
                        let got = run(&mut d, &fr);
                        assert_eq!(got.len(), want.len());
                        let worst = got
                            .iter()
                            .zip(&want)
                            .map(|(a, b)| (a - b).norm())
                            .fold(0.0, f64::max);
                        assert!(
                            worst <= bound,
                            "{alg:?} c={c} {w:?} n={n}: {worst} > {bound}"
                        );
                        // and the bounds are not vacuous: a window's bin is of order
                        // the tone's amplitude (about 30 000 / c codes)
                        if n > 2 {
                            assert!(bound < 1e-3 * peak, "{alg:?} n={n}: bound {bound}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn q15_kernel_gives_the_same_bits_for_every_chunking_and_layout() {
        let r = 1_234.5 / 40_000.0;
        let x = codes(3000, 2, r);
        for (n, h) in [(2, 1), (333, 333), (400, 150), (500, 7)] {
            let c = DetectorConfig {
                f: 1_234.5,
                ..cfg(Algorithm::TableIqQ15, n, h, 2, WindowKind::Hann)
            };
            let whole = run(
                &mut PhaseDetector::new(c).unwrap(),
                &Frames::interleaved(&x, 2).unwrap(),
            );
            let got = run_in_pieces(&mut PhaseDetector::new(c).unwrap(), &x);
            assert_eq!(got, whole, "n={n} h={h}: chunked");
            // the strided (one channel at a time) kernel: the same integers
            let (a, b): (Vec<i16>, Vec<i16>) = x.chunks(2).map(|p| (p[0], p[1])).unzip();
            let planes = [
                Channel {
                    data: &a[..],
                    stride: 1,
                },
                Channel {
                    data: &b[..],
                    stride: 1,
                },
            ];
            let planar = run(
                &mut PhaseDetector::new(c).unwrap(),
                &Frames::planar(&planes, a.len()).unwrap(),
            );
            assert_eq!(planar, whole, "n={n} h={h}: planar");
        }
    }

    #[test]
    fn q15_kernel_takes_int16_codes_only_and_windows_up_to_2_pow_23() {
        let c = cfg(Algorithm::TableIqQ15, 400, 400, 2, WindowKind::Rectangular);
        let mut d = PhaseDetector::new(c).unwrap();
        let x = tones(800, 2, 0.025);
        let mut out = vec![Complex64::new(0.0, 0.0); 4];
        let e = d
            .process(&Frames::interleaved(&x, 2).unwrap(), &mut out)
            .unwrap_err();
        assert!(
            matches!(e, CoreError::SampleType { name: "x", .. }),
            "{e:?}"
        );
        assert_eq!(d.samples_seen(), 0);
        let big = DetectorConfig {
            window_len: (1 << 23) + 1,
            hop: 1 << 23,
            ..c
        };
        let e = big.validate().unwrap_err();
        assert_eq!(e.parameter(), "window_length");
        let f32_ok = DetectorConfig {
            algorithm: Algorithm::TableIqF32,
            ..big
        };
        assert!(f32_ok.validate().is_ok());
        for a in [Algorithm::TableIqF32, Algorithm::TableIqQ15] {
            assert_eq!(a.name().parse::<Algorithm>().unwrap(), a);
        }
    }
}
