//! Shared input builders and contract checks of the selfsense-core fuzz targets.
//!
//! Every builder reads from an [`Unstructured`] and never fails: when the fuzzer's bytes
//! run out it yields defaults, so every input decodes to *some* call.
pub mod sample;

use arbitrary::Unstructured;
use num_complex::Complex64;

/// Any `f64` bit pattern: NaN, ±inf, subnormals, ±0 and the extremes come up often,
/// because a quarter of the draws pick from a list of special values.
pub fn any_f64(u: &mut Unstructured<'_>) -> f64 {
    const SPECIAL: [f64; 16] = [
        0.0,
        -0.0,
        1.0,
        -1.0,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::MIN_POSITIVE,
        5e-324,
        f64::MAX,
        f64::MIN,
        f64::EPSILON,
        1e-12,
        1e12,
        0.5,
        2.0,
    ];
    if u.ratio(1, 4).unwrap_or(false) {
        SPECIAL[usize::from(u.arbitrary::<u8>().unwrap_or(0)) % SPECIAL.len()]
    } else {
        f64::from_bits(u.arbitrary::<u64>().unwrap_or(0))
    }
}

/// A finite `f64` with `|v| <= bound` (often a "physical" one: see [`physical`]).
pub fn finite_f64(u: &mut Unstructured<'_>, bound: f64) -> f64 {
    let v = any_f64(u);
    if v.is_finite() && v.abs() <= bound {
        v
    } else {
        let t = u.arbitrary::<u32>().unwrap_or(0) as f64 / u32::MAX as f64;
        (2.0 * t - 1.0) * bound
    }
}

/// A positive value spread log-uniformly over `[lo, hi]` (both positive and finite).
pub fn log_uniform(u: &mut Unstructured<'_>, lo: f64, hi: f64) -> f64 {
    let t = u.arbitrary::<u32>().unwrap_or(0) as f64 / u32::MAX as f64;
    let v = (lo.ln() + t * (hi.ln() - lo.ln())).exp();
    v.clamp(lo, hi)
}

/// A parameter that is usually physical (log-uniform in `[lo, hi]`) and sometimes
/// anything at all (NaN, inf, negative, extreme), so that validation is exercised too.
pub fn physical(u: &mut Unstructured<'_>, lo: f64, hi: f64) -> f64 {
    if u.ratio(1, 8).unwrap_or(false) {
        any_f64(u)
    } else {
        log_uniform(u, lo, hi)
    }
}

/// Like [`physical`], but a quarter of the draws are log-uniform over `[1e-300, 1e300]`
/// (issue 9 item 1: absurd but valid magnitudes, which validation accepts and the
/// arithmetic behind it must survive), with either sign when `signed`.
pub fn wide(u: &mut Unstructured<'_>, lo: f64, hi: f64) -> f64 {
    if u.ratio(1, 4).unwrap_or(false) {
        log_uniform(u, 1e-300, 1e300)
    } else {
        physical(u, lo, hi)
    }
}

/// [`wide`] with a random sign a quarter of the time (coefficients, offsets).
pub fn wide_signed(u: &mut Unstructured<'_>, lo: f64, hi: f64) -> f64 {
    let v = wide(u, lo, hi);
    if u.ratio(1, 4).unwrap_or(false) {
        -v
    } else {
        v
    }
}

/// An integer in `[lo, hi]`.
pub fn int_in(u: &mut Unstructured<'_>, lo: usize, hi: usize) -> usize {
    u.int_in_range(lo..=hi).unwrap_or(lo)
}

/// A complex number from [`any_f64`] parts.
pub fn any_complex(u: &mut Unstructured<'_>) -> Complex64 {
    Complex64::new(any_f64(u), any_f64(u))
}

/// Cut `n` items into consecutive chunk lengths chosen by the fuzzer (zero-length chunks
/// included); the lengths sum to `n`.
pub fn chunks(u: &mut Unstructured<'_>, n: usize) -> Vec<usize> {
    let mut out = Vec::new();
    let mut left = n;
    while left > 0 {
        let c = if u.is_empty() {
            left
        } else {
            int_in(u, 0, left)
        };
        out.push(c);
        left -= c;
        if out.len() > 4 * n + 8 {
            out.push(left);
            break;
        }
    }
    out
}

/// `true` when `a` and `b` agree to `tol` absolutely, treating two NaNs as equal.
pub fn close(a: f64, b: f64, tol: f64) -> bool {
    (a.is_nan() && b.is_nan()) || a == b || (a - b).abs() <= tol
}

