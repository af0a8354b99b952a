//! Window functions for the demodulator.
//!
//! All windows are the *periodic* ("DFT-even") forms, as `scipy.signal.get_window(name, n)`
//! returns them by default: the symmetric window of length `n + 1` with its last point
//! dropped. With an integer number of sensing cycles in the window this keeps the exact
//! nulls of the window's spectrum on the other DFT bins.
use crate::error::{CoreError, Result};
use core::f64::consts::PI;

/// A window function, by name.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WindowKind {
    /// Rectangular (no weighting): narrowest main lobe, highest leakage (-13 dB sidelobes).
    Rectangular,
    /// Hann (raised cosine): -31 dB sidelobes falling at 18 dB/octave; the lock-in default.
    Hann,
    /// Hamming: -43 dB first sidelobe, slow fall-off.
    Hamming,
    /// Blackman (3-term, 0.42/0.5/0.08): -58 dB sidelobes.
    Blackman,
    /// Blackman-Harris (4-term): -92 dB sidelobes.
    BlackmanHarris,
    /// Flat-top (scipy's 5-term): amplitude error < 0.01 dB for off-bin tones.
    FlatTop,
    /// Kaiser with shape parameter `beta` (≥ 0).
    Kaiser(f64),
}

impl WindowKind {
    /// Check the window's own parameter.
    pub fn validate(&self) -> Result<()> {
        if let WindowKind::Kaiser(beta) = *self {
            if !(beta.is_finite() && (0.0..=100.0).contains(&beta)) {
                return Err(CoreError::range(
                    "beta",
                    beta,
                    "0 <= beta <= 100",
                    0.0,
                    100.0,
                ));
            }
        }
        Ok(())
    }

    /// Weight of sample `i` of a window of length `n` (`0 <= i < n`, `n >= 1`).
    pub fn weight(&self, i: usize, n: usize) -> f64 {
        let m = n as f64; // periodic form: symmetric window of length n + 1
        let x = i as f64;
        let cosine = |a: &[f64]| -> f64 {
            let mut w = 0.0;
            for (k, ak) in a.iter().enumerate() {
                let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
                w += sign * ak * libm::cos(2.0 * PI * k as f64 * x / m);
            }
            w
        };
        match *self {
            WindowKind::Rectangular => 1.0,
            WindowKind::Hann => cosine(&[0.5, 0.5]),
            WindowKind::Hamming => cosine(&[0.54, 0.46]),
            WindowKind::Blackman => cosine(&[0.42, 0.50, 0.08]),
            WindowKind::BlackmanHarris => cosine(&[0.35875, 0.48829, 0.14128, 0.01168]),
            WindowKind::FlatTop => cosine(&[
                0.215_578_95,
                0.416_631_58,
                0.277_263_158,
                0.083_578_947,
                0.006_947_368,
            ]),
            WindowKind::Kaiser(beta) => {
                // symmetric Kaiser of length n + 1, i.e. alpha = n / 2
                let alpha = m / 2.0;
                let t = (x - alpha) / alpha;
                bessel_i0(beta * libm::sqrt((1.0 - t * t).max(0.0))) / bessel_i0(beta)
            }
        }
    }
}

/// Modified Bessel function of the first kind, order 0 (power series; converges for all
/// arguments used by Kaiser windows, |x| <= 100, to full double precision).
pub fn bessel_i0(x: f64) -> f64 {
    let q = x * x / 4.0;
    let mut term = 1.0;
    let mut sum = 1.0;
    let mut k = 1.0;
    while term > 1e-17 * sum {
        term *= q / (k * k);
        sum += term;
        k += 1.0;
        if k > 500.0 {
            break;
        }
    }
    sum
}

/// Parse a parameterless window by name (ASCII case and `-`/`_` ignored): `"rect"`
/// (aliases `"rectangular"`, `"boxcar"`), `"hann"` (`"hanning"`), `"hamming"`,
/// `"blackman"`, `"blackmanharris"` (`"blackman_harris"`), `"flattop"` (`"flat_top"`).
/// The Kaiser window takes its `beta` and is built as [`WindowKind::Kaiser`].
impl core::str::FromStr for WindowKind {
    type Err = crate::error::UnknownOption;

    fn from_str(s: &str) -> core::result::Result<Self, Self::Err> {
        use crate::error::option_eq as is;
        let names: [(&[&str], WindowKind); 6] = [
            (&["rect", "rectangular", "boxcar"], WindowKind::Rectangular),
            (&["hann", "hanning"], WindowKind::Hann),
            (&["hamming"], WindowKind::Hamming),
            (&["blackman"], WindowKind::Blackman),
            (
                &["blackmanharris", "blackman_harris"],
                WindowKind::BlackmanHarris,
            ),
            (&["flattop", "flat_top"], WindowKind::FlatTop),
        ];
        names
            .iter()
            .find(|(spellings, _)| spellings.iter().any(|n| is(s, n)))
            .map(|&(_, k)| k)
            .ok_or(crate::error::UnknownOption {
                name: "window",
                allowed: "one of 'rect', 'hann', 'hamming', 'blackman', 'blackmanharris', 'flattop', ('kaiser', beta) or an array of weights",
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hann_endpoints_and_symmetry() {
        let n = 8;
        assert_eq!(WindowKind::Hann.weight(0, n), 0.0);
        assert!((WindowKind::Hann.weight(4, n) - 1.0).abs() < 1e-15);
        for i in 1..n {
            let a = WindowKind::Hann.weight(i, n);
            let b = WindowKind::Hann.weight(n - i, n);
            assert!((a - b).abs() < 1e-15);
        }
    }

    #[test]
    fn bessel_i0_known_values() {
        // Abramowitz & Stegun table 9.8
        assert!((bessel_i0(0.0) - 1.0).abs() < 1e-16);
        assert!((bessel_i0(1.0) - 1.266_065_877_752_008_4).abs() < 1e-15);
        assert!((bessel_i0(10.0) - 2_815.716_628_466_254).abs() < 1e-9);
    }

    #[test]
    fn kaiser_rejects_bad_beta() {
        assert!(WindowKind::Kaiser(-1.0).validate().is_err());
        assert!(WindowKind::Kaiser(f64::NAN).validate().is_err());
        assert!(WindowKind::Kaiser(8.6).validate().is_ok());
    }
}
