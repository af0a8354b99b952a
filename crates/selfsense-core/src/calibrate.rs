//! Calibration maps: capacitance (or any sensed quantity) to displacement, strain or force.
//!
//! The fits are made offline (`selfsense.calibration`, Python); this module evaluates them on
//! the real-time path. Every map is `Copy`, lives in fixed-size arrays (no allocation, no
//! `alloc` feature needed) and evaluates in a handful of flops:
//!
//! * [`Polynomial`]: `y = sum_k p[k] * u^k`, `u = (x - centre) / scale`, Horner's rule,
//!   order up to [`MAX_ORDER`]. The scaling is kept explicit so that a fit made in a
//!   well-conditioned variable is evaluated in that same variable (raw SI capacitances are
//!   ~1e-10 F: a polynomial in them has coefficients spanning tens of decades).
//! * [`Exponential`]: `y = a + b * exp(c * u)`, same `u`; `centre = 0, scale = 1` is the
//!   form `d = a + b * e^(c*C)` of the seed paper's firmware.
//! * [`MonotoneCubic`]: a piecewise cubic Hermite curve through up to [`MAX_KNOTS`] knots,
//!   with Fritsch-Carlson (PCHIP) slopes from [`MonotoneCubic::from_points`] so that
//!   monotone knots give a monotone curve; linear extrapolation with the end slopes.
//!
//! A NaN input gives a NaN output (the caller decides what to hold); no input panics. A
//! finite input whose value is beyond the float64 range (huge coefficients, a steep
//! exponential) gives NaN too, never ±inf: [`CalibrationMap::eval`] marks it so, and the
//! array evaluations report it as [`CoreError::Overflow`] naming `x` and the element.
use crate::error::check;
use crate::error::{CoreError, Result};

/// Highest polynomial order [`Polynomial`] stores.
pub const MAX_ORDER: usize = 8;
/// Most knots [`MonotoneCubic`] stores.
pub const MAX_KNOTS: usize = 32;

fn finite(name: &'static str, v: &[f64]) -> Result<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(CoreError::NotFinite { name, index }),
        None => Ok(()),
    }
}

fn check_scaling(centre: f64, scale: f64) -> Result<()> {
    check::finite("centre", centre)?;
    check::positive_rule("scale", scale, "0 < scale < inf")?;
    Ok(())
}

/// Polynomial `y = sum_{k=0}^{order} coeffs[k] * u^k` with `u = (x - centre) / scale`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Polynomial {
    coeffs: [f64; MAX_ORDER + 1],
    order: usize,
    centre: f64,
    scale: f64,
}

impl Polynomial {
    /// From coefficients in increasing powers of `u` (1 to `MAX_ORDER + 1` of them).
    ///
    /// Errors: no coefficient or more than `MAX_ORDER + 1` (`Shape`), a non-finite
    /// coefficient (`NotFinite`), a non-finite `centre` or a `scale` that is not finite and
    /// positive (`OutOfRange`).
    pub fn new(coeffs: &[f64], centre: f64, scale: f64) -> Result<Self> {
        if coeffs.is_empty() || coeffs.len() > MAX_ORDER + 1 {
            return Err(CoreError::Shape {
                name: "coeffs",
                what: "coefficients (1 to MAX_ORDER + 1 = 9)",
                expected: MAX_ORDER + 1,
                got: coeffs.len(),
            });
        }
        finite("coeffs", coeffs)?;
        check_scaling(centre, scale)?;
        let mut c = [0.0; MAX_ORDER + 1];
        c[..coeffs.len()].copy_from_slice(coeffs);
        Ok(Self {
            coeffs: c,
            order: coeffs.len() - 1,
            centre,
            scale,
        })
    }

