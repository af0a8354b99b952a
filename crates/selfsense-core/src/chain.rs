//! The measurement chain between the sensing network and the ADC, and its de-embedding.
//!
//! Seed board (§"Complete system design"): an instrumentation amplifier across Rm (gain
//! `gain`), a 10:1 attenuator (`attenuation = 0.1`), a 2nd-order low-pass (corner
//! `cutoff`, quality factor `q`; Butterworth `q = 1/√2`), a +1.25 V level shift (`offset`)
//! and a 0-2.5 V ADC. At the sensing frequency the chain multiplies the phasor by
//! [`Chain::response`]; a 10 kHz Butterworth shifts a 1 kHz tone by ≈ 8.1° and a 10 kHz
//! tone by 90°, so it must be removed before any solve ([`Chain::input_phasor`]).
use crate::error::check;
use crate::error::{CoreError, Result};
use crate::solve::unit_scale;
use crate::solve::xrange::XComplex;
use num_complex::Complex64;

/// An ADC: `bits` of resolution over `[v_min, v_max]` volts, its codes counted from
/// `offset_code` (the code it reports for `v_min`: 0 for straight binary, `−2^(bits−1)`
/// for two's complement output).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Adc {
    /// Resolution, bits (1-32).
    pub bits: u32,
    /// Voltage of the lowest code, V.
    pub v_min: f64,
    /// Full-scale voltage (the lowest code + 2^bits), V.
    pub v_max: f64,
    /// The code reported for `v_min` (`|offset_code| <= 2^52`, so that every code is an
    /// exact float).
    pub offset_code: i64,
}

impl Adc {
    /// Check the fields, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        // every code (offset_code .. offset_code + 2^32 - 1 at most) exact in a float
        if self.offset_code.unsigned_abs() > 1 << 52 {
            return Err(CoreError::range(
                "offset_code",
                self.offset_code as f64,
                "|offset_code| <= 2^52",
                -4503599627370496.0,
                4503599627370496.0,
            ));
        }
        if !(1..=32).contains(&self.bits) {
            return Err(CoreError::range(
                "bits",
                self.bits as f64,
                "1 <= bits <= 32",
                1.0,
                32.0,
            ));
        }
        check::finite("v_min", self.v_min)?;
        if !(self.v_max.is_finite() && self.v_max > self.v_min) {
            return Err(CoreError::range(
                "v_max",
                self.v_max,
                "v_min < v_max < inf",
                self.v_min,
                f64::INFINITY,
            ));
        }
        // The span must be finite and one LSB representable: v_max − v_min overflowing
        // (an infinite LSB) or (v_max − v_min)/2^bits underflowing to 0 would turn every
        // code into NaN or inf volts.
        let lsb = self.lsb();
        if !(lsb.is_finite() && lsb >= f64::MIN_POSITIVE) {
            return Err(CoreError::range(
                "v_max",
                self.v_max,
                "(v_max - v_min) / 2^bits finite and >= 2.2e-308",
                self.v_min,
                f64::MAX,
            ));
        }
        Ok(())
    }

    /// Volts per code (one LSB), V.
    pub fn lsb(&self) -> f64 {
        (self.v_max - self.v_min) / libm::ldexp(1.0, self.bits as i32)
    }

    /// Largest count above the lowest code, `2^bits - 1` (the largest code is
    /// `offset_code + max_code()`).
    pub fn max_code(&self) -> f64 {
        libm::ldexp(1.0, self.bits as i32) - 1.0
    }

    /// The lowest and the highest code the ADC reports (its rails).
    pub fn code_range(&self) -> (f64, f64) {
        let lo = self.offset_code as f64;
        (lo, lo + self.max_code())
    }

    /// The voltage a code of 0 would stand for, `v_min − offset_code·lsb`, V: with it a
    /// code's voltage is `volts_at_zero() + code·lsb`.
    pub fn volts_at_zero(&self) -> f64 {
        self.v_min - self.offset_code as f64 * self.lsb()
    }

    /// Codes per volt, `2^bits / (v_max − v_min)` (the reciprocal of [`Adc::lsb`]), 1/V.
    pub fn codes_per_volt(&self) -> f64 {
        libm::ldexp(1.0, self.bits as i32) / (self.v_max - self.v_min)
    }

    /// The code an ideal ADC returns for input `v` (rounding to nearest, clipped to range):
    /// `offset_code + floor((v − v_min)·codes_per_volt + 1/2)` (a multiply, not a
    /// division, so that the simulator's per-sample quantiser is the same arithmetic).
    #[inline]
    pub fn quantize(&self, v: f64) -> f64 {
        let c = libm::floor((v - self.v_min) * self.codes_per_volt() + 0.5);
        c.clamp(0.0, self.max_code()) + self.offset_code as f64
    }

    /// Volts at the ADC pin for `code`: `v_min + (code − offset_code)·lsb`.
    #[inline]
    pub fn volts(&self, code: f64) -> f64 {
        self.v_min + (code - self.offset_code as f64) * self.lsb()
    }
}

