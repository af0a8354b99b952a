//! Drift-free oscillators: the sine generator (several tones, optional DDS quantisation)
//! and the supply-ripple tone.
//!
//! Every value is a function of the *absolute* sample index `s` and a fixed offset inside
//! the sample, never of an accumulated phase: the phasor of sample `s` is
//! `e^{j2π·frac(r·s0)} · T[s − s0]` with `s0 = s − s mod 64` (one exact `unit_phasor` per
//! 64 samples, cached) and `T[k] = e^{j2π·frac(r·k)}`; the stage points inside a sample use
//! fixed rotations. The result depends only on `s`, so a stream cut into chunks of any size
//! gives bit-identical samples, and the error does not grow with `s` (≈ 1e-16 of the
//! amplitude after 3.6e9 samples as after 10).
use crate::error::check;
use crate::error::{CoreError, Result};
use crate::phase::{frac_cycles, unit_phasor};
use num_complex::Complex64;

/// Largest number of generator tones.
pub const MAX_TONES: usize = 8;
/// Largest number of integration substeps per ADC sample.
pub const MAX_SUBSTEPS: usize = 32;
/// Points per substep at which sources are evaluated (TR stage and step end).
pub(crate) const POINTS: usize = 2;
/// Samples per exactly evaluated anchor phasor of an oscillator (its table of rotations).
const K: usize = 256;

/// One tone `amplitude · cos(2π·frequency·t + phase)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Tone {
    /// Peak amplitude, V.
    pub amplitude: f64,
    /// Frequency, Hz (0 <= f < fs/2).
    pub frequency: f64,
    /// Phase at t = 0, rad.
    pub phase: f64,
}

/// Direct digital synthesis (AD9833-like): frequency set by a `acc_bits` tuning word at
/// `clock` Hz, phase truncated to `phase_bits` before the sine table, output quantised to
/// `dac_bits`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dds {
    /// DDS master clock, Hz (AD9833: 25 MHz).
    pub clock: f64,
    /// Phase-accumulator bits (AD9833: 28).
    pub acc_bits: u32,
    /// Phase bits into the sine table (AD9833: 12).
    pub phase_bits: u32,
    /// DAC bits (AD9833: 10).
    pub dac_bits: u32,
}

impl Dds {
    /// Check the fields.
    pub fn validate(&self) -> Result<()> {
        check::positive_rule("dds_clock", self.clock, "0 < dds_clock < inf")?;
        if !(4..=48).contains(&self.acc_bits) {
            return Err(CoreError::range(
                "dds_acc_bits",
                self.acc_bits as f64,
                "4 <= dds_acc_bits <= 48",
                4.0,
                48.0,
            ));
        }
        if !(2..=self.acc_bits).contains(&self.phase_bits) {
            return Err(CoreError::range(
                "dds_phase_bits",
                self.phase_bits as f64,
                "2 <= dds_phase_bits <= dds_acc_bits",
                2.0,
                self.acc_bits as f64,
            ));
        }
        if !(2..=30).contains(&self.dac_bits) {
            return Err(CoreError::range(
                "dds_dac_bits",
                self.dac_bits as f64,
                "2 <= dds_dac_bits <= 30",
                2.0,
                30.0,
            ));
        }
        Ok(())
    }

    /// The frequency the DDS actually makes for a requested `f`.
    pub fn quantised_frequency(&self, f: f64) -> f64 {
        let scale = libm::ldexp(1.0, self.acc_bits as i32);
        libm::round(f / self.clock * scale) * self.clock / scale
    }
}

/// A drift-free oscillator evaluated at the substep points of every sample.
#[derive(Clone, Debug)]
pub(crate) struct Osc {
    /// cycles per ADC sample
    r: f64,
    /// amplitude · e^{j phase}
    a: Complex64,
    table: [Complex64; K],
    stage: [Complex64; MAX_SUBSTEPS * POINTS],
    cached_s0: u64,
    cached: Complex64,
}

impl Osc {
    /// `offsets[i]` (fractions of a sample in (0, 1]) are the evaluation points.
    pub fn new(amplitude: f64, f: f64, phase: f64, fs: f64, offsets: &[f64]) -> Self {
        let r = f / fs;
        let mut table = [Complex64::new(1.0, 0.0); K];
        for (k, t) in table.iter_mut().enumerate() {
            let (c, s) = unit_phasor(r, k as u64);
            *t = Complex64::new(c, s);
        }
        let mut stage = [Complex64::new(1.0, 0.0); MAX_SUBSTEPS * POINTS];
        for (st, &o) in stage.iter_mut().zip(offsets) {
            // r·o is small (< 0.5 cycle): direct evaluation is exact to rounding.
            let th = core::f64::consts::TAU * (r * o);
            *st = Complex64::new(libm::cos(th), libm::sin(th));
        }
        let (c, s) = unit_phasor(r, 0);
        Osc {
            r,
            a: Complex64::from_polar(amplitude, phase),
            table,
            stage,
            cached_s0: 0,
            cached: Complex64::new(c, s),
        }
    }