    /// Evaluate at `x` (Horner's rule in `u`).
    #[inline]
    pub fn eval(&self, x: f64) -> f64 {
        if x.is_nan() {
            return f64::NAN; // a constant polynomial would otherwise map NaN to a number
        }
        let u = (x - self.centre) / self.scale;
        let mut y = self.coeffs[self.order];
        let mut k = self.order;
        while k > 0 {
            k -= 1;
            y = y * u + self.coeffs[k];
        }
        y
    }

    /// The coefficients, increasing powers of `u`.
    pub fn coeffs(&self) -> &[f64] {
        &self.coeffs[..=self.order]
    }

    /// Polynomial order (number of coefficients minus one).
    pub fn order(&self) -> usize {
        self.order
    }

    /// Centre of the scaled variable, in input units.
    pub fn centre(&self) -> f64 {
        self.centre
    }

    /// Scale of the scaled variable, in input units.
    pub fn scale(&self) -> f64 {
        self.scale
    }
}

/// Exponential `y = a + b * exp(c * u)` with `u = (x - centre) / scale`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exponential {
    /// Offset, output units.
    pub a: f64,
    /// Amplitude, output units.
    pub b: f64,
    /// Rate per unit of `u`.
    pub c: f64,
    /// Centre of `u`, input units.
    pub centre: f64,
    /// Scale of `u`, input units.
    pub scale: f64,
}

impl Exponential {
    /// Checked constructor: every parameter finite, `scale > 0`.
    pub fn new(a: f64, b: f64, c: f64, centre: f64, scale: f64) -> Result<Self> {
        finite("a, b, c", &[a, b, c])?;
        check_scaling(centre, scale)?;
        Ok(Self {
            a,
            b,
            c,
            centre,
            scale,
        })
    }

    /// Evaluate at `x`.
    #[inline]
    pub fn eval(&self, x: f64) -> f64 {
        let u = (x - self.centre) / self.scale;
        self.a + self.b * libm::exp(self.c * u)
    }
}

/// Piecewise cubic Hermite curve through knots `(x[i], y[i])` with slopes `m[i]`.
///
/// Between knots `i` and `i+1`, with `h = x[i+1] - x[i]` and `t = (x - x[i]) / h`:
/// `y = h00(t) y[i] + h10(t) h m[i] + h01(t) y[i+1] + h11(t) h m[i+1]`, the cubic Hermite
/// basis. Left of `x[0]` and right of `x[n-1]` the curve continues as a straight line with
/// the end slope.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MonotoneCubic {
    x: [f64; MAX_KNOTS],
    y: [f64; MAX_KNOTS],
    m: [f64; MAX_KNOTS],
    n: usize,
}

