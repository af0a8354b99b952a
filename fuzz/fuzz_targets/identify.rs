//! Multi-tone identification (`Identifier::new`, `fit`, `fit_windows`) on arbitrary
//! tones, impedances, noise levels and options.
//!
//! Contract checked:
//! * `Identifier::new` succeeds or names the bad parameter;
//! * a fit is `Ok` with finite `Rs`, `G`, χ², covariance and a positive finite `Ca`
//!   (`Rs >= 0` and `G >= 0` under `nonnegative`), or a failing status with NaN estimates;
//! * `fit_windows` gives, window by window, exactly what `fit` gives;
//! * a `zt` whose length is not a multiple of the tone count is a `Shape` error.
#![no_main]
use libfuzzer_sys::fuzz_target;
use num_complex::Complex64;
use selfsense_core::identify::{Fit, FitOptions, FitOutput, FitStatus, Identifier, ParamStatus};
use selfsense_fuzz::{
    any_complex, any_f64, assert_named, int_in, log_uniform, physical, same, wide,
};

fuzz_target!(|data: &[u8]| {
    let mut u = arbitrary::Unstructured::new(data);
    let k = int_in(&mut u, 0, 8);
    let omega: Vec<f64> = (0..k).map(|_| wide(&mut u, 1.0, 1e8)).collect();
    let opts = FitOptions {
        nonnegative: u.arbitrary().unwrap_or(true),
        max_iter: if u.ratio(1, 8).unwrap_or(false) {
            0
        } else {
            int_in(&mut u, 1, 60) as u32
        },
        tol: if u.ratio(1, 8).unwrap_or(false) {
            any_f64(&mut u)
        } else {
            log_uniform(&mut u, 1e-14, 0.5)
        },
        resolution: if u.ratio(1, 8).unwrap_or(false) {
            any_f64(&mut u)
        } else {
            log_uniform(&mut u, 1e-6, 0.5)
        },
    };
    let id = match Identifier::new(&omega, opts) {
        Ok(id) => id,
        Err(e) => {
            assert_named(&e);
            return;
        }
    };
    let windows = int_in(&mut u, 0, 6);
    let mut zt = Vec::with_capacity(windows * k);
    for _ in 0..windows {
        if u.ratio(1, 2).unwrap_or(false) {
            // a model impedance, maybe with a little noise
            let rs = log_uniform(&mut u, 1e-3, 1e6);
            let ca = log_uniform(&mut u, 1e-13, 1e-6);
            let g = if u.arbitrary().unwrap_or(false) {
                0.0
            } else {
                log_uniform(&mut u, 1e-15, 1e-3)
            };
            let noise = if u.arbitrary().unwrap_or(false) {
                0.0
            } else {
                log_uniform(&mut u, 1e-12, 1e-2)
            };
            for &w in &omega {
                let z = Complex64::new(rs, 0.0) + Complex64::new(g, w * ca).inv();
                let e = any_complex(&mut u);
                let e = if e.re.is_finite() && e.im.is_finite() && e.norm() <= 1.0 {
                    e
                } else {
                    Complex64::new(0.0, 0.0)
                };
                zt.push(z * (Complex64::new(1.0, 0.0) + e * noise));
            }
        } else {
            for _ in 0..k {
                zt.push(any_complex(&mut u));
            }
        }
    }
    let sigma: Option<Vec<f64>> = match u.arbitrary::<u8>().unwrap_or(0) % 3 {
        0 => None,
        1 => Some((0..k).map(|_| physical(&mut u, 1e-9, 1e9)).collect()),
        _ => Some(
            (0..windows * k)
                .map(|_| physical(&mut u, 1e-9, 1e9))
                .collect(),
        ),
    };
    if std::env::var_os("FUZZ_DEBUG").is_some() {
        eprintln!("omega {omega:?} opts {opts:?} zt {zt:?} sigma {sigma:?}");
    }
    let mut fits = Vec::with_capacity(windows);
    for i in 0..windows {
        let s = sigma.as_deref().map(|s| {
            if s.len() == k {
                s
            } else {
                &s[i * k..(i + 1) * k]
            }
        });
        let fit = id.fit(&zt[i * k..(i + 1) * k], s);
        check_fit(&fit, opts.nonnegative);
        fits.push(fit);
    }
    let n = windows;
    let (mut rs, mut ca, mut g, mut chi2) =
        (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut cov = vec![0.0; 9 * n];
    let (mut it, mut held, mut st) = (vec![0u32; n], vec![0u8; n], vec![0u8; n]);
    let (mut rst, mut gst) = (vec![0u8; n], vec![0u8; n]);
    let r = id.fit_windows(
        &zt,
        sigma.as_deref(),
        FitOutput {
            rs: &mut rs,
            ca: &mut ca,
            g: &mut g,
            cov: &mut cov,
            chi2: &mut chi2,
            iterations: &mut it,
            held: &mut held,
            rs_status: &mut rst,
            g_status: &mut gst,
            status: &mut st,
        },
    );
    if k == 0 {
        return;
    }
    r.expect("consistent lengths");
    for (i, f) in fits.iter().enumerate() {
        assert!(same(f.rs, rs[i]) && same(f.ca, ca[i]) && same(f.g, g[i]) && same(f.chi2, chi2[i]));
        assert!((0..9).all(|j| same(f.cov[j / 3][j % 3], cov[9 * i + j])));
        assert_eq!(
            (f.iterations, f.held, f.status as u8),
            (it[i], held[i], st[i])
        );
        assert_eq!((f.rs_status as u8, f.g_status as u8), (rst[i], gst[i]));
    }
    // A zt length that is not a multiple of the tone count is refused.
    if !zt.is_empty() && k > 1 {
        let e = id
            .fit_windows(
                &zt[1..],
                None,
                FitOutput {
                    rs: &mut rs,
                    ca: &mut ca,
                    g: &mut g,
                    cov: &mut cov,
                    chi2: &mut chi2,
                    iterations: &mut it,
                    held: &mut held,
                    rs_status: &mut rst,
                    g_status: &mut gst,
                    status: &mut st,
                },
            )
            .expect_err("ragged zt accepted");
        assert_eq!(e.parameter(), "zt");
    }
});

fn check_fit(f: &Fit, nonnegative: bool) {
    if f.status == FitStatus::Ok {
        assert!(f.ca > 0.0 && f.ca.is_finite(), "Ok with ca {}", f.ca);
        assert!(
            f.rs.is_finite() && f.g.is_finite() && f.chi2.is_finite(),
            "Ok with {f:?}"
        );
        assert!(
            f.cov.iter().flatten().all(|v| v.is_finite()),
            "Ok with cov {:?}",
            f.cov
        );
        if nonnegative {
            assert!(f.rs >= 0.0 && f.g >= 0.0, "bounds violated: {f:?}");
        }
        // a negative Rs or G is never reported as determined
        for (v, st) in [(f.rs, f.rs_status), (f.g, f.g_status)] {
            assert_ne!(st, ParamStatus::NotFitted, "Ok window with {f:?}");
            assert_eq!(v < 0.0, st == ParamStatus::Negative, "{f:?}");
        }
    } else {
        assert!(
            f.ca.is_nan() && f.rs.is_nan() && f.g.is_nan(),
            "status {:?} with {f:?}",
            f.status
        );
        assert_eq!(
            (f.rs_status, f.g_status),
            (ParamStatus::NotFitted, ParamStatus::NotFitted)
        );
    }
}
