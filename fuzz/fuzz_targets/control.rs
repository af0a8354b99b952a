//! `Pid`, `LowPass1` and `Biquad`: arbitrary configurations and arbitrary sequences of
//! calls (steps with their own `dt`, manual/auto, integral preset, reset).
//!
//! Contract checked:
//! * construction succeeds or names the bad parameter;
//! * PID: a step with a non-finite input (or `dt <= 0`) returns the last output with
//!   `NAN_HOLD` and leaves the controller's state unchanged; with finite inputs and
//!   gains the command is finite (never NaN without `NAN_HOLD`), inside
//!   `[out_min, out_max]`, the integral inside `[int_min, int_max]`, and the slew limit
//!   holds between consecutive automatic steps;
//! * `LowPass1`: a non-finite input holds the output and the state; otherwise the output
//!   moves from the last one towards the input and never past it;
//! * `Biquad`: the designs and accepted coefficient sets are stable; `process` equals
//!   repeated `step`; a non-finite sample (or result) is skipped with the state kept, so
//!   the output is always finite.
#![no_main]
use libfuzzer_sys::fuzz_target;
use selfsense_core::control::{flags, AntiWindup, Biquad, LowPass1, Pid, PidConfig};
use selfsense_fuzz::{any_f64, assert_named, finite_f64, int_in, log_uniform, physical, same};

/// Inputs and gains this large keep every intermediate product below overflow.
const BOUND: f64 = 1e60;

fuzz_target!(|data: &[u8]| {
    let mut u = arbitrary::Unstructured::new(data);
    match u.arbitrary::<u8>().unwrap_or(0) % 3 {
        0 => pid(&mut u),
        1 => lowpass(&mut u),
        _ => biquad(&mut u),
    }
});

fn value(u: &mut arbitrary::Unstructured<'_>) -> f64 {
    if u.ratio(1, 8).unwrap_or(false) {
        any_f64(u)
    } else {
        finite_f64(u, BOUND)
    }
}

fn pid(u: &mut arbitrary::Unstructured<'_>) {
    let dt = physical(u, 1e-6, 1.0);
    let mut cfg = PidConfig::new(value(u), value(u), value(u), dt);
    cfg.tf = if u.arbitrary().unwrap_or(false) {
        0.0
    } else {
        physical(u, 1e-6, 1.0)
    };
    cfg.b = value(u);
    cfg.c = value(u);
    if u.arbitrary().unwrap_or(false) {
        cfg.out_min = value(u);
        cfg.out_max = value(u);
    }
    if u.arbitrary().unwrap_or(false) {
        cfg.int_min = value(u);
        cfg.int_max = value(u);
    }
    if u.arbitrary().unwrap_or(false) {
        cfg.slew = physical(u, 1e-3, 1e9);
    }
    cfg.anti_windup = match u.arbitrary::<u8>().unwrap_or(0) % 3 {
        0 => AntiWindup::None,
        1 => AntiWindup::Conditional,
        _ => AntiWindup::BackCalculation,
    };
    cfg.tt = physical(u, 1e-6, 1.0);
    let mut pid = match Pid::new(cfg) {
        Ok(p) => p,
        Err(e) => return assert_named(&e),
    };
    let bounded = [cfg.kp, cfg.ki, cfg.kd, cfg.b, cfg.c]
        .iter()
        .all(|v| v.abs() <= BOUND)
        && (1e-6..=1.0).contains(&cfg.dt)
        && (cfg.tf == 0.0 || (1e-6..=1.0).contains(&cfg.tf))
        && (1e-6..=1.0).contains(&cfg.tt);
    // manual outputs and integral presets beyond BOUND void the finiteness promise
    let mut tame = true;
    let mut last_auto: Option<f64> = None;
    for _ in 0..int_in(u, 0, 64) {
        match u.arbitrary::<u8>().unwrap_or(0) % 8 {
            0 => {
                let v = value(u);
                tame &= v.abs() <= BOUND || !v.is_finite();
                pid.set_manual(v);
            }
            1 => pid.set_auto(),
            2 => {
                let v = value(u);
                tame &= v.abs() <= BOUND || !v.is_finite();
                let before = pid.integral();
                pid.set_integral(v);
                if v.is_finite() {
                    assert!(pid.integral() >= cfg.int_min && pid.integral() <= cfg.int_max);
                } else {
                    assert_eq!(
                        pid.integral().to_bits(),
                        before.to_bits(),
                        "non-finite preset not ignored"
                    );
                }
            }
            3 => {
                pid.reset();
                last_auto = None;
            }
            op => {
                let (r, y, ff) = (value(u), value(u), value(u));
                let own_dt = op == 4;
                let step_dt = if own_dt {
                    physical(u, 1e-6, 1.0)
                } else {
                    cfg.dt
                };
                let before = pid;
                let o = if own_dt {
                    pid.step_dt(r, y, ff, step_dt)
                } else {
                    pid.step(r, y, ff)
                };
                let finite_in = r.is_finite()
                    && y.is_finite()
                    && ff.is_finite()
                    && step_dt.is_finite()
                    && step_dt > 0.0;
                if !finite_in {
                    assert!(
                        o.flags & flags::NAN_HOLD != 0,
                        "non-finite input without NAN_HOLD"
                    );
                    assert!(same(o.u, before.last().u), "NAN_HOLD changed the output");
                    assert_eq!(pid.integral().to_bits(), before.integral().to_bits());
                    // everything but the last output's flags is as it was
                    let mut b = before;
                    b.step(f64::NAN, 0.0, 0.0);
                    assert_eq!(pid, b, "a held step changed the state");
                    continue;
                }
                if o.flags & flags::NAN_HOLD != 0 {
                    // a step whose arithmetic overflowed: held, state unchanged
                    assert!(same(o.u, before.last().u));
                    assert_eq!(pid.integral().to_bits(), before.integral().to_bits());
                    continue;
                }
                assert!(
                    !o.u.is_nan(),
                    "NaN command without NAN_HOLD: {o:?} ({cfg:?})"
                );
                assert!(
                    o.u >= cfg.out_min && o.u <= cfg.out_max,
                    "command {} outside limits",
                    o.u
                );
                assert!(!pid.integral().is_nan());
                if bounded
                    && tame
                    && [r, y, ff].iter().all(|v| v.abs() <= BOUND)
                    && (1e-6..=1.0).contains(&step_dt)
                {
                    assert!(
                        o.u.is_finite() && o.i.is_finite(),
                        "finite bounded step gave {o:?}"
                    );
                }
                if !pid.is_manual() && cfg.slew.is_finite() {
                    if let Some(prev) = last_auto {
                        let du = cfg.slew * step_dt;
                        // to the rounding of last ± du
                        let tol = du * 1e-12 + 2.0 * f64::EPSILON * o.u.abs().max(prev.abs());
                        assert!(
                            (o.u - prev).abs() <= du + tol,
                            "slew {} > {du}",
                            (o.u - prev).abs()
                        );
                    }
                }
                last_auto = Some(o.u);
            }
        }
    }
}