    /// `amplitude · e^{j(2π r s + phase)}`.
    #[inline(always)]
    pub fn phasor(&mut self, s: u64) -> Complex64 {
        let s0 = s & !(K as u64 - 1);
        if s0 != self.cached_s0 {
            let (c, si) = unit_phasor(self.r, s0);
            self.cached = Complex64::new(c, si);
            self.cached_s0 = s0;
        }
        self.a * (self.cached * self.table[(s - s0) as usize])
    }

    /// `phasor(s + k)` for `k < re.len()` into `re`, `im` (the same arithmetic, one
    /// loop without branches per run of samples sharing a cached phasor).
    #[inline(always)]
    pub fn phasors(&mut self, s: u64, re: &mut [f64], im: &mut [f64]) {
        let n = re.len().min(im.len());
        let mut k = 0;
        while k < n {
            let sk = s + k as u64;
            let s0 = sk & !(K as u64 - 1);
            if s0 != self.cached_s0 {
                let (c, si) = unit_phasor(self.r, s0);
                self.cached = Complex64::new(c, si);
                self.cached_s0 = s0;
            }
            let start = (sk - s0) as usize;
            let len = (K - start).min(n - k);
            let (a, c) = (self.a, self.cached);
            let table = &self.table[start..start + len];
            for ((r, i), t) in re[k..k + len]
                .iter_mut()
                .zip(&mut im[k..k + len])
                .zip(table)
            {
                let z = a * (c * *t);
                *r = z.re;
                *i = z.im;
            }
            k += len;
        }
    }

    /// Real value at stage point `i` of the sample whose phasor is `z`.
    #[inline(always)]
    pub fn at(&self, z: Complex64, i: usize) -> f64 {
        let st = self.stage[i];
        z.re * st.re - z.im * st.im
    }
}

/// The sensing generator: a DC offset plus up to [`MAX_TONES`] tones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Generator {
    /// The tones (the first `n_tones` are used).
    pub tones: [Tone; MAX_TONES],
    /// Number of tones in use (0-8).
    pub n_tones: usize,
    /// DC offset, V.
    pub offset: f64,
    /// Optional DDS quantisation.
    pub dds: Option<Dds>,
}

impl Generator {
    /// One tone `amplitude · cos(2π f t)`.
    pub fn sine(amplitude: f64, f: f64) -> Self {
        let mut tones = [Tone::default(); MAX_TONES];
        tones[0] = Tone {
            amplitude,
            frequency: f,
            phase: 0.0,
        };
        Generator {
            tones,
            n_tones: 1,
            offset: 0.0,
            dds: None,
        }
    }

    /// Check the fields against the sample rate.
    pub fn validate(&self, fs: f64) -> Result<()> {
        if self.n_tones > MAX_TONES {
            return Err(CoreError::range(
                "tones",
                self.n_tones as f64,
                "at most 8 tones",
                0.0,
                MAX_TONES as f64,
            ));
        }
        for t in &self.tones[..self.n_tones] {
            if !(t.frequency >= 0.0 && t.frequency < fs / 2.0) {
                return Err(CoreError::range(
                    "frequency",
                    t.frequency,
                    "0 <= frequency < fs/2",
                    0.0,
                    fs / 2.0,
                ));
            }
            check::finite("amplitude", t.amplitude)?;
            check::finite("phase", t.phase)?;
        }
        check::finite("offset", self.offset)?;
        if let Some(d) = &self.dds {
            d.validate()?;
        }
        Ok(())
    }

    /// The frequency of tone `i` as generated (DDS-quantised if a DDS is set), Hz.
    pub fn actual_frequency(&self, i: usize) -> f64 {
        let f = self.tones[i].frequency;
        match &self.dds {
            Some(d) => d.quantised_frequency(f),
            None => f,
        }
    }
}

/// Runtime state of the generator.
#[derive(Clone, Debug)]
pub(crate) struct GenState {
    oscs: [Option<Osc>; MAX_TONES],
    n: usize,
    offset: f64,
    dds: Option<DdsState>,
}

#[derive(Clone, Copy, Debug)]
struct DdsState {
    tones: [(f64, f64, f64); MAX_TONES], // (amp, r, phase cycles)
    phase_scale: f64,
    dac_scale: f64,
    fs: f64,
}

