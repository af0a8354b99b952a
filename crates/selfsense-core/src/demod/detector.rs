//! The streaming single-bin DFT phase detector.
use super::frames::{Frames, Sample};
use super::kernels;
use super::window::WindowKind;
use crate::error::{CoreError, Result};
use crate::phase::{frac_cycles, unit_phasor};
use alloc::vec;
use alloc::vec::Vec;
use num_complex::Complex64;

/// How a window's single DFT bin is computed. Both give the same phasor up to rounding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Algorithm {
    /// Goertzel's second-order recursion with the exact phase finish: needs no table
    /// (only the window weights when the window is not rectangular); one recursion per
    /// channel, latency-bound.
    Goertzel,
    /// Table-driven I/Q demodulation: a dot product of the samples with a precomputed
    /// `w[n]·e^{-jωn}` table; vectorised, the fast path.
    TableIq,
}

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
        if !(self.fs.is_finite() && self.fs > 0.0) {
            return Err(CoreError::range("fs", self.fs, "0 < fs < inf", 0.0, f64::INFINITY));
        }
        let nyq = self.fs / 2.0;
        if !(self.f.is_finite() && self.f > 0.0 && self.f < nyq) {
            return Err(CoreError::range("f", self.f, "0 < f < fs/2", 0.0, nyq));
        }
        const MAX_LEN: usize = 1 << 30;
        if !(2..=MAX_LEN).contains(&self.window_len) {
            return Err(CoreError::range(
                "window_length",
                self.window_len as f64,
                "2 <= window_length <= 2^30",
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
    /// `2 / Σ w`.
    scale: f64,
    /// Goertzel: 2cos(ω).
    coef: f64,
    /// Goertzel finish: `e^{-jω(N-1)}` and `e^{-jω}`.
    fin_a: Complex64,
    fin_b: Complex64,
    /// Table I/Q: `w[n]cos(ωn)`, `-w[n]sin(ωn)`.
    tre: Vec<f64>,
    tim: Vec<f64>,
    /// Goertzel window weights (empty for rectangular).
    weights: Vec<f64>,
    /// `slots × channels` accumulators: `[re, im]` (I/Q) or `[s1, s2]` (Goertzel).
    state: Vec<[f64; 2]>,
    slots: usize,
    /// Samples consumed so far (absolute index of the next sample).
    total: u64,
    /// Index of the next window to be emitted.
    next: u64,
}

impl PhaseDetector {
    /// A detector with a named window.
    pub fn new(cfg: DetectorConfig) -> Result<Self> {
        cfg.validate()?;
        let w: Vec<f64> = (0..cfg.window_len).map(|i| cfg.window.weight(i, cfg.window_len)).collect();
        Self::build(cfg, w, cfg.window == WindowKind::Rectangular)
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
            return Err(CoreError::NotFinite { name: "window", index: i });
        }
        if let Some(&w) = weights.iter().find(|w| **w < 0.0) {
            return Err(CoreError::range("window", w, "weights >= 0", 0.0, f64::INFINITY));
        }
        let rect = weights.iter().all(|&w| w == 1.0);
        Self::build(cfg, weights.to_vec(), rect)
    }

    fn build(cfg: DetectorConfig, w: Vec<f64>, rect: bool) -> Result<Self> {
        let sum: f64 = w.iter().sum();
        if !(sum > 0.0 && sum.is_finite()) {
            return Err(CoreError::range("window", sum, "sum of weights > 0", 0.0, f64::INFINITY));
        }
        let n = cfg.window_len;
        let r = cfg.f / cfg.fs;
        let (c1, s1) = unit_phasor(r, 1);
        let (cn, sn) = unit_phasor(r, (n - 1) as u64);
        let (tre, tim, weights) = match cfg.algorithm {
            Algorithm::TableIq => {
                let mut tre = Vec::with_capacity(n);
                let mut tim = Vec::with_capacity(n);
                for (i, wi) in w.iter().enumerate() {
                    let (c, s) = unit_phasor(r, i as u64);
                    tre.push(wi * c);
                    tim.push(-wi * s);
                }
                (tre, tim, Vec::new())
            }
            Algorithm::Goertzel => (Vec::new(), Vec::new(), if rect { Vec::new() } else { w }),
        };
        let slots = n.div_ceil(cfg.hop);
        Ok(PhaseDetector {
            cfg,
            r,
            scale: 2.0 / sum,
            coef: 2.0 * c1,
            fin_a: Complex64::new(cn, -sn),
            fin_b: Complex64::new(c1, -s1),
            tre,
            tim,
            weights,
            state: vec![[0.0; 2]; slots * cfg.channels],
            slots,
            total: 0,
            next: 0,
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

    /// First absolute sample index covered by window `k` (`k·H`).
    pub fn window_start(&self, k: u64) -> u64 {
        k * self.cfg.hop as u64
    }

    /// Number of windows that feeding `n` more frames will emit.
    pub fn outputs_for(&self, n: usize) -> usize {
        let t1 = self.total + n as u64;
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
    /// for NaN/inf *before* any state changes, so a rejected block leaves the detector as
    /// it was.
    pub fn process<S: Sample>(&mut self, x: &Frames<'_, S>, out: &mut [Complex64]) -> Result<usize> {
        let ch = self.cfg.channels;
        if x.channels() != ch {
            return Err(CoreError::Shape { name: "x", what: "channels", expected: ch, got: x.channels() });
        }
        let m = self.outputs_for(x.len());
        if out.len() < m * ch {
            return Err(CoreError::Shape { name: "out", what: "elements", expected: m * ch, got: out.len() });
        }
        if let Some(i) = x.first_non_finite() {
            return Err(CoreError::NotFinite { name: "x", index: i });
        }
        let n_win = self.cfg.window_len as u64;
        let hop = self.cfg.hop as u64;
        let t0 = self.total;
        let t1 = t0 + x.len() as u64;
        let flat = x.as_interleaved();
        let mut emitted = 0usize;
        let mut k = self.next;
        while k * hop < t1 {
            let start = k * hop;
            let a = start.max(t0);
            let b = (start + n_win).min(t1);
            let slot = (k % self.slots as u64) as usize;
            let acc = &mut self.state[slot * ch..(slot + 1) * ch];
            if a == start {
                acc.iter_mut().for_each(|s| *s = [0.0; 2]);
            }
            let (i0, i1) = ((a - t0) as usize, (b - t0) as usize); // frames in this block
            let j0 = (a - start) as usize; // offset in the window
            accumulate(
                self.cfg.algorithm,
                self.coef,
                &self.tre,
                &self.tim,
                &self.weights,
                x,
                flat,
                i0,
                i1,
                j0,
                acc,
            );
            if start + n_win <= t1 {
                let rot = rotation(self.r, self.scale, start);
                let dst = &mut out[emitted * ch..(emitted + 1) * ch];
                for (o, s) in dst.iter_mut().zip(acc.iter()) {
                    let partial = match self.cfg.algorithm {
                        Algorithm::TableIq => Complex64::new(s[0], s[1]),
                        Algorithm::Goertzel => self.fin_a * (Complex64::new(s[0], 0.0) - self.fin_b * s[1]),
                    };
                    *o = rot * partial;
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

/// `scale · e^{-jω·start}`: normalisation and absolute phase reference of a window.
#[inline]
fn rotation(r: f64, scale: f64, start: u64) -> Complex64 {
    let theta = core::f64::consts::TAU * frac_cycles(r, start);
    Complex64::new(scale * libm::cos(theta), -scale * libm::sin(theta))
}

/// Accumulate frames `[i0, i1)` of `x` into the window accumulators `acc` (one per
/// channel), the first of them being sample `j0` of the window.
#[allow(clippy::too_many_arguments)]
#[inline]
fn accumulate<S: Sample>(
    alg: Algorithm,
    coef: f64,
    tre: &[f64],
    tim: &[f64],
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
    let wsl = if weights.is_empty() { weights } else { &weights[j0..j0 + len] };
    if let Some(flat) = flat {
        let xs = &flat[i0 * c..i1 * c];
        match alg {
            Algorithm::TableIq => {
                let (tr, ti) = (&tre[j0..j0 + len], &tim[j0..j0 + len]);
                match c {
                    1 => dispatch::iq::<S, 1>(tr, ti, xs, acc),
                    2 => dispatch::iq::<S, 2>(tr, ti, xs, acc),
                    3 => dispatch::iq::<S, 3>(tr, ti, xs, acc),
                    4 => dispatch::iq::<S, 4>(tr, ti, xs, acc),
                    _ => per_channel(alg, coef, tre, tim, wsl, x, i0, len, j0, acc),
                }
            }
            Algorithm::Goertzel => match c {
                1 => kernels::goertzel_interleaved::<S, 1>(coef, wsl, xs, acc),
                2 => kernels::goertzel_interleaved::<S, 2>(coef, wsl, xs, acc),
                3 => kernels::goertzel_interleaved::<S, 3>(coef, wsl, xs, acc),
                4 => kernels::goertzel_interleaved::<S, 4>(coef, wsl, xs, acc),
                _ => per_channel(alg, coef, tre, tim, wsl, x, i0, len, j0, acc),
            },
        }
    } else {
        per_channel(alg, coef, tre, tim, wsl, x, i0, len, j0, acc);
    }
}

#[allow(clippy::too_many_arguments)]
fn per_channel<S: Sample>(
    alg: Algorithm,
    coef: f64,
    tre: &[f64],
    tim: &[f64],
    wsl: &[f64],
    x: &Frames<'_, S>,
    i0: usize,
    len: usize,
    j0: usize,
    acc: &mut [[f64; 2]],
) {
    for (c, a) in acc.iter_mut().enumerate() {
        let full = x.channel(c);
        let ch = super::frames::Channel { data: &full.data[(i0 * full.stride).min(full.data.len())..], stride: full.stride };
        match alg {
            Algorithm::TableIq => kernels::iq_strided(&tre[j0..j0 + len], &tim[j0..j0 + len], ch, a),
            Algorithm::Goertzel => kernels::goertzel_strided(coef, wsl, ch, len, a),
        }
    }
}

/// Runtime selection of the AVX2-compiled copy of the I/Q kernel (same arithmetic, wider
/// registers). Without `std` (no CPU-feature detection) the portable copy is used.
mod dispatch {
    use super::super::frames::Sample;
    use super::kernels;

    #[inline]
    pub(super) fn iq<S: Sample, const C: usize>(tre: &[f64], tim: &[f64], x: &[S], acc: &mut [[f64; 2]]) {
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2, checked just above.
                unsafe { iq_avx2::<S, C>(tre, tim, x, acc) };
                return;
            }
        }
        kernels::iq_interleaved::<S, C>(tre, tim, x, acc)
    }

    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    #[target_feature(enable = "avx2")]
    unsafe fn iq_avx2<S: Sample, const C: usize>(tre: &[f64], tim: &[f64], x: &[S], acc: &mut [[f64; 2]]) {
        kernels::iq_interleaved::<S, C>(tre, tim, x, acc)
    }
}
