//! Detector construction and streaming: every dtype, interleaved / strided / planar
//! layouts, arbitrary chunking, rejected blocks.
//!
//! Contract checked:
//! * construction either succeeds or returns an error naming a parameter (no panic);
//! * chunking invariance: the stream fed as arbitrary chunks in an arbitrary layout gives
//!   the phasors of the same stream fed at once, contiguous, to a fresh detector (to the
//!   rounding of the accumulation order, `8·N·ε·max|x|`);
//! * a rejected call (NaN/inf sample, output buffer too small) leaves the detector as it
//!   was: the stream continues as if the call never happened;
//! * samples beyond `MAX_SAMPLE` (1e300) in magnitude are refused naming the first one
//!   (`SampleTooLarge` for a finite one, `NotFinite` otherwise), state unchanged; a call
//!   whose sums overflow (custom weights, the Goertzel gain) is refused with `Overflow`,
//!   state unchanged; every accepted call gives finite phasors;
//! * a constant added to every sample changes no phasor beyond rounding (DC rejection,
//!   every window);
//! * `goertzel_bin` on the first window, without its constant part, agrees with a
//!   rectangular Goertzel detector.
#![no_main]
use libfuzzer_sys::fuzz_target;
use num_complex::Complex64;
use selfsense_core::demod::{
    goertzel_bin, Algorithm, Channel, Frames, PhaseDetector, WindowKind, MAX_SAMPLE,
};
use selfsense_core::CoreError;
use selfsense_fuzz::sample::FuzzSample;
use selfsense_fuzz::{assert_named, chunks, close_c, detector_config, int_in};

fuzz_target!(|data: &[u8]| {
    let mut u = arbitrary::Unstructured::new(data);
    match u.arbitrary::<u8>().unwrap_or(0) % 6 {
        0 => run::<i16>(&mut u),
        1 => run::<u16>(&mut u),
        2 => run::<i32>(&mut u),
        3 => run::<u32>(&mut u),
        4 => run::<f32>(&mut u),
        _ => run::<f64>(&mut u),
    }
});

/// The same frames in one of the three layouts, built from row-major `(n, c)` values.
enum Layout {
    Interleaved,
    /// Fortran order: channel `c` is the contiguous run `[c·n, (c+1)·n)`.
    Fortran,
    /// Row-major with `pad` unused elements after each frame.
    Padded(usize),
    /// One buffer per channel, each with its own stride.
    Planar(usize),
}

struct Buffers<S> {
    flat: Vec<S>,
    planar: Vec<Vec<S>>,
}

fn layout_buffers<S: FuzzSample>(x: &[S], n: usize, c: usize, lay: &Layout) -> Buffers<S> {
    let zero = x.first().copied();
    let mut b = Buffers {
        flat: Vec::new(),
        planar: Vec::new(),
    };
    let Some(zero) = zero else { return b };
    match *lay {
        Layout::Interleaved => b.flat = x.to_vec(),
        Layout::Fortran => {
            b.flat = vec![zero; n * c];
            for i in 0..n {
                for ch in 0..c {
                    b.flat[ch * n + i] = x[i * c + ch];
                }
            }
        }
        Layout::Padded(pad) => {
            b.flat = vec![zero; n * (c + pad)];
            for i in 0..n {
                for ch in 0..c {
                    b.flat[i * (c + pad) + ch] = x[i * c + ch];
                }
            }
        }
        Layout::Planar(stride) => {
            for ch in 0..c {
                let mut v = vec![zero; n * stride];
                for i in 0..n {
                    v[i * stride] = x[i * c + ch];
                }
                b.planar.push(v);
            }
        }
    }
    b
}

