//! One window, one bin, no allocation: what a microcontroller without a heap runs.
use super::frames::Sample;
use super::kernels;
use crate::error::{check, CoreError, Result};
use crate::phase::unit_phasor;
use num_complex::Complex64;

/// Phasor of one rectangular window by the Goertzel recursion.
///
/// `x` holds samples `start .. start + x.len()` of a stream (absolute indices), `f` and `fs`
/// are in Hz. Returns `(2 / N) · Σ_n x[n] · e^{-j 2π f (start + n) / fs}` with the same
/// convention as [`super::PhaseDetector`] (when `alloc` is on): a tone `A cos(2π f m/fs + φ)`
/// gives `A e^{jφ}` for an integer number of cycles.
pub fn goertzel_bin<S: Sample>(x: &[S], f: f64, fs: f64, start: u64) -> Result<Complex64> {
    check::positive_rule("fs", fs, "0 < fs < inf")?;
    if !(f.is_finite() && f > 0.0 && f < fs / 2.0) {
        return Err(CoreError::range("f", f, "0 < f < fs/2", 0.0, fs / 2.0));
    }
    if x.len() < 2 {
        return Err(CoreError::range(
            "x",
            x.len() as f64,
            "len(x) >= 2",
            2.0,
            f64::INFINITY,
        ));
    }
    if let Some(i) = x.iter().position(|v| !v.is_finite()) {
        return Err(CoreError::NotFinite {
            name: "x",
            index: i,
        });
    }
    let r = f / fs;
    let (c1, s1) = unit_phasor(r, 1);
    let mut st = [[0.0f64; 2]; 1];
    kernels::goertzel_interleaved::<S, 1>(2.0 * c1, &[], x, &mut st, &mut []);
    let n = x.len();
    let (cn, sn) = unit_phasor(r, (n - 1) as u64);
    let partial = Complex64::new(cn, -sn)
        * (Complex64::new(st[0][0], 0.0) - Complex64::new(c1, -s1) * st[0][1]);
    let (cs, ss) = unit_phasor(r, start);
    Ok(Complex64::new(cs, -ss) * partial * (2.0 / n as f64))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integer_cycles_give_exact_amplitude_and_phase() {
        let (fs, f, n) = (40_000.0, 1_000.0, 400usize);
        let x: alloc_free::Buf = alloc_free::tone(3.0, 0.7, f / fs, 1000, n);
        let z = goertzel_bin(&x.0[..n], f, fs, 1000).unwrap();
        assert!((z.norm() - 3.0).abs() < 1e-12, "{z}");
        assert!((z.arg() - 0.7).abs() < 1e-12, "{z}");
    }

    #[test]
    fn bad_arguments_are_named() {
        let x = [0.0f64; 8];
        assert_eq!(goertzel_bin(&x, 0.0, 1.0, 0).unwrap_err().parameter(), "f");
        assert_eq!(goertzel_bin(&x, 0.6, 1.0, 0).unwrap_err().parameter(), "f");
        assert_eq!(
            goertzel_bin(&x, 0.1, f64::NAN, 0).unwrap_err().parameter(),
            "fs"
        );
        assert_eq!(
            goertzel_bin(&x[..1], 0.1, 1.0, 0).unwrap_err().parameter(),
            "x"
        );
        let y = [0.0, f64::INFINITY, 0.0];
        assert_eq!(
            goertzel_bin(&y, 0.1, 1.0, 0).unwrap_err(),
            CoreError::NotFinite {
                name: "x",
                index: 1
            }
        );
    }

    /// Test signals without a heap.
    mod alloc_free {
        pub struct Buf(pub [f64; 1024]);
        pub fn tone(a: f64, phi: f64, r: f64, start: u64, n: usize) -> Buf {
            let mut b = [0.0; 1024];
            for (i, v) in b.iter_mut().enumerate().take(n) {
                let th =
                    core::f64::consts::TAU * crate::phase::frac_cycles(r, start + i as u64) + phi;
                *v = a * libm::cos(th);
            }
            Buf(b)
        }
    }
}
