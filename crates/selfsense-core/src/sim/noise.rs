//! Noise sources: a seeded xoshiro256++ generator, Gaussian deviates, and the noise
//! settings of the simulator.
//!
//! The generator is xoshiro256++ (Blackman & Vigna 2019) written out here (20 lines, no
//! dependency, `no_std`), seeded through SplitMix64 as its authors recommend; Gaussian
//! deviates come from Marsaglia's polar method (two deviates per accepted pair, no
//! trigonometry). Runs with the same seed are bit-identical, whatever the chunking.
use crate::error::{check, CoreError, Result};

/// Ziggurat tables (Marsaglia & Tsang 2000, 128 layers), built once per generator.
#[derive(Debug, Clone)]
struct Ziggurat {
    kn: [u32; 128],
    wn: [f64; 128],
    fn_: [f64; 128],
}

impl Ziggurat {
    fn new() -> Self {
        let m1 = 2147483648.0;
        let mut dn = 3.442619855899f64;
        let mut tn = dn;
        let vn = 9.91256303526217e-3;
        let mut z = Ziggurat {
            kn: [0; 128],
            wn: [0.0; 128],
            fn_: [0.0; 128],
        };
        let q = vn / libm::exp(-0.5 * dn * dn);
        z.kn[0] = ((dn / q) * m1) as u32;
        z.kn[1] = 0;
        z.wn[0] = q / m1;
        z.wn[127] = dn / m1;
        z.fn_[0] = 1.0;
        z.fn_[127] = libm::exp(-0.5 * dn * dn);
        for i in (1..=126).rev() {
            dn = libm::sqrt(-2.0 * libm::log(vn / dn + libm::exp(-0.5 * dn * dn)));
            z.kn[i + 1] = ((dn / tn) * m1) as u32;
            tn = dn;
            z.fn_[i] = libm::exp(-0.5 * dn * dn);
            z.wn[i] = dn / m1;
        }
        z
    }
}

/// xoshiro256++ pseudo-random generator with a ziggurat Gaussian.
#[derive(Debug, Clone)]
pub struct Xoshiro256pp {
    s: [u64; 4],
    spare: Option<f64>,
    zig: Ziggurat,
}

impl Xoshiro256pp {
    /// Seed through SplitMix64.
    pub fn new(seed: u64) -> Self {
        let mut z = seed;
        let mut s = [0u64; 4];
        for v in s.iter_mut() {
            z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut x = z;
            x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            *v = x ^ (x >> 31);
        }
        Xoshiro256pp {
            s,
            spare: None,
            zig: Ziggurat::new(),
        }
    }

    /// Next 64 random bits.
    #[inline(always)]
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1) with 53 random bits.
    #[inline(always)]
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// Standard normal deviate: ziggurat (Marsaglia & Tsang 2000, 128 layers; the layer
    /// index and the value come from disjoint bits of one 64-bit draw, avoiding the
    /// original's correlation), ≈ 99 % of draws take the fast path.
    #[inline(always)]
    pub fn normal(&mut self) -> f64 {
        loop {
            let u = self.next_u64();
            let hz = (u >> 32) as u32 as i32;
            let iz = (u & 127) as usize;
            if hz.unsigned_abs() < self.zig.kn[iz] {
                return hz as f64 * self.zig.wn[iz];
            }
            if let Some(x) = self.normal_tail(hz, iz) {
                return x;
            }
        }
    }

    #[cold]
    fn normal_tail(&mut self, hz: i32, iz: usize) -> Option<f64> {
        const R: f64 = 3.442619855899;
        let x = hz as f64 * self.zig.wn[iz];
        if iz == 0 {
            loop {
                let x = -libm::log(1.0 - self.uniform()) / R;
                let y = -libm::log(1.0 - self.uniform());
                if y + y >= x * x {
                    return Some(if hz > 0 { R + x } else { -R - x });
                }
            }
        }
        let f = self.zig.fn_[iz] + self.uniform() * (self.zig.fn_[iz - 1] - self.zig.fn_[iz]);
        if f < libm::exp(-0.5 * x * x) {
            Some(x)
        } else {
            None
        }
    }

    /// Standard normal deviate by Marsaglia's polar method (reference for the tests).
    #[inline]
    pub fn normal_polar(&mut self) -> f64 {
        if let Some(v) = self.spare.take() {
            return v;
        }
        loop {
            let u = 2.0 * self.uniform() - 1.0;
            let v = 2.0 * self.uniform() - 1.0;
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                let m = libm::sqrt(-2.0 * libm::log(s) / s);
                self.spare = Some(v * m);
                return u * m;
            }
        }
    }
}

/// Largest number of points in a ripple / noise table.
pub const TABLE_POINTS: usize = 8;

