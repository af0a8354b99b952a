//! Drift-free reference phase.
//!
//! The reference oscillator of a demodulator must not accumulate rounding error over a
//! stream of hours (1 MHz × 3600 s = 3.6e9 samples). Every reference phase here is computed
//! from the *absolute* sample index `s` as `frac(r · s)` cycles, with `r = f / fs`, using an
//! error-free product (Dekker's two-product), so the phase error stays at the level of one
//! rounding of the result (≈ 1e-16 cycles) whatever `s` is, up to `s = 2^64 - 1`.

/// Veltkamp split of `a` into a high part with 26 significant bits and an exact remainder.
#[inline]
fn split(a: f64) -> (f64, f64) {
    const FACTOR: f64 = 134_217_729.0; // 2^27 + 1
    let c = FACTOR * a;
    let hi = c - (c - a);
    (hi, a - hi)
}

/// Error-free product: `a · b = p + e` exactly (barring overflow), without FMA.
#[inline]
fn two_prod(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    let (ah, al) = split(a);
    let (bh, bl) = split(b);
    let e = ((ah * bh - p) + ah * bl + al * bh) + al * bl;
    (p, e)
}

#[inline]
fn frac(x: f64) -> f64 {
    x - libm::floor(x)
}

/// Fractional part of `r · s`, in `[0, 1)`, accurate to a few ulps of 1 for any `s`.
///
/// `r` is the normalised frequency `f / fs` (cycles per sample). The product is formed
/// exactly from two 32-bit halves of `s` (each exact in `f64`), so no precision is lost
/// however large the sample index grows.
#[inline]
pub fn frac_cycles(r: f64, s: u64) -> f64 {
    let hi = ((s >> 32) << 32) as f64; // exact: a multiple of 2^32 below 2^64
    let lo = (s & 0xFFFF_FFFF) as f64; // exact
    let (p1, e1) = two_prod(r, hi);
    let (p2, e2) = two_prod(r, lo);
    let t = frac(p1) + frac(p2) + frac(e1) + frac(e2);
    let f = frac(t);
    // `frac` of a value just below an integer can round up to exactly 1.0.
    if f >= 1.0 {
        0.0
    } else {
        f
    }
}

/// `(cos, sin)` of `2π · frac(r · s)`: the reference phasor at absolute sample `s`.
#[inline]
pub fn unit_phasor(r: f64, s: u64) -> (f64, f64) {
    let theta = core::f64::consts::TAU * frac_cycles(r, s);
    (libm::cos(theta), libm::sin(theta))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_prod_is_exact_on_representable_cases() {
        let (p, e) = two_prod(0.1, 3.0);
        // 0.1 * 3 is not exactly 0.3; p + e recovers the exact product.
        assert_eq!(p, 0.30000000000000004);
        assert!(e != 0.0 && e.abs() < 1e-16);
    }

    #[test]
    fn frac_cycles_matches_integer_arithmetic() {
        // r = 1/64 is exact in binary, so frac(r s) = (s mod 64) / 64 exactly.
        let r = 1.0 / 64.0;
        for &s in &[
            0u64,
            1,
            63,
            64,
            65,
            1 << 40,
            (1 << 40) + 17,
            u64::MAX - 3,
            3_600_000_000_000,
        ] {
            let want = (s % 64) as f64 / 64.0;
            assert_eq!(frac_cycles(r, s), want, "s = {s}");
        }
    }

    #[test]
    fn frac_cycles_is_accurate_for_inexact_ratios() {
        // r = 0.01 is not exact in binary; compare with 128-bit integer arithmetic on the
        // exact binary value of r = m / 2^k.
        let r = 0.01f64;
        let bits = r.to_bits();
        let exp = ((bits >> 52) & 0x7ff) as i32 - 1075;
        let mant = (bits & ((1u64 << 52) - 1)) | (1u64 << 52);
        let shift = (-exp) as u32; // r = mant / 2^shift
        for &s in &[
            1u64,
            1_000_000_007,
            3_600_000_000_000,
            1 << 50,
            u64::MAX / 3,
        ] {
            let prod = (mant as u128) * (s as u128);
            let frac_num = prod & ((1u128 << shift) - 1);
            let want = frac_num as f64 / (1u128 << shift) as f64;
            let got = frac_cycles(r, s);
            let d = (got - want).abs().min(1.0 - (got - want).abs());
            assert!(d < 1e-15, "s = {s}: got {got}, want {want}");
        }
    }
}