fn sign(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

impl MonotoneCubic {
    fn check_knots(x: &[f64], y: &[f64]) -> Result<()> {
        if x.len() < 2 || x.len() > MAX_KNOTS {
            return Err(CoreError::Shape {
                name: "x",
                what: "knots (2 to MAX_KNOTS = 32)",
                expected: MAX_KNOTS,
                got: x.len(),
            });
        }
        if y.len() != x.len() {
            return Err(CoreError::Shape {
                name: "y",
                what: "values (one per knot)",
                expected: x.len(),
                got: y.len(),
            });
        }
        finite("x", x)?;
        finite("y", y)?;
        for i in 1..x.len() {
            if x[i] <= x[i - 1] {
                return Err(CoreError::range(
                    "x",
                    x[i],
                    "knots strictly increasing: x[i] > x[i-1]",
                    x[i - 1],
                    f64::INFINITY,
                ));
            }
        }
        Ok(())
    }

    /// From knots and explicit slopes (Hermite data; monotone only if the slopes make it so).
    pub fn new(x: &[f64], y: &[f64], m: &[f64]) -> Result<Self> {
        Self::check_knots(x, y)?;
        if m.len() != x.len() {
            return Err(CoreError::Shape {
                name: "slopes",
                what: "slopes (one per knot)",
                expected: x.len(),
                got: m.len(),
            });
        }
        finite("slopes", m)?;
        let mut s = Self {
            x: [0.0; MAX_KNOTS],
            y: [0.0; MAX_KNOTS],
            m: [0.0; MAX_KNOTS],
            n: x.len(),
        };
        s.x[..x.len()].copy_from_slice(x);
        s.y[..x.len()].copy_from_slice(y);
        s.m[..x.len()].copy_from_slice(m);
        Ok(s)
    }

    /// From knots, with Fritsch-Carlson / PCHIP slopes (the same as SciPy's
    /// `PchipInterpolator`): monotone knots give a monotone curve, no overshoot.
    pub fn from_points(x: &[f64], y: &[f64]) -> Result<Self> {
        Self::check_knots(x, y)?;
        let n = x.len();
        let mut m = [0.0; MAX_KNOTS];
        let mut h = [0.0; MAX_KNOTS];
        let mut d = [0.0; MAX_KNOTS];
        for k in 0..n - 1 {
            h[k] = x[k + 1] - x[k];
            d[k] = (y[k + 1] - y[k]) / h[k];
        }
        if n == 2 {
            m[0] = d[0];
            m[1] = d[0];
        } else {
            for k in 1..n - 1 {
                if d[k - 1] * d[k] <= 0.0 {
                    m[k] = 0.0;
                } else {
                    let w1 = 2.0 * h[k] + h[k - 1];
                    let w2 = h[k] + 2.0 * h[k - 1];
                    m[k] = (w1 + w2) / (w1 / d[k - 1] + w2 / d[k]);
                }
            }
            m[0] = Self::end_slope(h[0], h[1], d[0], d[1]);
            m[n - 1] = Self::end_slope(h[n - 2], h[n - 3], d[n - 2], d[n - 3]);
        }
        // the caller gave no slopes: an overflowing one is the knots' fault
        if let Some(i) = m[..n].iter().position(|v| !v.is_finite()) {
            return Err(CoreError::range(
                "y",
                y[i],
                "finite PCHIP slopes (y[i+1] - y[i]) / (x[i+1] - x[i])",
                f64::MIN,
                f64::MAX,
            ));
        }
        Self::new(x, y, &m[..n])
    }

    /// Three-point end slope, shape preserving (SciPy's `_edge_case`).
    fn end_slope(h0: f64, h1: f64, d0: f64, d1: f64) -> f64 {
        let m = ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1);
        if sign(m) != sign(d0) {
            0.0
        } else if sign(d0) != sign(d1) && libm::fabs(m) > libm::fabs(3.0 * d0) {
            3.0 * d0
        } else {
            m
        }
    }

    /// Evaluate at `x` (binary search of the interval, then the Hermite cubic).
    #[inline]
    pub fn eval(&self, x: f64) -> f64 {
        let n = self.n;
        if x.is_nan() {
            return f64::NAN;
        }
        if x <= self.x[0] {
            return self.y[0] + self.m[0] * (x - self.x[0]);
        }
        if x >= self.x[n - 1] {
            return self.y[n - 1] + self.m[n - 1] * (x - self.x[n - 1]);
        }
        // invariant: x[lo] < x < x[hi]
        let (mut lo, mut hi) = (0usize, n - 1);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if self.x[mid] <= x {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let h = self.x[hi] - self.x[lo];
        let t = (x - self.x[lo]) / h;
        let t2 = t * t;
        let t3 = t2 * t;
        let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
        let h10 = t3 - 2.0 * t2 + t;
        let h01 = -2.0 * t3 + 3.0 * t2;
        let h11 = t3 - t2;
        h00 * self.y[lo] + h10 * h * self.m[lo] + h01 * self.y[hi] + h11 * h * self.m[hi]
    }

    /// Knot abscissae, input units.
    pub fn x(&self) -> &[f64] {
        &self.x[..self.n]
    }

    /// Knot values, output units.
    pub fn y(&self) -> &[f64] {
        &self.y[..self.n]
    }

    /// Knot slopes, output units per input unit.
    pub fn slopes(&self) -> &[f64] {
        &self.m[..self.n]
    }
}

/// One calibration map of any supported form.
///
/// The monotone form's fixed arrays make it the largest variant (~776 bytes); boxing it
/// would need `alloc`, and the map is built once and evaluated in place, so it stays inline.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum CalibrationMap {
    /// See [`Polynomial`].
    Polynomial(Polynomial),
    /// See [`Exponential`].
    Exponential(Exponential),
    /// See [`MonotoneCubic`].
    Monotone(MonotoneCubic),
}