/// Analogue signal conditioning in front of an ADC channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chain {
    /// Amplifier gain, V/V (> 0).
    pub gain: f64,
    /// Attenuator ratio, V/V (> 0; 0.1 for 10:1).
    pub attenuation: f64,
    /// Low-pass corner frequency, Hz (> 0; `inf` for no filter).
    pub cutoff: f64,
    /// Low-pass quality factor (> 0; Butterworth 1/√2).
    pub q: f64,
    /// Level shift added before the ADC, V.
    pub offset: f64,
    /// The ADC.
    pub adc: Adc,
}

impl Chain {
    /// The seed board's Vm chain as published: INA gain 1 (an estimate: the paper gives
    /// no gain), 10:1 attenuation, 2nd-order Butterworth at 10 kHz, +1.25 V shift, a 12-bit
    /// 0-2.5 V ADC.
    pub const fn seed_board() -> Self {
        Chain {
            gain: 1.0,
            attenuation: 0.1,
            cutoff: 10e3,
            q: core::f64::consts::FRAC_1_SQRT_2,
            offset: 1.25,
            adc: Adc {
                bits: 12,
                v_min: 0.0,
                v_max: 2.5,
                offset_code: 0,
            },
        }
    }

    /// Check the fields, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        check::positive("gain", self.gain)?;
        check::positive("attenuation", self.attenuation)?;
        // the de-embedding divides by gain · attenuation: it must be a normal number
        let k = self.gain * self.attenuation;
        if !(k.is_finite() && k >= f64::MIN_POSITIVE) {
            return Err(CoreError::range(
                "attenuation",
                self.attenuation,
                "gain * attenuation finite and >= 2.2e-308",
                f64::MIN_POSITIVE / self.gain,
                f64::MAX / self.gain,
            ));
        }
        if self.cutoff.is_nan() || self.cutoff <= 0.0 {
            return Err(CoreError::range(
                "cutoff",
                self.cutoff,
                "0 < cutoff <= inf",
                0.0,
                f64::INFINITY,
            ));
        }
        check::positive("q", self.q)?;
        check::finite("offset", self.offset)?;
        self.adc.validate()
    }

    /// Low-pass transfer function at `f` Hz: `1 / (1 − (f/fc)² + j (f/fc)/q)`.
    #[inline]
    pub fn lowpass(&self, f: f64) -> Complex64 {
        if self.cutoff.is_infinite() {
            return Complex64::new(1.0, 0.0);
        }
        let u = f / self.cutoff;
        let (a, b) = (1.0 - u * u, u / self.q);
        let h = Complex64::new(1.0, 0.0) / Complex64::new(a, b);
        if h.re.is_finite() && h.im.is_finite() {
            h
        } else {
            reciprocal(a, b)
        }
    }

    /// Small-signal response at `f` Hz from chain input (volts) to ADC pin (volts).
    #[inline]
    pub fn response(&self, f: f64) -> Complex64 {
        self.lowpass(f) * (self.gain * self.attenuation)
    }

    /// The chain-input phasor (volts) behind a phasor measured in ADC codes at `f` Hz.
    ///
    /// Finite for finite `codes` and `f` wherever the answer is representable: where the
    /// response under- or overflows (`f` far above an extreme corner, `gain · attenuation`
    /// near the float limits) the inverse response `(1 − (f/fc)² + j (f/fc)/q) / (gain ·
    /// attenuation)` multiplies the codes in extended range instead of dividing by 0.
    ///
    /// The quotient is formed after scaling the response by a power of two near its inverse
    /// (exact), so a huge response (a resonance with q = 1e155) cannot overflow `|H|²` to
    /// a silent 0.
    #[inline]
    pub fn input_phasor(&self, codes: Complex64, f: f64) -> Complex64 {
        let h = self.response(f);
        let k = unit_scale(h);
        let z = codes * (self.adc.lsb() * k) / (h * k);
        let finite = |z: Complex64| z.re.is_finite() && z.im.is_finite();
        if finite(z) || !(finite(codes) && f.is_finite()) {
            z
        } else {
            self.input_phasor_extended(codes, f)
        }
    }

    #[cold]
    fn input_phasor_extended(&self, codes: Complex64, f: f64) -> Complex64 {
        let scale =
            XComplex::real(self.adc.lsb()).div(XComplex::real(self.gain * self.attenuation));
        let inverse = if self.cutoff.is_infinite() {
            XComplex::real(1.0)
        } else {
            let u = XComplex::real(f).div(XComplex::real(self.cutoff));
            let a = XComplex::real(1.0).add(u.mul(u).mul(XComplex::real(-1.0)));
            a.add(u.div(XComplex::real(self.q)).mul(XComplex::imag(1.0)))
        };
        XComplex::new(codes).mul(scale).mul(inverse).get()
    }
}

