//! Calibration maps: construction from arbitrary coefficients and knots, and evaluation.
//!
//! Contract checked:
//! * every constructor succeeds or names the bad parameter;
//! * `eval_into` and `eval_in_place` give exactly `eval`, element by element; a length
//!   mismatch is a `Shape` error that writes nothing;
//! * NaN in gives NaN out; a finite input gives a finite value or NaN (an overflow, never
//!   ±inf), `try_eval` fails exactly then, and `eval_into` / `eval_in_place` name `x` and
//!   the first such element (coefficients drawn over ±1e-300..1e300 now and then);
//! * PCHIP (`MonotoneCubic::from_points`) through monotone knots is monotone and does
//!   not overshoot: between two knots it stays between their values (to rounding), and
//!   it passes through every knot.
#![no_main]
use libfuzzer_sys::fuzz_target;
use selfsense_core::calibrate::{CalibrationMap, Exponential, MonotoneCubic, Polynomial};
use selfsense_core::CoreError;
use selfsense_fuzz::{any_f64, assert_named, finite_f64, int_in, same, wide_signed};

fuzz_target!(|data: &[u8]| {
    let mut u = arbitrary::Unstructured::new(data);
    let map: CalibrationMap = match u.arbitrary::<u8>().unwrap_or(0) % 4 {
        0 => {
            let n = int_in(&mut u, 0, 10);
            let c: Vec<f64> = (0..n).map(|_| finite_or_any(&mut u, 1e6)).collect();
            let (centre, scale) = (finite_or_any(&mut u, 1e3), finite_or_any(&mut u, 1e3));
            match Polynomial::new(&c, centre, scale) {
                Ok(p) => p.into(),
                Err(e) => return assert_named(&e),
            }
        }
        1 => {
            let v: Vec<f64> = (0..5).map(|_| finite_or_any(&mut u, 1e3)).collect();
            match Exponential::new(v[0], v[1], v[2], v[3], v[4]) {
                Ok(p) => p.into(),
                Err(e) => return assert_named(&e),
            }
        }
        k => {
            let n = int_in(&mut u, 0, 34);
            let monotone = u.ratio(3, 4).unwrap_or(true);
            let mut x = Vec::with_capacity(n);
            let mut y = Vec::with_capacity(n);
            let (mut xa, mut ya) = (finite_f64(&mut u, 1e3), finite_f64(&mut u, 1e3));
            let rising = u.arbitrary::<bool>().unwrap_or(true);
            for _ in 0..n {
                if monotone {
                    xa += finite_f64(&mut u, 10.0).abs();
                    let dy = finite_f64(&mut u, 10.0).abs();
                    ya += if rising { dy } else { -dy };
                    x.push(xa);
                    y.push(ya);
                } else {
                    x.push(finite_or_any(&mut u, 1e3));
                    y.push(finite_or_any(&mut u, 1e3));
                }
            }
            let built = if k == 2 {
                MonotoneCubic::from_points(&x, &y)
            } else {
                let m: Vec<f64> = (0..n).map(|_| finite_or_any(&mut u, 1e3)).collect();
                MonotoneCubic::new(&x, &y, &m)
            };
            match built {
                Ok(m) => {
                    if k == 2 && monotone {
                        check_pchip(&m, &x, &y, &mut u);
                    }
                    m.into()
                }
                Err(e) => return assert_named(&e),
            }
        }
    };
    let n = int_in(&mut u, 0, 64);
    let xs: Vec<f64> = (0..n).map(|_| finite_or_any(&mut u, 1e4)).collect();
    let mut out = vec![0.0; n];
    let res = map.eval_into(&xs, &mut out);
    let mut inplace = xs.clone();
    assert_eq!(map.eval_in_place(&mut inplace), res);
    // the first finite input whose value overflowed (NaN) is the one named
    let first = (0..n).find(|&i| xs[i].is_finite() && out[i].is_nan());
    match (res, first) {
        (Ok(()), None) => {}
        (Err(CoreError::Overflow { name: "x", index }), Some(i)) => assert_eq!(index, i),
        (r, f) => panic!("eval_into gave {r:?} with first overflow {f:?}"),
    }
    for i in 0..n {
        let y = map.eval(xs[i]);
        if xs[i].is_finite() {
            // finite in: a finite value, or NaN for an overflow (never ±inf)
            assert!(!y.is_infinite(), "eval({}) = {y}", xs[i]);
            assert_eq!(map.try_eval(xs[i]).is_err(), y.is_nan());
        }
        assert!(
            same(y, out[i]) && same(y, inplace[i]),
            "eval {y} vs {} / {}",
            out[i],
            inplace[i]
        );
        if xs[i].is_nan() {
            assert!(y.is_nan(), "NaN in gave {y}");
        }
    }
    if n > 0 {
        let mut short = vec![-7.0; n - 1];
        let e = map
            .eval_into(&xs, &mut short)
            .expect_err("length mismatch accepted");
        assert_eq!(e.parameter(), "out");
        assert!(short.iter().all(|&v| v == -7.0));
    }
});

/// Usually finite within `bound`, sometimes any value at all, sometimes of any magnitude
/// in 1e-300..1e300 with either sign (huge coefficients overflow the maps' values).
fn finite_or_any(u: &mut arbitrary::Unstructured<'_>, bound: f64) -> f64 {
    if u.ratio(1, 8).unwrap_or(false) {
        any_f64(u)
    } else if u.ratio(1, 7).unwrap_or(false) {
        wide_signed(u, 1e-300, 1e300)
    } else {
        finite_f64(u, bound)
    }
}

/// PCHIP through monotone knots: through the knots, monotone, no overshoot.
fn check_pchip(m: &MonotoneCubic, x: &[f64], y: &[f64], u: &mut arbitrary::Unstructured<'_>) {
    let span = y.iter().fold(0.0f64, |a, v| a.max(v.abs())) + 1.0;
    let tol = 1e-12 * span;
    for (xi, yi) in x.iter().zip(y) {
        let v = m.eval(*xi);
        assert!((v - yi).abs() <= tol, "pchip({xi}) = {v}, knot value {yi}");
    }
    for i in 0..x.len().saturating_sub(1) {
        let (lo, hi) = (y[i].min(y[i + 1]), y[i].max(y[i + 1]));
        let mut prev = m.eval(x[i]);
        for j in 1..=int_in(u, 1, 8) {
            let t = j as f64 / 8.0;
            let xv = x[i] + t * (x[i + 1] - x[i]);
            let v = m.eval(xv);
            assert!(
                v >= lo - tol && v <= hi + tol,
                "overshoot: pchip({xv}) = {v} outside [{lo}, {hi}]"
            );
            let rising = y[i + 1] >= y[i];
            assert!(
                if rising {
                    v >= prev - tol
                } else {
                    v <= prev + tol
                },
                "not monotone at {xv}"
            );
            prev = v;
        }
    }
}