impl CalibrationMap {
    /// Evaluate at one input: NaN for a NaN input, and NaN for a finite input whose value
    /// overflows (the forms' own `eval` would give ±inf or `inf − inf`); ±inf inputs give
    /// the form's limit.
    #[inline]
    pub fn eval(&self, x: f64) -> f64 {
        let y = match self {
            CalibrationMap::Polynomial(p) => p.eval(x),
            CalibrationMap::Exponential(e) => e.eval(x),
            CalibrationMap::Monotone(m) => m.eval(x),
        };
        if x.is_finite() && !y.is_finite() {
            f64::NAN
        } else {
            y
        }
    }

    /// [`CalibrationMap::eval`] with the overflow as an error.
    ///
    /// # Errors
    /// [`CoreError::Overflow`] naming `x` when `x` is finite and its value is not.
    pub fn try_eval(&self, x: f64) -> Result<f64> {
        let y = self.eval(x);
        if x.is_finite() && y.is_nan() {
            Err(CoreError::Overflow {
                name: "x",
                index: 0,
            })
        } else {
            Ok(y)
        }
    }

    /// The first element whose finite input gave NaN (an overflow), as an error.
    fn check_overflow(x: impl Iterator<Item = (f64, f64)>) -> Result<()> {
        for (index, (xi, yi)) in x.enumerate() {
            if xi.is_finite() && yi.is_nan() {
                return Err(CoreError::Overflow { name: "x", index });
            }
        }
        Ok(())
    }

    /// Evaluate element-wise: `out[i] = eval(x[i])` (every element is written).
    ///
    /// # Errors
    /// `Shape` if the lengths differ (nothing written); [`CoreError::Overflow`] naming `x`
    /// and the first element whose finite input overflowed (its output is NaN).
    pub fn eval_into(&self, x: &[f64], out: &mut [f64]) -> Result<()> {
        if x.len() != out.len() {
            return Err(CoreError::Shape {
                name: "out",
                what: "elements (one per input)",
                expected: x.len(),
                got: out.len(),
            });
        }
        match self {
            CalibrationMap::Polynomial(p) => x
                .iter()
                .zip(out.iter_mut())
                .for_each(|(&v, o)| *o = p.eval(v)),
            CalibrationMap::Exponential(e) => x
                .iter()
                .zip(out.iter_mut())
                .for_each(|(&v, o)| *o = e.eval(v)),
            CalibrationMap::Monotone(m) => x
                .iter()
                .zip(out.iter_mut())
                .for_each(|(&v, o)| *o = m.eval(v)),
        }
        for (&v, o) in x.iter().zip(out.iter_mut()) {
            if v.is_finite() && !o.is_finite() {
                *o = f64::NAN;
            }
        }
        Self::check_overflow(x.iter().copied().zip(out.iter().copied()))
    }

    /// Evaluate in place: `x[i] = eval(x[i])` (every element is written).
    ///
    /// # Errors
    /// [`CoreError::Overflow`] naming `x` and the first element whose finite input
    /// overflowed (it is NaN now).
    pub fn eval_in_place(&self, x: &mut [f64]) -> Result<()> {
        let mut first = None;
        for (i, v) in x.iter_mut().enumerate() {
            let y = self.eval(*v);
            if first.is_none() && v.is_finite() && y.is_nan() {
                first = Some(i);
            }
            *v = y;
        }
        match first {
            Some(index) => Err(CoreError::Overflow { name: "x", index }),
            None => Ok(()),
        }
    }
}

