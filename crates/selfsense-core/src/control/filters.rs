//! Small IIR filters for the control loop. SI units: Hz and seconds.
use crate::error::{check, CoreError, Result};
use crate::state::{finite, invalid, BiquadState, Fingerprint, LowPass1State};
use core::f64::consts::PI;

fn check_dt(dt: f64) -> Result<()> {
    if dt.is_finite() && dt > 0.0 {
        Ok(())
    } else {
        Err(CoreError::range(
            "dt",
            dt,
            "0 < dt < inf",
            0.0,
            f64::INFINITY,
        ))
    }
}

/// First-order low-pass `H(s) = 1 / (1 + s/(2π fc))`, discretised step-invariantly:
/// `y[k] = y[k-1] + α (x[k] − y[k-1])`, `α = 1 − exp(−2π fc dt)`.
///
/// The first sample initialises the output (no start-up transient from zero) unless the
/// filter was given an initial value. Non-finite inputs are skipped: the output holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowPass1 {
    cutoff: f64,
    dt: f64,
    alpha: f64,
    y: f64,
    primed: bool,
}

impl LowPass1 {
    /// Corner `cutoff` Hz (> 0), fixed step `dt` s (> 0).
    pub fn new(cutoff: f64, dt: f64) -> Result<Self> {
        check::positive_rule("cutoff", cutoff, "0 < cutoff < inf")?;
        check_dt(dt)?;
        Ok(LowPass1 {
            cutoff,
            dt,
            alpha: Self::alpha_for(cutoff, dt),
            y: 0.0,
            primed: false,
        })
    }

    #[inline]
    fn alpha_for(cutoff: f64, dt: f64) -> f64 {
        -libm::expm1(-2.0 * PI * cutoff * dt)
    }

    /// Corner frequency, Hz.
    pub fn cutoff(&self) -> f64 {
        self.cutoff
    }

    /// Current output.
    pub fn value(&self) -> f64 {
        self.y
    }

    /// Start from `y` instead of from the first sample.
    pub fn set_value(&mut self, y: f64) {
        self.y = y;
        self.primed = y.is_finite();
    }

    /// Forget the state; the next sample initialises the output.
    pub fn reset(&mut self) {
        self.y = 0.0;
        self.primed = false;
    }

    /// One step with the fixed `dt`.
    #[inline]
    pub fn step(&mut self, x: f64) -> f64 {
        self.advance(x, self.alpha)
    }

    /// One step of length `dt` s (a non-finite or non-positive `dt` holds the output).
    #[inline]
    pub fn step_dt(&mut self, x: f64, dt: f64) -> f64 {
        if !(dt.is_finite() && dt > 0.0) {
            return self.y;
        }
        let a = if dt == self.dt {
            self.alpha
        } else {
            Self::alpha_for(self.cutoff, dt)
        };
        self.advance(x, a)
    }

    #[inline]
    fn advance(&mut self, x: f64, alpha: f64) -> f64 {
        if !x.is_finite() {
            return self.y;
        }
        if !self.primed {
            self.y = x;
            self.primed = true;
        } else {
            let y = self.y + alpha * (x - self.y);
            // x − y overflows for inputs of opposite sign near f64::MAX; the convex form
            // cannot (and gives the same value wherever the short form is finite)
            self.y = if y.is_finite() {
                y
            } else {
                alpha * x + (1.0 - alpha) * self.y
            };
        }
        self.y
    }

    /// Filter a block in place (fixed `dt`).
    pub fn process(&mut self, x: &mut [f64]) {
        for v in x.iter_mut() {
            *v = self.step(*v);
        }
    }
}

/// A biquad `H(z) = (b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²)` in transposed direct
/// form II, with the RBJ cookbook designs (bilinear transform, prewarped at `f0`).
///
/// As in [`LowPass1`], a non-finite input (or one whose result overflows) is skipped: the
/// last output is returned and the state is left as it was, so one bad sample cannot
/// turn the filter's state into NaN for good.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
    s: [f64; 2],
    /// Last output (returned for a skipped input).
    y: f64,
}