fn lowpass(u: &mut arbitrary::Unstructured<'_>) {
    let (fc, dt) = (physical(u, 1e-3, 1e9), physical(u, 1e-9, 10.0));
    let mut lp = match LowPass1::new(fc, dt) {
        Ok(f) => f,
        Err(e) => return assert_named(&e),
    };
    if u.ratio(1, 4).unwrap_or(false) {
        lp.set_value(value(u));
    }
    let mut primed = false;
    for _ in 0..int_in(u, 0, 64) {
        let x = value(u);
        let before = lp;
        let y = match u.arbitrary::<u8>().unwrap_or(0) % 4 {
            0 => {
                let d = if u.arbitrary().unwrap_or(false) {
                    any_f64(u)
                } else {
                    log_uniform(u, 1e-9, 10.0)
                };
                let y = lp.step_dt(x, d);
                if !(d.is_finite() && d > 0.0) {
                    assert_eq!(
                        format!("{lp:?}"),
                        format!("{before:?}"),
                        "bad dt changed the state"
                    );
                    assert!(same(y, before.value()));
                    continue;
                }
                y
            }
            1 => {
                lp.reset();
                primed = false;
                continue;
            }
            _ => lp.step(x),
        };
        if !x.is_finite() {
            assert_eq!(
                format!("{lp:?}"),
                format!("{before:?}"),
                "non-finite input changed the state"
            );
            assert!(same(y, before.value()));
            continue;
        }
        if std::env::var_os("FUZZ_DEBUG").is_some() {
            eprintln!("before {before:?} x {x} after {lp:?}");
        }
        let y0 = before.value();
        if x.abs() <= 1e307 && y0.abs() <= 1e307 {
            assert!(y.is_finite(), "finite input gave {y}");
        }
        if primed && y0.is_finite() {
            // between the last output and the input, to the rounding of y0 + α(x − y0)
            let tol = 4.0 * f64::EPSILON * x.abs().max(y0.abs());
            let (lo, hi) = (y0.min(x), y0.max(x));
            assert!(y >= lo - tol && y <= hi + tol, "{y} outside [{lo}, {hi}]");
        }
        primed = true;
    }
}

fn biquad(u: &mut arbitrary::Unstructured<'_>) {
    let fs = physical(u, 1.0, 1e9);
    let f0 = if u.ratio(1, 8).unwrap_or(false) {
        any_f64(u)
    } else {
        fs * log_uniform(u, 1e-6, 0.4999)
    };
    let q = physical(u, 1e-2, 1e2);
    let built = match u.arbitrary::<u8>().unwrap_or(0) % 5 {
        0 => Biquad::lowpass(f0, q, fs),
        1 => Biquad::highpass(f0, q, fs),
        2 => Biquad::bandpass(f0, q, fs),
        3 => Biquad::notch(f0, q, fs),
        _ => Biquad::from_coefficients(
            [value(u), value(u), value(u)],
            [finite_f64(u, 3.0), finite_f64(u, 3.0)],
        ),
    };
    let mut bq = match built {
        Ok(b) => b,
        Err(e) => return assert_named(&e),
    };
    let (_, a) = bq.coefficients();
    assert!(
        a[1].abs() < 1.0 && a[0].abs() < 1.0 + a[1],
        "unstable poles accepted: {a:?}"
    );
    let n = int_in(u, 0, 64);
    let x: Vec<f64> = (0..n)
        .map(|_| {
            if u.ratio(1, 16).unwrap_or(false) {
                any_f64(u)
            } else {
                finite_f64(u, 1e3)
            }
        })
        .collect();
    let mut twin = bq;
    let mut block = x.clone();
    twin.process(&mut block);
    let mut last = 0.0;
    for (i, &xi) in x.iter().enumerate() {
        let before = bq;
        let y = bq.step(xi);
        assert!(same(y, block[i]), "process {} vs step {y}", block[i]);
        if !xi.is_finite() {
            // skipped: the last output again, the state as it was
            assert!(
                same(y, last) && bq == before,
                "a non-finite sample changed the biquad"
            );
        }
        assert!(y.is_finite(), "a biquad returned {y}");
        last = y;
    }
}