/// `1 / (a + jb)` where the plain quotient under- or overflowed (an extreme `f/cutoff`
/// or `q`): 0 for an infinite denominator, Smith's scaled division otherwise, NaN only for
/// NaN input.
fn reciprocal(a: f64, b: f64) -> Complex64 {
    if a.is_nan() || b.is_nan() {
        return Complex64::new(f64::NAN, f64::NAN);
    }
    if a.is_infinite() || b.is_infinite() {
        return Complex64::new(0.0, 0.0);
    }
    if libm::fabs(a) >= libm::fabs(b) {
        let r = b / a;
        let d = a + b * r;
        Complex64::new(1.0 / d, -r / d)
    } else {
        let r = a / b;
        let d = a * r + b;
        Complex64::new(r / d, -1.0 / d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seed() -> Chain {
        Chain::seed_board()
    }

    #[test]
    fn butterworth_phase_matches_the_design_notes() {
        let c = seed();
        let deg = |f: f64| -c.response(f).arg().to_degrees();
        assert!((deg(1e3) - 8.1).abs() < 0.05, "{}", deg(1e3));
        assert!((deg(10e3) - 90.0).abs() < 1e-9);
        assert!((c.response(10e3).norm() - 0.1 / 2f64.sqrt()).abs() < 1e-15);
    }

    #[test]
    fn input_phasor_inverts_the_response() {
        let c = seed();
        let vin = Complex64::from_polar(0.95, 0.6);
        let codes = vin * c.response(2e3) / c.adc.lsb();
        assert!((c.input_phasor(codes, 2e3) - vin).norm() < 1e-15);
    }

    #[test]
    fn adc_quantises_and_clips() {
        let a = seed().adc;
        assert_eq!(a.lsb(), 2.5 / 4096.0);
        assert_eq!(a.quantize(-1.0), 0.0);
        assert_eq!(a.quantize(9.0), 4095.0);
        assert_eq!(a.quantize(1.25), 2048.0);
        assert_eq!(a.volts(2048.0), 1.25);
        // the same converter reporting two's complement codes
        let b = Adc {
            offset_code: -2048,
            ..a
        };
        assert_eq!(b.quantize(-1.0), -2048.0);
        assert_eq!(b.quantize(9.0), 2047.0);
        assert_eq!(b.quantize(1.25), 0.0);
        assert_eq!(b.volts(0.0), 1.25);
        assert_eq!(b.code_range(), (-2048.0, 2047.0));
        assert_eq!(b.volts_at_zero(), 1.25);
        for v in [0.1, 0.7, 1.3, 2.2] {
            assert_eq!(b.volts(b.quantize(v)), a.volts(a.quantize(v)));
        }
        let bad = Adc {
            offset_code: (1 << 52) + 1,
            ..a
        };
        assert_eq!(bad.validate().unwrap_err().parameter(), "offset_code");
    }

    /// Fuzz finding (chain target): `Adc { v_min: 0, v_max: 5e-324 }` validated with a
    /// zero LSB, and `[-1e308, 1e308]` with an infinite one.
    #[test]
    fn adc_range_with_unrepresentable_lsb_is_refused() {
        for (bits, v_min, v_max) in [(22, 0.0, 5e-324), (12, -1e308, 1e308), (32, 0.0, 1e-300)] {
            let e = Adc {
                bits,
                v_min,
                v_max,
                offset_code: 0,
            }
            .validate()
            .unwrap_err();
            assert_eq!(e.parameter(), "v_max");
        }
        let a = Adc {
            bits: 32,
            v_min: -1e300,
            v_max: 1e300,
            offset_code: 0,
        };
        assert!(a.validate().is_ok() && a.lsb().is_finite() && a.lsb() > 0.0);
    }

    /// Fuzz finding (chain target): `gain = f64::MAX` with `attenuation = 1.3e5`
    /// validated, and the response was `inf + NaN·j`.
    #[test]
    fn overflowing_chain_gain_is_refused() {
        for (gain, attenuation) in [(f64::MAX, 127108.05320344088), (1e-300, 1e-300)] {
            let c = Chain {
                gain,
                attenuation,
                ..seed()
            };
            assert_eq!(c.validate().unwrap_err().parameter(), "attenuation");
        }
        assert!(Chain {
            gain: 1e150,
            attenuation: 1e150,
            ..seed()
        }
        .validate()
        .is_ok());
    }

    /// Where the response under- or overflows (f = 1e200 Hz above a 10 kHz
    /// corner: |H| ~ 1e-392, which rounds to 0), de-embedding divided by 0 and returned
    /// NaN/inf for a finite phasor. The inverse response multiplies the codes in extended
    /// range: the chain input is finite wherever it is representable.
    #[test]
    fn deembedding_through_an_underflowed_response_is_finite() {
        let c = seed();
        let f = 1e200;
        assert_eq!(c.response(f), Complex64::new(0.0, 0.0));
        let codes = Complex64::new(1e-300, 2e-300);
        let z = c.input_phasor(codes, f);
        // input = codes · lsb · (1 − (f/fc)² + j (f/fc)/q) / (gain · attenuation)
        let u = f / c.cutoff;
        let want = -codes * c.adc.lsb() * (u * u) / (c.gain * c.attenuation);
        assert!((z - want).norm() <= 1e-12 * want.norm(), "{z} vs {want}");
        // beyond the float range there is no answer: ±inf, never NaN
        let big = c.input_phasor(Complex64::new(1.0, 0.0), f);
        assert!(big.re.is_infinite() && !big.im.is_nan(), "{big}");
        // a resonance with a huge q: |H|² overflowed and the quotient was a silent 0
        let r = Chain {
            cutoff: 1.0,
            q: 1e155,
            ..seed()
        };
        let codes = Complex64::new(1.0, 1.0);
        let h = r.response(1.0);
        assert!(h.norm() > 1e154 && h.norm().is_finite());
        let z = r.input_phasor(codes, 1.0);
        let want =
            codes * (r.adc.lsb() / 1e155) * Complex64::new(0.0, 1.0) / (r.gain * r.attenuation);
        assert!((z - want).norm() <= 1e-12 * want.norm(), "{z} vs {want}");
        // the ordinary case is untouched (bit for bit the plain quotient)
        let z = Complex64::new(100.0, -30.0);
        assert_eq!(c.input_phasor(z, 1e3), z * c.adc.lsb() / c.response(1e3));
    }

    /// Fuzz finding (chain target): a valid chain with `cutoff = 5e-324` and
    /// `q = 2.8e-309` had a NaN response at 1 mHz (1/(−inf + j·inf)); the limit is 0.
    #[test]
    fn extreme_low_pass_response_is_its_limit_not_nan() {
        let c = Chain {
            gain: 2.0,
            attenuation: 1e-3,
            cutoff: 5e-324,
            q: 2.781333453854714e-309,
            ..seed()
        };
        assert!(c.validate().is_ok());
        assert_eq!(c.response(0.0010004216790711281), Complex64::new(0.0, 0.0));
        // a resonance with a huge q: the plain quotient would divide by an underflowed 0
        let r = Chain {
            cutoff: 1.0,
            q: 1e300,
            ..seed()
        }
        .lowpass(1.0);
        assert!(r.re.is_finite() && r.im.is_finite(), "{r}");
        assert!(Chain {
            cutoff: 1.0,
            ..seed()
        }
        .lowpass(f64::NAN)
        .re
        .is_nan());
    }

    #[test]
    fn validation_names_fields() {
        let ok = seed();
        assert_eq!(
            Chain { gain: 0.0, ..ok }
                .validate()
                .unwrap_err()
                .parameter(),
            "gain"
        );
        assert_eq!(
            Chain {
                cutoff: f64::NAN,
                ..ok
            }
            .validate()
            .unwrap_err()
            .parameter(),
            "cutoff"
        );
        assert!(Chain {
            cutoff: f64::INFINITY,
            ..ok
        }
        .validate()
        .is_ok());
        assert_eq!(
            Chain { q: -1.0, ..ok }.validate().unwrap_err().parameter(),
            "q"
        );
        let bad_adc = Adc { bits: 0, ..ok.adc };
        assert_eq!(
            Chain { adc: bad_adc, ..ok }
                .validate()
                .unwrap_err()
                .parameter(),
            "bits"
        );
        let bad_adc = Adc {
            v_max: -1.0,
            ..ok.adc
        };
        assert_eq!(
            Chain { adc: bad_adc, ..ok }
                .validate()
                .unwrap_err()
                .parameter(),
            "v_max"
        );
    }
}