fn run<S: FuzzSample>(u: &mut arbitrary::Unstructured<'_>) {
    let cfg = detector_config(u, None);
    let custom = u.ratio(1, 8).unwrap_or(false);
    let mut maxw = 1.0f64;
    let det = if custom {
        let n = cfg.window_len.min(4096);
        let tame = u.ratio(7, 8).unwrap_or(true);
        let w: Vec<f64> = (0..n)
            .map(|_| selfsense_fuzz::any_f64(u))
            .map(|v| if tame { v.abs() % 4.0 } else { v })
            .collect();
        maxw = w.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        PhaseDetector::with_weights(cfg, &w)
    } else {
        PhaseDetector::new(cfg)
    };
    let mut det = match det {
        Ok(d) => d,
        Err(e) => {
            assert_named(&e);
            return;
        }
    };
    let c = cfg.channels;
    let nw = cfg.window_len;
    let n = int_in(u, 0, 3 * nw + 64).min(4096);
    let finite_only = u.ratio(3, 4).unwrap_or(true);
    let mut x: Vec<S> = (0..n * c).map(|_| S::draw(u, finite_only)).collect();
    // huge finite samples (1e300 .. f64::MAX) one run in eight, for f64
    if S::poison().is_some() && !x.is_empty() && u.ratio(1, 8).unwrap_or(false) {
        let i = int_in(u, 0, x.len() - 1);
        let v = selfsense_fuzz::log_uniform(u, 1e300, f64::MAX);
        x[i] = S::from_f64(if u.arbitrary().unwrap_or(false) {
            v
        } else {
            -v
        });
    }
    let maxabs = x.iter().fold(0.0f64, |m, v| m.max(v.to_f64().abs()));
    let all_finite = x.iter().all(|v| v.to_f64().abs() <= MAX_SAMPLE);
    if std::env::var_os("FUZZ_DEBUG").is_some() {
        let xs: Vec<f64> = x.iter().map(|v| v.to_f64()).collect();
        eprintln!("cfg {cfg:?} custom {custom} n {n} x {xs:?}");
    }

    // Reference: the whole stream at once, contiguous, into a fresh copy.
    let mut reference = det.clone();
    let whole = Frames::interleaved(&x, c).expect("interleaved frames");
    let m = reference.outputs_for(n);
    let mut want = vec![Complex64::new(0.0, 0.0); m * c];
    let r = reference.process(&whole, &mut want);
    if !all_finite {
        let e = r.expect_err("a NaN/inf or huge sample must be rejected");
        let first = x
            .iter()
            .position(|v| !(v.to_f64().abs() <= MAX_SAMPLE))
            .unwrap();
        match e {
            CoreError::SampleTooLarge { name, index, .. } => {
                assert!(x[index].to_f64().is_finite());
                assert_eq!((name, index), ("x", first));
            }
            CoreError::NotFinite { name, index } => assert_eq!((name, index), ("x", first)),
            e => panic!("unexpected {e:?}"),
        }
        assert_eq!(
            reference.samples_seen(),
            0,
            "rejected block changed the state"
        );
        assert_eq!(reference.windows_emitted(), 0);
        return;
    }
    match r {
        Ok(k) => assert_eq!(k, m),
        Err(e) => {
            // the sums overflowed (custom weights or the Goertzel gain): refused whole
            assert!(
                matches!(e, CoreError::Overflow { name: "x", .. }),
                "finite block refused with {e:?}"
            );
            assert_eq!(
                reference.samples_seen(),
                0,
                "rejected block changed the state"
            );
            return;
        }
    }
    assert_eq!(reference.samples_seen(), n as u64);
    for z in &want {
        assert!(
            z.re.is_finite() && z.im.is_finite(),
            "an accepted block gave {z}"
        );
    }
    let _ = maxw;

    // DC rejection: a constant added to every sample (f64 only, well inside the range)
    // (where the window holds under about half a cycle the constant is left in, as
    // documented: 1 − 2|W/Σw|² < 1/4)
    if S::poison().is_some() && n >= nw && maxabs < 1e6 && !custom && dc_separable(&cfg) {
        let d = 1e3 * (1.0 + maxabs);
        let shifted: Vec<f64> = x.iter().map(|v| v.to_f64() + d).collect();
        let mut fresh = PhaseDetector::new(cfg).expect("same config");
        let mut o = vec![Complex64::new(0.0, 0.0); fresh.outputs_for(n) * c];
        fresh
            .process(&Frames::interleaved(&shifted, c).unwrap(), &mut o)
            .expect("shifted block");
        // rounding of the shifted sums: a few ulps of d per sample, times the Goertzel gain
        let g = if cfg.algorithm == Algorithm::Goertzel {
            let s = (core::f64::consts::TAU * cfg.f / cfg.fs)
                .sin()
                .abs()
                .max(1e-300);
            1.0 + nw as f64 / s
        } else {
            1.0
        };
        let tol = 64.0 * nw as f64 * f64::EPSILON * (d + maxabs) * g;
        for (a, b) in o.iter().zip(&want) {
            assert!(
                close_c(*a, *b, tol),
                "offset {d} moved {b} to {a} (tol {tol:e})"
            );
        }
    }

    // goertzel_bin on the first window of channel 0 (rectangular), without the window's
    // constant part (the detector's DC removal, written out here), is the detector's first
    // window with a rectangular Goertzel window.
    if c == 1 && n >= nw && cfg.window == WindowKind::Rectangular && !custom {
        if let Ok(z) = goertzel_bin(&x[..nw], cfg.f, cfg.fs, 0) {
            let r = cfg.f / cfg.fs;
            let big_w: Complex64 = (0..nw as u64)
                .map(|i| {
                    let (c, s) = selfsense_core::phase::unit_phasor(r, i);
                    Complex64::new(c, -s)
                })
                .sum();
            let u = big_w / nw as f64;
            let den = 1.0 - 2.0 * u.norm_sqr();
            let gain = if den >= 0.25 { 1.0 / den } else { 0.0 };
            let p = z * (nw as f64 / 2.0);
            let sum: f64 = x[..nw].iter().map(|v| v.to_f64()).sum();
            let z = (p - u * ((sum - 2.0 * (p * u.conj()).re) * gain)) * (2.0 / nw as f64);
            let mut g = PhaseDetector::new(selfsense_core::demod::DetectorConfig {
                algorithm: Algorithm::Goertzel,
                ..cfg
            })
            .expect("same config");
            let mut o = vec![Complex64::new(0.0, 0.0); g.outputs_for(nw)];
            g.process(&Frames::interleaved(&x[..nw], 1).unwrap(), &mut o)
                .unwrap();
            assert!(
                close_c(z, o[0], 1e-9 * (maxabs + 1e-300)),
                "{z} vs {}",
                o[0]
            );
        }
    }

    // The same stream in another layout, in chunks, with rejected calls in between.
    let lay = match u.arbitrary::<u8>().unwrap_or(0) % 4 {
        0 => Layout::Interleaved,
        1 => Layout::Fortran,
        2 => Layout::Padded(int_in(u, 1, 3)),
        _ => Layout::Planar(int_in(u, 1, 3)),
    };
    let bufs = layout_buffers(&x, n, c, &lay);
    let chans: Vec<Channel<'_, S>> = bufs
        .planar
        .iter()
        .zip(match lay {
            Layout::Planar(s) => core::iter::repeat(s),
            _ => core::iter::repeat(1),
        })
        .map(|(d, stride)| Channel { data: d, stride })
        .collect();
    let frames = match lay {
        Layout::Interleaved => Frames::interleaved(&bufs.flat, c),
        Layout::Fortran => Frames::strided(&bufs.flat, n, c, 1, n),
        Layout::Padded(p) => Frames::strided(&bufs.flat, n, c, c + p, 1),
        Layout::Planar(_) => Frames::planar(&chans, n),
    };
    let Ok(frames) = frames else {
        assert_eq!(n, 0, "a valid layout was refused");
        return;
    };
    let tol = 8.0 * nw as f64 * f64::EPSILON * maxabs * 4.0 + 1e-300;
    let mut got = Vec::with_capacity(m * c);
    let mut at = 0usize;
    for len in chunks(u, n) {
        let piece = frames.slice(at, at + len).expect("chunk inside the block");
        let k = det.outputs_for(len);
        // A rejected call first: output buffer one phasor short.
        if k > 0 && u.ratio(1, 4).unwrap_or(false) {
            let before = (det.samples_seen(), det.windows_emitted());
            let mut small = vec![Complex64::new(0.0, 0.0); k * c - 1];
            let e = det
                .process(&piece, &mut small)
                .expect_err("short output accepted");
            assert_named(&e);
            assert_eq!(before, (det.samples_seen(), det.windows_emitted()));
        }
        // A poisoned copy of the chunk (float types): rejected, state unchanged.
        if let (Some(p), true) = (S::poison(), len > 0 && u.ratio(1, 4).unwrap_or(false)) {
            let mut bad: Vec<S> = (0..len * c)
                .map(|j| piece.channel(j % c).data[(j / c) * piece.channel(j % c).stride])
                .collect();
            let at_bad = int_in(u, 0, bad.len() - 1);
            bad[at_bad] = p;
            let bf = Frames::interleaved(&bad, c).unwrap();
            let before = (det.samples_seen(), det.windows_emitted());
            let mut o = vec![Complex64::new(0.0, 0.0); k * c];
            let e = det
                .process(&bf, &mut o)
                .expect_err("poisoned chunk accepted");
            assert_eq!(
                e,
                selfsense_core::CoreError::NotFinite {
                    name: "x",
                    index: at_bad
                }
            );
            assert_eq!(before, (det.samples_seen(), det.windows_emitted()));
        }
        let mut o = vec![Complex64::new(0.0, 0.0); k * c + int_in(u, 0, 2)];
        let before = det.state();
        let got_k = match det.process(&piece, &mut o) {
            Ok(k) => k,
            Err(e) => {
                // another accumulation order may overflow where the whole did not
                assert!(
                    matches!(e, CoreError::Overflow { .. }),
                    "valid chunk: {e:?}"
                );
                assert_eq!(det.state(), before, "rejected chunk changed the state");
                return;
            }
        };
        assert_eq!(got_k, k);
        got.extend_from_slice(&o[..k * c]);
        at += len;
    }
    assert_eq!(at, n);
    assert_eq!(det.samples_seen(), n as u64);
    assert_eq!(got.len(), want.len());
    let gtol = if cfg.algorithm == Algorithm::Goertzel {
        // the recursion amplifies rounding by up to N / |sin ω|
        let s = (core::f64::consts::TAU * cfg.f / cfg.fs)
            .sin()
            .abs()
            .max(1e-300);
        tol * (1.0 + nw as f64 / s)
    } else {
        tol
    };
    for (i, (a, b)) in got.iter().zip(&want).enumerate() {
        assert!(
            close_c(*a, *b, gtol),
            "chunked output {i} = {a} differs from the one-block {b} (tol {gtol:e})"
        );
    }
}

/// Whether the detector removes a constant for this configuration: `1 − 2|W/Σw|² >= 1/4`,
/// `W` the window's transform at the bin.
fn dc_separable(cfg: &selfsense_core::demod::DetectorConfig) -> bool {
    let n = cfg.window_len;
    let r = cfg.f / cfg.fs;
    let (mut w_sum, mut total) = (Complex64::new(0.0, 0.0), 0.0);
    for i in 0..n {
        let w = cfg.window.weight(i, n);
        let (c, s) = selfsense_core::phase::unit_phasor(r, i as u64);
        w_sum += Complex64::new(w * c, -w * s);
        total += w;
    }
    let u = w_sum / total;
    // a margin around the threshold, where rounding may decide either way
    1.0 - 2.0 * u.norm_sqr() >= 0.25 + 1e-9
}