impl From<Polynomial> for CalibrationMap {
    fn from(p: Polynomial) -> Self {
        CalibrationMap::Polynomial(p)
    }
}

impl From<Exponential> for CalibrationMap {
    fn from(e: Exponential) -> Self {
        CalibrationMap::Exponential(e)
    }
}

impl From<MonotoneCubic> for CalibrationMap {
    fn from(m: MonotoneCubic) -> Self {
        CalibrationMap::Monotone(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polynomial_closed_form() {
        let p = Polynomial::new(&[1.0, 2.0, 3.0], 10.0, 2.0).unwrap();
        // u = (14 - 10)/2 = 2: 1 + 4 + 12 = 17
        assert_eq!(p.eval(14.0), 17.0);
        assert_eq!(p.order(), 2);
        let c = Polynomial::new(&[5.0], 0.0, 1.0).unwrap();
        assert_eq!(c.eval(123.0), 5.0);
        assert!(p.eval(f64::NAN).is_nan());
    }

    /// Fuzz finding (calibrate target): a constant polynomial mapped NaN to its constant,
    /// a number with no status behind it.
    #[test]
    fn nan_in_is_nan_out_for_every_map() {
        let maps: [CalibrationMap; 3] = [
            Polynomial::new(&[5e-324], 0.0, 1.0).unwrap().into(),
            Exponential::new(1.0, 2.0, 0.0, 0.0, 1.0).unwrap().into(),
            MonotoneCubic::from_points(&[0.0, 1.0], &[2.0, 2.0])
                .unwrap()
                .into(),
        ];
        for m in maps {
            assert!(m.eval(f64::NAN).is_nan(), "{m:?}");
            let mut out = [0.0; 2];
            m.eval_into(&[f64::NAN, 0.5], &mut out).unwrap();
            assert!(out[0].is_nan() && out[1].is_finite());
        }
    }

    /// Hostile-input finding (tests/test_hostile.py): knots whose PCHIP slopes overflow
    /// were refused naming `slopes`, a parameter `from_points` does not take.
    #[test]
    fn overflowing_pchip_slopes_name_the_knots() {
        let e =
            MonotoneCubic::from_points(&[-f64::MAX, 3e-10, 6e-10], &[0.0, 1.0, 2.0]).unwrap_err();
        assert_eq!(e.parameter(), "y");
        let e = MonotoneCubic::from_points(&[1e-10, 3e-10, 6e-10], &[0.0, 1e300, 2.0]).unwrap_err();
        assert_eq!(e.parameter(), "y");
    }

    /// Maps with huge coefficients (1e300) or a steep exponential
    /// overflowed to ±inf (or inf − inf = NaN) for finite inputs, with nothing to say so.
    /// The value is NaN and the array evaluations name `x` and the first such element.
    #[test]
    fn overflowing_values_are_nan_and_named() {
        let maps: [CalibrationMap; 3] = [
            Polynomial::new(&[0.0, 1e300, 1e300], 0.0, 1.0)
                .unwrap()
                .into(),
            Exponential::new(0.0, 1e300, 1.0, 0.0, 1.0).unwrap().into(),
            MonotoneCubic::new(&[0.0, 1.0], &[0.0, 1e300], &[1e300, 1e300])
                .unwrap()
                .into(),
        ];
        for m in maps {
            assert!(m.eval(1e-3).is_finite(), "{m:?}");
            assert!(m.eval(1e10).is_nan(), "{m:?}: {}", m.eval(1e10));
            assert_eq!(
                m.try_eval(1e10),
                Err(CoreError::Overflow {
                    name: "x",
                    index: 0
                })
            );
            assert_eq!(m.try_eval(1e-3), Ok(m.eval(1e-3)));
            let x = [1e-3, 1e10, 2e10];
            let mut out = [0.0; 3];
            let e = m.eval_into(&x, &mut out).unwrap_err();
            assert_eq!(
                e,
                CoreError::Overflow {
                    name: "x",
                    index: 1
                }
            );
            assert!(out[0] == m.eval(1e-3) && out[1].is_nan() && out[2].is_nan());
            let mut inplace = x;
            assert_eq!(m.eval_in_place(&mut inplace), Err(e));
            assert!(inplace[0] == out[0] && inplace[1].is_nan());
            assert!(format!("{e}").contains("x: element 1"), "{e}");
        }
        // a huge coefficient alone is no error: the value 1e300 is representable
        let p: CalibrationMap = Polynomial::new(&[1e300], 0.0, 1.0).unwrap().into();
        assert_eq!(p.try_eval(5.0), Ok(1e300));
    }

    #[test]
    fn polynomial_rejects_bad_input() {
        assert!(matches!(
            Polynomial::new(&[], 0.0, 1.0),
            Err(CoreError::Shape { .. })
        ));
        assert!(matches!(
            Polynomial::new(&[0.0; 10], 0.0, 1.0),
            Err(CoreError::Shape { .. })
        ));
        assert!(matches!(
            Polynomial::new(&[1.0, f64::NAN], 0.0, 1.0),
            Err(CoreError::NotFinite { index: 1, .. })
        ));
        assert!(matches!(
            Polynomial::new(&[1.0], 0.0, 0.0),
            Err(CoreError::OutOfRange { name: "scale", .. })
        ));
        assert!(matches!(
            Polynomial::new(&[1.0], f64::INFINITY, 1.0),
            Err(CoreError::OutOfRange { name: "centre", .. })
        ));
    }

    #[test]
    fn exponential_closed_form() {
        let e = Exponential::new(1.0, 2.0, 0.5, 0.0, 1.0).unwrap();
        assert!((e.eval(2.0) - (1.0 + 2.0 * libm::exp(1.0))).abs() < 1e-15);
        assert!(Exponential::new(1.0, 2.0, f64::NAN, 0.0, 1.0).is_err());
    }

    #[test]
    fn monotone_interpolates_and_is_monotone() {
        let x = [0.0, 1.0, 2.0, 4.0, 5.0];
        let y = [0.0, 0.1, 0.15, 3.0, 3.0];
        let m = MonotoneCubic::from_points(&x, &y).unwrap();
        for i in 0..x.len() {
            assert!((m.eval(x[i]) - y[i]).abs() < 1e-12);
        }
        let mut prev = m.eval(-1.0);
        let mut v = -1.0;
        while v < 6.0 {
            v += 0.01;
            let now = m.eval(v);
            assert!(now >= prev - 1e-12, "not monotone at {v}");
            prev = now;
        }
        assert!(m.eval(f64::NAN).is_nan());
    }

    #[test]
    fn monotone_rejects_bad_knots() {
        assert!(MonotoneCubic::from_points(&[0.0], &[1.0]).is_err());
        assert!(MonotoneCubic::from_points(&[0.0, 0.0], &[1.0, 2.0]).is_err());
        assert!(MonotoneCubic::from_points(&[0.0, 1.0], &[1.0]).is_err());
        assert!(MonotoneCubic::from_points(&[0.0; 33], &[1.0; 33]).is_err());
        assert!(MonotoneCubic::new(&[0.0, 1.0], &[1.0, 2.0], &[f64::INFINITY, 0.0]).is_err());
    }

    #[test]
    fn map_eval_into() {
        let map: CalibrationMap = Polynomial::new(&[0.0, 1.0], 0.0, 1.0).unwrap().into();
        let mut out = [0.0; 3];
        map.eval_into(&[1.0, 2.0, 3.0], &mut out).unwrap();
        assert_eq!(out, [1.0, 2.0, 3.0]);
        assert!(map.eval_into(&[1.0], &mut out).is_err());
    }
}