impl GenState {
    pub fn new(g: &Generator, fs: f64, offsets: &[f64]) -> Self {
        let mut oscs: [Option<Osc>; MAX_TONES] = Default::default();
        for (i, (osc, t)) in oscs[..g.n_tones].iter_mut().zip(&g.tones).enumerate() {
            *osc = Some(Osc::new(
                t.amplitude,
                g.actual_frequency(i),
                t.phase,
                fs,
                offsets,
            ));
        }
        let dds = g.dds.map(|d| {
            let mut tones = [(0.0, 0.0, 0.0); MAX_TONES];
            for (i, (tone, t)) in tones[..g.n_tones].iter_mut().zip(&g.tones).enumerate() {
                *tone = (
                    t.amplitude,
                    g.actual_frequency(i) / fs,
                    t.phase / core::f64::consts::TAU,
                );
            }
            DdsState {
                tones,
                phase_scale: libm::ldexp(1.0, d.phase_bits as i32),
                dac_scale: libm::ldexp(1.0, d.dac_bits as i32 - 1) - 1.0,
                fs,
            }
        });
        GenState {
            oscs,
            n: g.n_tones,
            offset: g.offset,
            dds,
        }
    }

    /// Phasor `amplitude · e^{j(2π f s/fs + phase)}` of tone `i` at sample `s` (0 for a
    /// tone without an oscillator).
    #[inline(always)]
    pub fn tone(&mut self, i: usize, s: u64) -> Complex64 {
        match self.oscs[i].as_mut() {
            Some(o) => o.phasor(s),
            None => Complex64::new(0.0, 0.0),
        }
    }

    /// Whether the output is the offset plus pure tones (no DDS): then its value at a
    /// stage point is `offset + Σ Re(phasor_i·stage_i)`.
    #[inline(always)]
    pub fn is_pure(&self) -> bool {
        self.dds.is_none() && self.oscs[..self.n].iter().all(|o| o.is_some())
    }

    /// Number of tones.
    #[inline(always)]
    pub fn n_tones(&self) -> usize {
        self.n
    }

    /// The DC offset, V.
    #[inline(always)]
    pub fn offset(&self) -> f64 {
        self.offset
    }

    /// `tone(i, s + k)` for `k < re.len()` into `re`, `im` (zeros for a tone without an
    /// oscillator).
    #[inline(always)]
    pub fn phasors(&mut self, i: usize, s: u64, re: &mut [f64], im: &mut [f64]) {
        match self.oscs[i].as_mut() {
            Some(o) => o.phasors(s, re, im),
            None => {
                re.fill(0.0);
                im.fill(0.0);
            }
        }
    }

    /// Rotation of tone `i` from the sample instant to stage point `p`.
    #[inline(always)]
    pub fn stage(&self, i: usize, p: usize) -> Complex64 {
        match self.oscs[i].as_ref() {
            Some(o) => o.stage[p],
            None => Complex64::new(0.0, 0.0),
        }
    }

    /// Fill `out[0..npts]` with the generator voltage at the stage points of sample `s`
    /// (`offsets` as given at construction), and return the value at the sample instant.
    #[inline(always)]
    pub fn eval(&mut self, s: u64, offsets: &[f64], out: &mut [f64]) -> f64 {
        let npts = offsets.len();
        if let Some(d) = &self.dds {
            let mut v0 = self.offset;
            for v in out[..npts].iter_mut() {
                *v = self.offset;
            }
            for i in 0..self.n {
                let (a, r, ph) = d.tones[i];
                let base = frac_cycles(r, s) + ph;
                let q = |p: f64| {
                    let p = p - libm::floor(p);
                    let p = libm::floor(p * d.phase_scale) / d.phase_scale;
                    let c = libm::cos(core::f64::consts::TAU * p);
                    a * libm::round(c * d.dac_scale) / d.dac_scale
                };
                v0 += q(base);
                for (v, &o) in out[..npts].iter_mut().zip(offsets) {
                    *v += q(base + r * o);
                }
            }
            let _ = d.fs;
            return v0;
        }
        if self.n == 1 {
            if let Some(osc) = self.oscs[0].as_mut() {
                let z = osc.phasor(s);
                for (i, v) in out[..npts].iter_mut().enumerate() {
                    *v = self.offset + osc.at(z, i);
                }
                return self.offset + z.re;
            }
        }
        let mut v0 = self.offset;
        for v in out[..npts].iter_mut() {
            *v = self.offset;
        }
        for osc in self.oscs[..self.n].iter_mut().flatten() {
            let z = osc.phasor(s);
            v0 += z.re;
            for (i, v) in out[..npts].iter_mut().enumerate() {
                *v += osc.at(z, i);
            }
        }
        v0
    }
}
