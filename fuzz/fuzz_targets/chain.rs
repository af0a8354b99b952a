//! The measurement chain (`Chain`, `Adc`): validation, response, de-embedding and the
//! ideal ADC on arbitrary parameters.
//!
//! Contract checked:
//! * `validate` succeeds or names the bad field;
//! * a valid ADC has a positive, finite LSB; `quantize` returns an integer code in
//!   `[0, 2^bits − 1]` for every finite input and `volts(quantize(v))` is within half an
//!   LSB of `v` inside the range (to rounding);
//! * a valid chain's response at a positive finite frequency is never NaN, and wherever it
//!   is finite and non-zero `input_phasor` inverts it (relative error <= 1e-12);
//!   `input_phasor` of a finite phasor is never NaN (gains, corners, q and f drawn over
//!   1e-300..1e300 a quarter of the time).
#![no_main]
use libfuzzer_sys::fuzz_target;
use num_complex::Complex64;
use selfsense_core::chain::{Adc, Chain};
use selfsense_fuzz::{any_f64, assert_named, finite_f64, int_in, log_uniform, physical, wide};

fuzz_target!(|data: &[u8]| {
    let mut u = arbitrary::Unstructured::new(data);
    let v_min = if u.ratio(1, 4).unwrap_or(false) {
        any_f64(&mut u)
    } else {
        finite_f64(&mut u, 10.0)
    };
    let v_max = if u.ratio(1, 4).unwrap_or(false) {
        any_f64(&mut u)
    } else {
        v_min + physical(&mut u, 1e-3, 100.0)
    };
    let chain = Chain {
        gain: wide(&mut u, 1e-3, 1e4),
        attenuation: wide(&mut u, 1e-3, 10.0),
        cutoff: if u.ratio(1, 8).unwrap_or(false) {
            f64::INFINITY
        } else {
            wide(&mut u, 1.0, 1e8)
        },
        q: wide(&mut u, 1e-2, 1e2),
        offset: if u.ratio(1, 8).unwrap_or(false) {
            any_f64(&mut u)
        } else {
            finite_f64(&mut u, 10.0)
        },
        adc: Adc {
            bits: int_in(&mut u, 0, 34) as u32,
            v_min,
            v_max,
            offset_code: u.arbitrary::<i64>().unwrap_or(0),
        },
    };
    if let Err(e) = chain.validate() {
        return assert_named(&e);
    }
    let adc = chain.adc;
    let lsb = adc.lsb();
    assert!(
        lsb > 0.0 && lsb.is_finite(),
        "valid ADC {adc:?} has lsb {lsb}"
    );
    let (lo, hi) = adc.code_range();
    for _ in 0..int_in(&mut u, 0, 16) {
        let v = if u.ratio(1, 4).unwrap_or(false) {
            finite_f64(&mut u, f64::MAX)
        } else {
            adc.v_min + (adc.v_max - adc.v_min) * finite_f64(&mut u, 1.0).abs()
        };
        let c = adc.quantize(v);
        assert!(
            c >= lo && c <= hi && c == c.floor(),
            "quantize({v}) = {c} outside [{lo}, {hi}]"
        );
        if v >= adc.v_min && v <= adc.v_max - lsb {
            let back = adc.volts(c);
            let tol =
                0.5 * lsb + 4.0 * f64::EPSILON * (v.abs() + adc.v_min.abs() + adc.v_max.abs());
            assert!(
                (back - v).abs() <= tol,
                "volts(quantize({v})) = {back}, lsb {lsb}"
            );
        }
    }
    for _ in 0..int_in(&mut u, 0, 8) {
        let f = wide(&mut u, 1e-3, 1e9);
        if !(f.is_finite() && f > 0.0) {
            continue;
        }
        let h = chain.response(f);
        assert!(
            !h.re.is_nan() && !h.im.is_nan(),
            "response({f}) = {h} for {chain:?}"
        );
        // de-embedding a finite phasor is never NaN, whatever the response did (an
        // underflowed response is inverted in extended range; ±inf only beyond f64::MAX)
        let codes = Complex64::new(finite_f64(&mut u, 1e6), finite_f64(&mut u, 1e6));
        let z = chain.input_phasor(codes, f);
        assert!(
            !z.re.is_nan() && !z.im.is_nan(),
            "input_phasor({codes}, {f}) = {z} for {chain:?}"
        );
        // inside these ranges no product of the round trip under- or overflows
        if h.norm() > 1e-100 && h.norm() < 1e100 && lsb > 1e-100 && lsb < 1e100 {
            let vin =
                Complex64::from_polar(log_uniform(&mut u, 1e-6, 1e3), finite_f64(&mut u, 4.0));
            let codes = vin * h / lsb;
            {
                let back = chain.input_phasor(codes, f);
                assert!(
                    (back - vin).norm() <= 1e-12 * vin.norm() + 1e-300,
                    "input_phasor: {back} vs {vin}"
                );
            }
        }
    }
});