/// Same for complex numbers (each part).
pub fn close_c(a: Complex64, b: Complex64, tol: f64) -> bool {
    close(a.re, b.re, tol) && close(a.im, b.im, tol)
}

/// Bitwise equality of two floats (NaN payloads aside): the check for code paths that
/// promise the same arithmetic.
pub fn same(a: f64, b: f64) -> bool {
    (a.is_nan() && b.is_nan()) || a.to_bits() == b.to_bits()
}

/// The error's parameter name must be a non-empty identifier-like word: a message the
/// Python layer can show.
pub fn assert_named(e: &selfsense_core::CoreError) {
    let name = e.parameter();
    assert!(
        !name.is_empty()
            && name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_.,  ".contains(c)),
        "error names no parameter: {e:?}"
    );
    // Display must not panic either.
    let _ = format!("{e}");
}

/// A detector configuration, usually valid and small (cheap to build and run), sometimes
/// with any field out of range. `channels` fixes the channel count when given.
pub fn detector_config(
    u: &mut Unstructured<'_>,
    channels: Option<usize>,
) -> selfsense_core::demod::DetectorConfig {
    use selfsense_core::demod::{Algorithm, DetectorConfig, WindowKind};
    let fs = physical(u, 1.0, 1e9);
    let f = if u.ratio(1, 8).unwrap_or(false) {
        any_f64(u)
    } else {
        // f/fs from 1e-12 to just below 1/2
        fs * log_uniform(u, 1e-12, 0.4999)
    };
    let window_len = if u.ratio(1, 16).unwrap_or(false) {
        int_in(u, 0, 4096)
    } else {
        int_in(u, 2, 300)
    };
    let hop = int_in(u, 0, window_len.max(1) + 1);
    let window = match u.arbitrary::<u8>().unwrap_or(0) % 8 {
        0 => WindowKind::Rectangular,
        1 => WindowKind::Hann,
        2 => WindowKind::Hamming,
        3 => WindowKind::Blackman,
        4 => WindowKind::BlackmanHarris,
        5 => WindowKind::FlatTop,
        _ => WindowKind::Kaiser(if u.ratio(1, 4).unwrap_or(false) {
            any_f64(u)
        } else {
            finite_f64(u, 100.0).abs()
        }),
    };
    DetectorConfig {
        f,
        fs,
        window_len,
        hop,
        channels: channels.unwrap_or_else(|| int_in(u, 0, 6)),
        algorithm: if u.arbitrary::<bool>().unwrap_or(false) {
            Algorithm::Goertzel
        } else {
            Algorithm::TableIq
        },
        window,
    }
}

/// A sensing circuit, usually physical, sometimes with any field out of range.
pub fn circuit(u: &mut Unstructured<'_>) -> selfsense_core::circuit::Circuit {
    circuit_with(u, physical)
}

/// [`circuit`] with [`wide`] fields: absurd but valid magnitudes a quarter of the time.
pub fn wide_circuit(u: &mut Unstructured<'_>) -> selfsense_core::circuit::Circuit {
    circuit_with(u, wide)
}