impl Biquad {
    /// From normalised coefficients (`a0 = 1`); rejects non-finite coefficients and
    /// unstable poles.
    pub fn from_coefficients(b: [f64; 3], a: [f64; 2]) -> Result<Self> {
        for (i, v) in b.iter().chain(a.iter()).enumerate() {
            if !v.is_finite() {
                return Err(CoreError::NotFinite {
                    name: "coefficients",
                    index: i,
                });
            }
        }
        // Stability triangle for 1 + a1 z^-1 + a2 z^-2.
        if !(a[1].abs() < 1.0 && a[0].abs() < 1.0 + a[1]) {
            return Err(CoreError::range(
                "a",
                a[1],
                "poles inside the unit circle",
                -1.0,
                1.0,
            ));
        }
        Ok(Biquad {
            b,
            a,
            s: [0.0; 2],
            y: 0.0,
        })
    }

    fn design(kind: u8, f0: f64, q: f64, fs: f64) -> Result<Self> {
        check::positive_rule("fs", fs, "0 < fs < inf")?;
        if !(f0.is_finite() && f0 > 0.0 && f0 < fs / 2.0) {
            return Err(CoreError::range("f0", f0, "0 < f0 < fs/2", 0.0, fs / 2.0));
        }
        check::positive_rule("q", q, "0 < q < inf")?;
        let w0 = 2.0 * PI * f0 / fs;
        let (cw, sw) = (libm::cos(w0), libm::sin(w0));
        let alpha = sw / (2.0 * q);
        let a0 = 1.0 + alpha;
        let b = match kind {
            0 => [(1.0 - cw) / 2.0, 1.0 - cw, (1.0 - cw) / 2.0], // low-pass
            1 => [(1.0 + cw) / 2.0, -(1.0 + cw), (1.0 + cw) / 2.0], // high-pass
            2 => [alpha, 0.0, -alpha],                           // band-pass, 0 dB peak
            _ => [1.0, -2.0 * cw, 1.0],                          // notch
        };
        // f0/fs or 1/q below float64 resolution puts the poles on the unit circle: name
        // the design parameter, not the coefficient `a` the caller never gave
        Self::from_coefficients(
            [b[0] / a0, b[1] / a0, b[2] / a0],
            [-2.0 * cw / a0, (1.0 - alpha) / a0],
        )
        .map_err(|_| {
            CoreError::range(
                "f0",
                f0,
                "poles inside the unit circle: f0/fs and 1/(2q) not below float64 resolution",
                0.0,
                fs / 2.0,
            )
        })
    }

    /// Low-pass at `f0` Hz with quality factor `q` (1/√2: Butterworth), sample rate `fs` Hz.
    pub fn lowpass(f0: f64, q: f64, fs: f64) -> Result<Self> {
        Self::design(0, f0, q, fs)
    }

    /// High-pass at `f0` Hz (e.g. to remove the HV-coupled low-frequency current before
    /// demodulation).
    pub fn highpass(f0: f64, q: f64, fs: f64) -> Result<Self> {
        Self::design(1, f0, q, fs)
    }

    /// Band-pass (0 dB peak gain) centred on `f0` Hz.
    pub fn bandpass(f0: f64, q: f64, fs: f64) -> Result<Self> {
        Self::design(2, f0, q, fs)
    }

    /// Notch at `f0` Hz.
    pub fn notch(f0: f64, q: f64, fs: f64) -> Result<Self> {
        Self::design(3, f0, q, fs)
    }

    /// Coefficients `(b, a)` with `a0 = 1` implied.
    pub fn coefficients(&self) -> ([f64; 3], [f64; 2]) {
        (self.b, self.a)
    }

    /// Zero the state.
    pub fn reset(&mut self) {
        self.s = [0.0; 2];
        self.y = 0.0;
    }

