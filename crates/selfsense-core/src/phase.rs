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

/// The phase step `r = f / fs` as a fraction of a cycle in units of 2^-64:
/// `round(r · 2^64)`, exact for `2^-12 <= r < 1` (every tone above fs/4096: `r · 2^64` is
/// then an integer), otherwise within half a unit. The phase at sample `s` is
/// `step.wrapping_mul(s)` ([`turn_cos_sin_f32`]): exact modular arithmetic, so with an
/// exact step it is `frac(r · s)` exactly, and otherwise it drifts by at most `s · 2^-65`
/// cycles (3e-8 cycles after 10^12 samples, 11 days at 1 MHz).
pub fn phase_step(r: f64) -> u64 {
    let v = libm::round(r * 18_446_744_073_709_551_616.0); // 2^64
    if v >= 18_446_744_073_709_551_616.0 {
        u64::MAX
    } else if v > 0.0 {
        v as u64
    } else {
        0
    }
}

/// `(cos, sin)` of the phase `p · 2^-64` cycles, in `f32` arithmetic: the phase's top
/// three bits pick the octant, its next 24 bits the angle in the octant (in `[0, π/4)`,
/// reflected in odd octants), and odd and even Taylor polynomials to `a^11` and `a^10`
/// give its sine and cosine (truncation below 2e-9). Within 3e-7 of the exact values (the
/// 24-bit angle and `f32` rounding), in a score of `f32` operations on a single-precision
/// FPU: what the reduced-precision demodulators use for their phase reference, where
/// `f64` sine and cosine are thousands of instructions in software.
pub fn turn_cos_sin_f32(p: u64) -> (f32, f32) {
    const UNIT: f32 = core::f32::consts::FRAC_PI_4 / 16_777_216.0; // π/4 per 2^24
    let oct = (p >> 61) as u32;
    let frac = ((p >> 37) & 0x00FF_FFFF) as u32;
    let mut a = frac as f32 * UNIT;
    if oct & 1 == 1 {
        a = core::f32::consts::FRAC_PI_4 - a;
    }
    let a2 = a * a;
    let sin = a
        * (1.0
            + a2 * (-1.0 / 6.0
                + a2 * (1.0 / 120.0
                    + a2 * (-1.0 / 5040.0 + a2 * (1.0 / 362_880.0 - a2 / 39_916_800.0)))));
    let cos = 1.0
        + a2 * (-0.5
            + a2 * (1.0 / 24.0 + a2 * (-1.0 / 720.0 + a2 * (1.0 / 40_320.0 - a2 / 3_628_800.0))));
    match oct {
        0 => (cos, sin),
        1 => (sin, cos),
        2 => (-sin, cos),
        3 => (-cos, sin),
        4 => (-cos, -sin),
        5 => (-sin, -cos),
        6 => (sin, -cos),
        _ => (cos, -sin),
    }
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

    #[test]
    fn phase_step_is_exact_above_fs_over_4096_and_wraps_exactly() {
        for r in [0.025, 0.01, 1.0 / 3.0, 0.4999, 1.0 / 4096.0] {
            let q = phase_step(r);
            assert_eq!(q as f64, r * 18_446_744_073_709_551_616.0, "{r}");
            for s in [0u64, 1, 399, 1_000_000, 123_456_789_012, u64::MAX / 3] {
                // frac(r·s) from the step, against the error-free product
                let got = q.wrapping_mul(s) as f64 / 18_446_744_073_709_551_616.0;
                let want = frac_cycles(r, s);
                let d = (got - want).abs();
                assert!(d.min(1.0 - d) < 1e-15, "r={r} s={s}: {got} vs {want}");
            }
        }
        assert_eq!(phase_step(0.0), 0);
        assert_eq!(phase_step(1.0), u64::MAX);
        // a step too small to be exact: within half a unit
        let r = 1e-9;
        assert!((phase_step(r) as f64 - r * 18_446_744_073_709_551_616.0).abs() <= 0.5);
    }

    #[test]
    fn turn_cos_sin_f32_is_within_3e_7_everywhere() {
        let mut worst = 0.0f64;
        let mut p = 0x9E37_79B9_7F4A_7C15u64;
        for k in 0..200_000u64 {
            // every octant boundary and a scramble of the rest
            let x = if k < 64 {
                (k / 8) << 61 | (k % 8).wrapping_sub(4)
            } else {
                p
            };
            p = p
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let th = core::f64::consts::TAU * (x as f64 / 18_446_744_073_709_551_616.0);
            let (c, s) = turn_cos_sin_f32(x);
            let e = (c as f64 - libm::cos(th))
                .abs()
                .max((s as f64 - libm::sin(th)).abs());
            worst = worst.max(e);
        }
        assert!(worst < 3e-7, "{worst}");
        assert!(worst > 1e-8, "{worst}"); // f32, not f64
    }
}