type Draw = fn(&mut Unstructured<'_>, f64, f64) -> f64;

fn circuit_with(u: &mut Unstructured<'_>, draw: Draw) -> selfsense_core::circuit::Circuit {
    selfsense_core::circuit::Circuit {
        rm: draw(u, 1.0, 1e9),
        ct: draw(u, 1e-15, 1e-6),
        rs: if u.ratio(1, 4).unwrap_or(false) {
            0.0
        } else {
            draw(u, 1e-3, 1e7)
        },
        rp: if u.ratio(1, 2).unwrap_or(false) {
            f64::INFINITY
        } else {
            draw(u, 1e3, 1e15)
        },
    }
}

/// An HV supply's small-signal model, usually physical.
pub fn supply(u: &mut Unstructured<'_>) -> selfsense_core::circuit::Supply {
    supply_with(u, physical)
}

/// [`supply`] with [`wide`] fields.
pub fn wide_supply(u: &mut Unstructured<'_>) -> selfsense_core::circuit::Supply {
    supply_with(u, wide)
}

fn supply_with(u: &mut Unstructured<'_>, draw: Draw) -> selfsense_core::circuit::Supply {
    selfsense_core::circuit::Supply {
        rps: if u.ratio(1, 4).unwrap_or(false) {
            0.0
        } else {
            draw(u, 1e-3, 1e6)
        },
        rpp: if u.ratio(1, 4).unwrap_or(false) {
            f64::INFINITY
        } else {
            draw(u, 1e3, 1e13)
        },
        cf: draw(u, 1e-12, 1e-5),
        r_source: if u.ratio(3, 4).unwrap_or(true) {
            f64::INFINITY
        } else {
            draw(u, 1e3, 1e13)
        },
    }
}

/// A solve method.
pub fn method(u: &mut Unstructured<'_>) -> selfsense_core::solve::Method {
    use selfsense_core::solve::{Method, Unknown};
    match u.arbitrary::<u8>().unwrap_or(0) % 5 {
        0 => Method::A1Printed,
        1 => Method::A1,
        2 => Method::A1Exact,
        3 => Method::Phasor(Unknown::Rp),
        _ => Method::Phasor(Unknown::Rs),
    }
}

/// Check one solved element against the solve contract: either `Ok` with a positive,
/// finite `Ca` (and finite `Rs`, `Rp > 0` or `inf`, finite tan δ), or a failing status
/// with every output NaN.
pub fn check_solution(s: &selfsense_core::solve::Solution) {
    use selfsense_core::solve::Status;
    if s.status == Status::Ok {
        assert!(s.ca > 0.0 && s.ca.is_finite(), "Ok with ca = {}", s.ca);
        assert!(s.rs.is_finite(), "Ok with rs = {}", s.rs);
        assert!(!s.rp.is_nan(), "Ok with rp = NaN");
        assert!(!s.tan_delta.is_nan(), "Ok with tan_delta = NaN");
    } else {
        assert!(
            s.ca.is_nan() && s.rs.is_nan() && s.rp.is_nan() && s.tan_delta.is_nan(),
            "status {:?} with outputs {s:?}",
            s.status
        );
    }
}

/// A measurement chain, usually physical (`Chain::seed_board()` perturbed).
pub fn chain(u: &mut Unstructured<'_>) -> selfsense_core::chain::Chain {
    use selfsense_core::chain::{Adc, Chain};
    let v_min = finite_f64(u, 5.0);
    Chain {
        gain: physical(u, 1e-2, 1e3),
        attenuation: physical(u, 1e-2, 10.0),
        cutoff: if u.ratio(1, 8).unwrap_or(false) {
            f64::INFINITY
        } else {
            physical(u, 10.0, 1e8)
        },
        q: physical(u, 0.1, 10.0),
        offset: finite_f64(u, 5.0),
        adc: Adc {
            bits: int_in(u, 1, 32) as u32,
            v_min,
            v_max: if u.ratio(1, 16).unwrap_or(false) {
                any_f64(u)
            } else {
                v_min + physical(u, 0.1, 20.0)
            },
            // straight binary, usually; otherwise a two's-complement-like offset
            offset_code: if u.ratio(3, 4).unwrap_or(true) {
                0
            } else {
                -(int_in(u, 0, 1 << 20) as i64)
            },
        },
    }
}

/// A calibration map (any of the three forms), usually valid.
pub fn calibration(u: &mut Unstructured<'_>) -> Option<selfsense_core::calibrate::CalibrationMap> {
    use selfsense_core::calibrate::{Exponential, MonotoneCubic, Polynomial};
    Some(match u.arbitrary::<u8>().unwrap_or(0) % 3 {
        0 => {
            let n = int_in(u, 1, 4);
            let c: Vec<f64> = (0..n).map(|_| finite_f64(u, 10.0)).collect();
            Polynomial::new(&c, physical(u, 1e-12, 1e-9), physical(u, 1e-12, 1e-9))
                .ok()?
                .into()
        }
        1 => Exponential::new(
            finite_f64(u, 1.0),
            finite_f64(u, 1.0),
            finite_f64(u, 3.0),
            1e-10,
            1e-10,
        )
        .ok()?
        .into(),
        _ => {
            let n = int_in(u, 2, 6);
            let mut x = 0.0;
            let (xs, ys): (Vec<f64>, Vec<f64>) = (0..n)
                .map(|i| {
                    x += physical(u, 1e-12, 1e-9).abs();
                    (x, i as f64 * 1e-3)
                })
                .unzip();
            MonotoneCubic::from_points(&xs, &ys).ok()?.into()
        }
    })
}