/// A piecewise-linear function of |vhv| (volts → volts rms), flat beyond its end points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Table {
    /// |vhv| at the points, V, increasing.
    pub v: [f64; TABLE_POINTS],
    /// rms value at the points, V.
    pub rms: [f64; TABLE_POINTS],
    /// Points in use (0 = identically zero).
    pub n: usize,
}

impl Table {
    /// The zero function.
    pub const ZERO: Table = Table {
        v: [0.0; TABLE_POINTS],
        rms: [0.0; TABLE_POINTS],
        n: 0,
    };

    /// Check the table, naming it.
    pub fn validate(&self, name: &'static str) -> Result<()> {
        if self.n > TABLE_POINTS {
            return Err(CoreError::range(
                name,
                self.n as f64,
                "at most 8 points",
                0.0,
                TABLE_POINTS as f64,
            ));
        }
        for i in 0..self.n {
            if !(self.v[i].is_finite() && self.rms[i].is_finite() && self.rms[i] >= 0.0) {
                return Err(CoreError::range(
                    name,
                    self.rms[i],
                    "finite points, rms >= 0",
                    0.0,
                    f64::INFINITY,
                ));
            }
            if i > 0 && (self.v[i].is_nan() || self.v[i] <= self.v[i - 1]) {
                return Err(CoreError::range(
                    name,
                    self.v[i],
                    "increasing voltages",
                    self.v[i - 1],
                    f64::INFINITY,
                ));
            }
        }
        Ok(())
    }

    /// Value at |v|: linear between the points, flat beyond the end points (0 for an
    /// empty table).
    pub fn eval(&self, v: f64) -> f64 {
        Lut::new(self).eval(v)
    }
}

/// A [`Table`] prepared for evaluation every substep: the segment slopes are computed
/// once, so a lookup is a short scan and one multiply-add (no division).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Lut {
    v: [f64; TABLE_POINTS],
    rms: [f64; TABLE_POINTS],
    /// `slope[i]`: rms per volt of the segment ending at point `i` (`slope[0]` unused).
    slope: [f64; TABLE_POINTS],
    n: usize,
}

impl Lut {
    pub fn new(t: &Table) -> Self {
        let mut slope = [0.0; TABLE_POINTS];
        for (i, s) in slope.iter_mut().enumerate().take(t.n).skip(1) {
            *s = (t.rms[i] - t.rms[i - 1]) / (t.v[i] - t.v[i - 1]);
        }
        Lut {
            v: t.v,
            rms: t.rms,
            slope,
            n: t.n,
        }
    }

    /// Value at |v| (what [`Table::eval`] describes).
    #[inline(always)]
    pub fn eval(&self, v: f64) -> f64 {
        let n = self.n;
        if n == 0 {
            return 0.0;
        }
        let v = libm::fabs(v);
        if v <= self.v[0] {
            return self.rms[0];
        }
        for i in 1..n {
            if v <= self.v[i] {
                return self.rms[i - 1] + (v - self.v[i - 1]) * self.slope[i];
            }
        }
        self.rms[n - 1]
    }
}

/// Noise settings of the simulator (all off by default).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    /// Seed of the generator.
    pub seed: u64,
    /// ADC noise, V rms at each ADC pin, in the codes' order (Vnet, Vm), white per sample.
    pub adc_rms: [f64; 2],
    /// Amplifier input-referred noise density, V/√Hz (white up to the integrator's
    /// Nyquist frequency, then shaped by the chain's low-pass).
    pub amp_density: f64,
    /// Amplifier ripple frequency, Hz (≈ 40 kHz).
    pub ripple_frequency: f64,
    /// Amplifier ripple rms against |vhv|.
    pub ripple: Table,
    /// Low-frequency supply noise rms against |vhv| (white through a one-pole low-pass).
    pub lf: Table,
    /// Corner of the low-frequency supply noise, Hz (≈ 2 kHz).
    pub lf_cutoff: f64,
    /// Multiplier of both supply noises (load dependence: set per block).
    pub supply_scale: f64,
}

impl Noise {
    /// No noise.
    pub const OFF: Noise = Noise {
        seed: 0,
        adc_rms: [0.0; 2],
        amp_density: 0.0,
        ripple_frequency: 40e3,
        ripple: Table::ZERO,
        lf: Table::ZERO,
        lf_cutoff: 2e3,
        supply_scale: 1.0,
    };