    /// One sample (a non-finite input or result returns the last output, state kept).
    #[inline]
    pub fn step(&mut self, x: f64) -> f64 {
        let y = self.b[0] * x + self.s[0];
        let s0 = self.b[1] * x - self.a[0] * y + self.s[1];
        let s1 = self.b[2] * x - self.a[1] * y;
        if y.is_finite() && s0.is_finite() && s1.is_finite() {
            self.s = [s0, s1];
            self.y = y;
            y
        } else {
            self.y
        }
    }

    /// Filter a block in place.
    pub fn process(&mut self, x: &mut [f64]) {
        for v in x.iter_mut() {
            *v = self.step(*v);
        }
    }
}

/// Checkpoints ([`crate::state`]).
impl LowPass1 {
    /// The fixed step, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Fingerprint of the cutoff and step.
    pub fn fingerprint(&self) -> u64 {
        Fingerprint::new()
            .tag("LowPass1")
            .f64(self.cutoff)
            .f64(self.dt)
            .finish()
    }

    /// A snapshot of the filter's state.
    pub fn state(&self) -> LowPass1State {
        LowPass1State {
            fingerprint: self.fingerprint(),
            y: self.y,
            primed: self.primed,
        }
    }

    /// Check that `s` can be restored into this filter (see [`LowPass1::restore`]).
    pub fn check_state(&self, s: &LowPass1State) -> Result<()> {
        if s.fingerprint != self.fingerprint() {
            return Err(invalid(
                "it was taken from a LowPass1 with another cutoff or dt",
            ));
        }
        finite(s.y, "the filter output is NaN or infinite")
    }

    /// Resume from a snapshot taken by [`LowPass1::state`] (bit-identical continuation).
    /// On error nothing changes.
    pub fn restore(&mut self, s: &LowPass1State) -> Result<()> {
        self.check_state(s)?;
        self.y = s.y;
        self.primed = s.primed;
        Ok(())
    }
}

/// Checkpoints ([`crate::state`]).
impl Biquad {
    /// Fingerprint of the coefficients.
    pub fn fingerprint(&self) -> u64 {
        Fingerprint::new()
            .tag("Biquad")
            .f64s(&self.b)
            .f64s(&self.a)
            .finish()
    }

    /// A snapshot of the two delay registers.
    pub fn state(&self) -> BiquadState {
        BiquadState {
            fingerprint: self.fingerprint(),
            s: self.s,
        }
    }

    /// Resume from a snapshot taken by [`Biquad::state`] of a biquad with the same
    /// coefficients (bit-identical continuation). On error nothing changes.
    pub fn restore(&mut self, s: &BiquadState) -> Result<()> {
        if s.fingerprint != self.fingerprint() {
            return Err(invalid(
                "it was taken from a Biquad with other coefficients",
            ));
        }
        finite(s.s[0], "a biquad register is NaN or infinite")?;
        finite(s.s[1], "a biquad register is NaN or infinite")?;
        self.s = s.s;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hostile-input finding (tests/test_hostile.py): `Biquad::lowpass(5e-324, 0.7, 1e3)`
    /// failed naming the coefficient `a`, which the caller never gave.
    #[test]
    fn unrepresentable_design_names_f0() {
        for (f0, q) in [(5e-324, 0.7), (1e-300, 0.7), (100.0, 1e300)] {
            let e = Biquad::lowpass(f0, q, 1e3).unwrap_err();
            assert_eq!(e.parameter(), "f0", "{f0} {q}");
        }
    }

    /// Hostile-input finding (control target, tests/test_hostile.py): one NaN sample made
    /// a biquad's state NaN, and every later output NaN.
    #[test]
    fn biquad_skips_a_nan_sample_and_keeps_its_state() {
        let mut f = Biquad::lowpass(1e3, core::f64::consts::FRAC_1_SQRT_2, 40e3).unwrap();
        let mut g = f;
        let y1 = f.step(1.0);
        g.step(1.0);
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(f.step(bad), y1, "{bad}");
        }
        assert_eq!(f, g, "a skipped sample changed the state");
        assert_eq!(f.step(0.5), g.step(0.5));
    }

