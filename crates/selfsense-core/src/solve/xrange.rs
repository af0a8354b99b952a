//! Complex numbers with an extended exponent, for the network's impedances and phasors.
//!
//! A value is `m · 2^e` with `m` a [`Complex64`] whose larger component lies in `[0.5, 1)`
//! (or `m = 0`) and `e` an `i32`. Products, quotients and sums of such values never
//! overflow or underflow: the forward model and the supply impedance can then carry
//! intermediates like `1/(ωCa) = 1e400 Ω` (f = 1e-200 Hz, Ca = 1e-200 F) to results that
//! are representable, where plain `f64` arithmetic gave `inf − inf = NaN`. Scaling by a
//! power of two is exact, so in the normal range every operation rounds as the plain one.
use libm::{fabs, fmax, frexp, scalbn};
use num_complex::Complex64;

/// `m · 2^e` (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct XComplex {
    m: Complex64,
    e: i32,
}

/// Exponents are kept inside this bound (far beyond any product of a few `f64` values), so
/// that sums of exponents cannot overflow an `i32`.
const E_MAX: i32 = 1 << 24;

impl XComplex {
    pub(crate) const ZERO: XComplex = XComplex {
        m: Complex64::new(0.0, 0.0),
        e: 0,
    };

    /// `m · 2^e`, normalised. `m` must be finite.
    #[inline]
    fn norm(m: Complex64, e: i32) -> XComplex {
        let big = fmax(fabs(m.re), fabs(m.im));
        if big == 0.0 {
            return XComplex::ZERO;
        }
        let (_, k) = frexp(big);
        XComplex {
            m: Complex64::new(scalbn(m.re, -k), scalbn(m.im, -k)),
            e: (e.saturating_add(k)).clamp(-E_MAX, E_MAX),
        }
    }

    /// A finite complex number.
    #[inline]
    pub(crate) fn new(z: Complex64) -> XComplex {
        XComplex::norm(z, 0)
    }

    /// A finite real number.
    #[inline]
    pub(crate) fn real(x: f64) -> XComplex {
        XComplex::new(Complex64::new(x, 0.0))
    }

    /// `j·x` for a finite real `x`.
    #[inline]
    pub(crate) fn imag(x: f64) -> XComplex {
        XComplex::new(Complex64::new(0.0, x))
    }

    /// Whether the value is zero.
    #[inline]
    pub(crate) fn is_zero(self) -> bool {
        self.m.re == 0.0 && self.m.im == 0.0
    }

    /// The value as a `Complex64`: components beyond `f64::MAX` are ±inf, tiny ones round
    /// to subnormals or zero.
    #[inline]
    pub(crate) fn get(self) -> Complex64 {
        Complex64::new(scalbn(self.m.re, self.e), scalbn(self.m.im, self.e))
    }

    #[inline]
    pub(crate) fn mul(self, o: XComplex) -> XComplex {
        XComplex::norm(self.m * o.m, self.e + o.e)
    }

    /// `self / o`; `o` must not be zero (the callers' operands are sums of positive
    /// conductances and susceptances, never zero).
    #[inline]
    pub(crate) fn div(self, o: XComplex) -> XComplex {
        // |o.m| is in [0.5, sqrt 2): the plain complex division cannot overflow.
        XComplex::norm(self.m / o.m, self.e - o.e)
    }

    /// `1 / self` (see [`XComplex::div`]).
    #[inline]
    pub(crate) fn inv(self) -> XComplex {
        XComplex::real(1.0).div(self)
    }

    #[inline]
    pub(crate) fn add(self, o: XComplex) -> XComplex {
        if self.is_zero() {
            return o;
        }
        if o.is_zero() {
            return self;
        }
        let e = self.e.max(o.e);
        // a shift beyond the f64 range leaves a zero: that term is below half an ulp
        let shift = |z: XComplex| {
            let d = (z.e - e).max(-2200);
            Complex64::new(scalbn(z.m.re, d), scalbn(z.m.im, d))
        };
        XComplex::norm(shift(self) + shift(o), e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(re: f64, im: f64) -> Complex64 {
        Complex64::new(re, im)
    }

    #[test]
    fn ordinary_values_round_as_plain_arithmetic() {
        let (a, b) = (c(3.5, -1.25), c(-0.75, 2e-3));
        let (xa, xb) = (XComplex::new(a), XComplex::new(b));
        assert_eq!(xa.get(), a);
        assert_eq!(xa.mul(xb).get(), a * b);
        assert_eq!(xa.div(xb).get(), a / b);
        assert_eq!(xa.add(xb).get(), a + b);
        assert_eq!(XComplex::ZERO.add(xb).get(), b);
    }

    #[test]
    fn intermediates_beyond_the_f64_range_give_representable_results() {
        // (1e200 · 1e200) / 1e300 = 1e100, though the product is 1e400
        let big = XComplex::real(1e200);
        let r = big.mul(big).div(XComplex::real(1e300)).get();
        assert!((r.re / 1e100 - 1.0).abs() < 1e-15, "{r}");
        // 1/(j·1e-200·1e-200) = -j·1e400, and 1/(1 + that) = j·1e-400 → 0 without NaN
        let tiny = XComplex::imag(1e-200).mul(XComplex::real(1e-200));
        let z = tiny.inv();
        assert!(z.get().im.is_infinite());
        let y = XComplex::real(1.0).add(z).inv().get();
        assert_eq!((y.re, y.im), (0.0, 0.0));
        // sums far apart keep the large term exactly
        let s = XComplex::real(1e300).add(XComplex::real(1e-300)).get();
        assert_eq!(s, c(1e300, 0.0));
        // subnormal input is normalised, not lost
        let sub = XComplex::real(5e-324).mul(XComplex::real(1e300)).get();
        assert!((sub.re / (5e-324 * 1e300) - 1.0).abs() < 1e-15);
    }
}