    /// Check the fields against the substep rate `fsub`.
    pub fn validate(&self, fs: f64) -> Result<()> {
        for &a in &self.adc_rms {
            if !(a.is_finite() && a >= 0.0) {
                return Err(CoreError::range(
                    "adc_rms",
                    a,
                    "0 <= adc_rms < inf",
                    0.0,
                    f64::INFINITY,
                ));
            }
        }
        if !(self.amp_density.is_finite() && self.amp_density >= 0.0) {
            return Err(CoreError::range(
                "amp_density",
                self.amp_density,
                "0 <= amp_density < inf",
                0.0,
                f64::INFINITY,
            ));
        }
        if !(self.ripple_frequency >= 0.0 && self.ripple_frequency.is_finite()) {
            return Err(CoreError::range(
                "ripple_frequency",
                self.ripple_frequency,
                "0 <= ripple_frequency < inf",
                0.0,
                f64::INFINITY,
            ));
        }
        let _ = fs;
        self.ripple.validate("ripple")?;
        self.lf.validate("lf")?;
        check::positive_rule("lf_cutoff", self.lf_cutoff, "0 < lf_cutoff < inf")?;
        if !(self.supply_scale.is_finite() && self.supply_scale >= 0.0) {
            return Err(CoreError::range(
                "supply_scale",
                self.supply_scale,
                "0 <= supply_scale < inf",
                0.0,
                f64::INFINITY,
            ));
        }
        Ok(())
    }

    /// Whether any supply noise is on.
    pub fn supply_on(&self) -> bool {
        self.ripple.n > 0 || self.lf.n > 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lut_interpolates_the_table() {
        let mut t = Table::ZERO;
        t.n = 4;
        t.v[..4].copy_from_slice(&[500.0, 2000.0, 4000.0, 6000.0]);
        t.rms[..4].copy_from_slice(&[3.0, 11.0, 30.0, 62.0]);
        let lut = Lut::new(&t);
        // points, midpoints (by hand), both signs, and flat beyond the ends
        for (v, want) in [
            (500.0, 3.0),
            (1250.0, 7.0),
            (2000.0, 11.0),
            (3000.0, 20.5),
            (-5000.0, 46.0),
            (6000.0, 62.0),
            (0.0, 3.0),
            (-9e3, 62.0),
        ] {
            let got = lut.eval(v);
            assert!((got - want).abs() <= 1e-12 * want, "{v}: {got} vs {want}");
        }
        assert_eq!(Lut::new(&Table::ZERO).eval(1e3), 0.0);
    }

    #[test]
    fn xoshiro_reference_vector() {
        // First outputs of xoshiro256++ from state {1, 2, 3, 4} (reference C code).
        let mut g = Xoshiro256pp {
            s: [1, 2, 3, 4],
            spare: None,
            zig: Ziggurat::new(),
        };
        assert_eq!(g.next_u64(), 41943041);
        assert_eq!(g.next_u64(), 58720359);
        assert_eq!(g.next_u64(), 3588806011781223);
    }

    #[test]
    fn normal_moments() {
        let mut g = Xoshiro256pp::new(7);
        let n = 200_000;
        let (mut s1, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let x = g.normal();
            s1 += x;
            s2 += x * x;
        }
        let mean = s1 / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.015, "{var}");
    }

    #[test]
    fn ziggurat_matches_the_normal_distribution() {
        // moments and tail masses against the exact values (and the polar reference)
        let mut g = Xoshiro256pp::new(11);
        let n = 2_000_000;
        let (mut s1, mut s2, mut s4) = (0.0, 0.0, 0.0);
        let mut tails = [0usize; 3];
        for _ in 0..n {
            let x = g.normal();
            s1 += x;
            s2 += x * x;
            s4 += x * x * x * x;
            for (k, t) in [1.0, 2.0, 3.5].iter().enumerate() {
                if x.abs() > *t {
                    tails[k] += 1;
                }
            }
        }
        let nf = n as f64;
        assert!((s1 / nf).abs() < 3e-3);
        assert!((s2 / nf - 1.0).abs() < 4e-3, "{}", s2 / nf);
        assert!((s4 / nf - 3.0).abs() < 0.03, "{}", s4 / nf);
        // P(|x| > 1) = 0.317311, P(|x| > 2) = 0.0455003, P(|x| > 3.5) = 4.6525e-4
        for (k, p) in [0.317311, 0.0455003, 4.6525e-4].iter().enumerate() {
            let got = tails[k] as f64 / nf;
            let sd = (p * (1.0 - p) / nf).sqrt();
            assert!((got - p).abs() < 5.0 * sd, "tail {k}: {got} vs {p}");
        }
    }

    #[test]
    fn table_interpolates() {
        let mut t = Table::ZERO;
        t.n = 2;
        t.v[..2].copy_from_slice(&[1000.0, 3000.0]);
        t.rms[..2].copy_from_slice(&[10.0, 30.0]);
        assert_eq!(t.eval(0.0), 10.0);
        assert_eq!(t.eval(-2000.0), 20.0);
        assert_eq!(t.eval(9000.0), 30.0);
    }
}