    /// Fuzz finding (control target): finite inputs near ±f64::MAX made `x − y` overflow;
    /// with a tiny α the state became 0·inf = NaN and stayed NaN for good.
    #[test]
    fn lowpass_survives_inputs_near_the_float_limits() {
        for (fc, dt) in [(1.0, 1e-300), (1.0, 1.0), (1e3, 1e3)] {
            let mut f = LowPass1::new(fc, dt).unwrap();
            f.step(-f64::MAX);
            let y = f.step(f64::MAX);
            assert!(y.is_finite(), "fc {fc} dt {dt}: {y}");
            assert!(f.step(0.0).is_finite());
        }
    }

    #[test]
    fn lowpass1_step_response_is_exponential() {
        let (fc, dt) = (5.0, 1.0 / 90.0);
        let mut f = LowPass1::new(fc, dt).unwrap();
        f.set_value(0.0);
        let mut y = 0.0;
        for k in 1..=20 {
            y = f.step(1.0);
            let want = 1.0 - libm::exp(-2.0 * PI * fc * dt * k as f64);
            assert!((y - want).abs() < 1e-14, "k={k}: {y} vs {want}");
        }
        assert!(y < 1.0);
        // NaN holds
        assert_eq!(f.step(f64::NAN), y);
    }

    #[test]
    fn lowpass1_first_sample_primes_and_variable_dt_matches_fixed() {
        let mut a = LowPass1::new(5.0, 0.01).unwrap();
        let mut b = LowPass1::new(5.0, 0.02).unwrap();
        assert_eq!(a.step(3.0), 3.0);
        b.step(3.0);
        a.step_dt(1.0, 0.01);
        a.step_dt(1.0, 0.01);
        let yb = b.step(1.0);
        assert!((a.value() - yb).abs() < 1e-14); // two steps of dt = one of 2 dt
        assert!(LowPass1::new(0.0, 0.01).is_err());
        assert_eq!(LowPass1::new(5.0, -1.0).unwrap_err().parameter(), "dt");
    }

    #[test]
    fn biquad_designs_have_the_right_gains() {
        let fs = 40_000.0;
        let gain = |bq: &Biquad, f: f64| {
            let (b, a) = bq.coefficients();
            let w = 2.0 * PI * f / fs;
            let z1 = num_complex::Complex64::from_polar(1.0, -w);
            let z2 = z1 * z1;
            ((b[0] + b[1] * z1 + b[2] * z2) / (1.0 + a[0] * z1 + a[1] * z2)).norm()
        };
        let lp = Biquad::lowpass(1000.0, core::f64::consts::FRAC_1_SQRT_2, fs).unwrap();
        assert!((gain(&lp, 0.0) - 1.0).abs() < 1e-12);
        assert!((gain(&lp, 1000.0) - core::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
        let hp = Biquad::highpass(50.0, core::f64::consts::FRAC_1_SQRT_2, fs).unwrap();
        assert!(gain(&hp, 0.0) < 1e-12 && (gain(&hp, 10_000.0) - 1.0).abs() < 1e-3);
        let n = Biquad::notch(1000.0, 5.0, fs).unwrap();
        assert!(gain(&n, 1000.0) < 1e-12);
        let bp = Biquad::bandpass(1000.0, 5.0, fs).unwrap();
        assert!((gain(&bp, 1000.0) - 1.0).abs() < 1e-12);
        assert_eq!(
            Biquad::lowpass(30_000.0, 0.7, fs).unwrap_err().parameter(),
            "f0"
        );
        assert!(Biquad::from_coefficients([1.0, 0.0, 0.0], [0.0, 1.5]).is_err());
    }

    #[test]
    fn biquad_dc_step_settles_to_dc_gain() {
        let mut lp = Biquad::lowpass(100.0, core::f64::consts::FRAC_1_SQRT_2, 10_000.0).unwrap();
        let mut y = 0.0;
        for _ in 0..5000 {
            y = lp.step(2.0);
        }
        assert!((y - 2.0).abs() < 1e-9);
    }
}
