//! The fused pipeline (codes → phasors → de-embedding → solve or multi-tone fit →
//! calibration → low-pass → PID) and its rayon batch, on arbitrary configurations,
//! streams and chunkings.
//!
//! Contract checked:
//! * `Pipeline::new` succeeds or names the bad parameter;
//! * every record is consistent with its status: a failed solve (non-zero low byte) has
//!   NaN `ca`, `rs`, `rp`, `x` and `x_filtered`; an `Ok` one a positive finite `ca` and
//!   `x = calibration(ca)`; with a controller the command is never NaN;
//! * chunking invariance: the phasors of every window are those of the stream fed at once
//!   (to rounding), the window count is the same;
//! * a rejected call (NaN/inf sample, a finite one beyond 1e300, wrong channel count, a
//!   window whose sums overflow) leaves the pipeline as it was: it then produces bit for
//!   bit what an untouched copy produces;
//! * `process_batch` on copies gives bit for bit what `process` gives;
//! * `last()` is the last record;
//! * all of it with the health monitor on (arbitrary thresholds) on half the runs.
#![no_main]
use libfuzzer_sys::fuzz_target;
use num_complex::Complex64;
use selfsense_core::control::PidConfig;
use selfsense_core::demod::{Frames, Sample, MAX_SAMPLE};
use selfsense_core::health::HealthConfig;
use selfsense_core::pipeline::{process_batch, Pipeline, PipelineConfig, WindowRecord};
use selfsense_core::solve::Network;
use selfsense_core::state::Checkpoint;
use selfsense_core::CoreError;
use selfsense_fuzz::sample::FuzzSample;
use selfsense_fuzz::{
    assert_named, chunks, close_c, finite_f64, int_in, log_uniform, physical, same,
};

fuzz_target!(|data: &[u8]| {
    let mut u = arbitrary::Unstructured::new(data);
    let i16_codes = u.arbitrary::<bool>().unwrap_or(false);
    let cfg = config(&mut u);
    if std::env::var_os("FUZZ_DEBUG").is_some() {
        eprintln!("{cfg:?}");
    }
    let mut pipe = match Pipeline::new(&cfg) {
        Ok(p) => p,
        Err(e) => return assert_named(&e),
    };
    // the health monitor (its records, hold and safe state) on half the runs
    if u.arbitrary().unwrap_or(false) {
        let h = health(&mut u);
        if let Err(e) = pipe.set_health(Some(h)) {
            return assert_named(&e);
        }
        pipe.set_drive(finite_f64(&mut u, 1e4));
    }
    let setpoint = if u.ratio(1, 8).unwrap_or(false) {
        selfsense_fuzz::any_f64(&mut u)
    } else {
        finite_f64(&mut u, 1.0)
    };
    pipe.set_setpoint(setpoint);
    // a bounded amount of work per input: every completed window feeds the N/H open
    // windows of every tone (a 1322-sample window at hop 2 with six tones took 30 s an
    // input under the fuzzer's instrumentation, linear in that work, not a hang), so the
    // windows completed are at most 64 and at most 20 000 window-pieces in all
    let hop = cfg.detector.hop.max(1);
    let open = cfg.detector.window_len.div_ceil(hop) * (1 + cfg.extra_tones.len());
    let windows = (20_000 / open.max(1)).clamp(1, 64);
    let n = int_in(&mut u, 0, 3 * cfg.detector.window_len + 32)
        .min(3000)
        .min(cfg.detector.window_len + windows * hop);
    let x = stream(&mut u, &cfg, n);
    if i16_codes {
        let xi: Vec<i16> = x
            .iter()
            .map(|v| v.clamp(-32768.0, 32767.0) as i16)
            .collect();
        run(&mut u, &cfg, pipe, &xi, setpoint);
    } else {
        run(&mut u, &cfg, pipe, &x, setpoint);
    }
});

fn config(u: &mut arbitrary::Unstructured<'_>) -> PipelineConfig {
    let mut detector = selfsense_fuzz::detector_config(u, Some(2));
    if u.ratio(1, 16).unwrap_or(false) {
        detector.channels = int_in(u, 0, 3);
    }
    let extra = if u.ratio(1, 4).unwrap_or(false) {
        int_in(u, 1, 8)
    } else {
        0
    };
    let extra_tones = (0..extra)
        .map(|_| {
            if u.ratio(1, 8).unwrap_or(false) {
                selfsense_fuzz::any_f64(u)
            } else {
                detector.fs * log_uniform(u, 1e-6, 0.4999)
            }
        })
        .collect();
    let dt = detector.hop as f64 / detector.fs;
    let pid = if u.arbitrary().unwrap_or(false) {
        let mut p = PidConfig::new(
            finite_f64(u, 1e9),
            finite_f64(u, 1e9),
            finite_f64(u, 1e3),
            dt,
        );
        if u.ratio(1, 8).unwrap_or(false) {
            p.dt = physical(u, 1e-9, 1.0);
        }
        if u.arbitrary().unwrap_or(false) {
            p.out_min = 0.0;
            p.out_max = physical(u, 1.0, 1e4);
        }
        Some(p)
    } else {
        None
    };
    PipelineConfig {
        detector,
        chain_vnet: if u.arbitrary().unwrap_or(false) {
            Some(selfsense_fuzz::chain(u))
        } else {
            None
        },
        chain_vm: if u.arbitrary().unwrap_or(false) {
            Some(selfsense_fuzz::chain(u))
        } else {
            None
        },
        circuit: selfsense_fuzz::circuit(u),
        supply: selfsense_fuzz::supply(u),
        method: if extra > 0 && u.ratio(7, 8).unwrap_or(true) {
            selfsense_core::solve::Method::Phasor(selfsense_core::solve::Unknown::Rs)
        } else {
            selfsense_fuzz::method(u)
        },
        calibration: if u.arbitrary().unwrap_or(false) {
            selfsense_fuzz::calibration(u)
        } else {
            None
        },
        filter_cutoff: if u.arbitrary().unwrap_or(false) {
            Some(physical(u, 1e-3, 1e6))
        } else {
            None
        },
        pid,
        extra_tones,
    }
}

/// Health-monitor thresholds: the defaults, each perturbed over its physical range, or (one
/// in eight) an arbitrary value that validation must refuse by name.
fn health(u: &mut arbitrary::Unstructured<'_>) -> HealthConfig {
    let mut h = HealthConfig::default();
    let pick = |u: &mut arbitrary::Unstructured<'_>, v: &mut f64| {
        if u.ratio(1, 8).unwrap_or(false) {
            *v = selfsense_fuzz::any_f64(u);
        } else if u.arbitrary().unwrap_or(false) {
            let x = *v;
            *v = if x.is_finite() && x > 0.0 {
                physical(u, x / 100.0, x * 100.0)
            } else {
                x
            };
        }
    };
    for v in [
        &mut h.clip_fraction,
        &mut h.stuck_span,
        &mut h.transient_crest,
        &mut h.open_ca,
        &mut h.short_impedance,
        &mut h.max_tan_delta,
        &mut h.jump_floor,
        &mut h.rs_rise,
        &mut h.drift_fraction,
        &mut h.zero_command,
        &mut h.drift_settle,
        &mut h.ramp_rate,
    ] {
        pick(u, v);
    }
    h.clear_windows = int_in(u, 0, 20) as u32;
    h.baseline_windows = int_in(u, 0, 40) as u32;
    h.hold_mask = u.arbitrary().unwrap_or(h.hold_mask);
    h.safe_mask = u.arbitrary().unwrap_or(h.safe_mask);
    h.latch = u.arbitrary().unwrap_or(true);
    h
}

/// `n` two-channel frames: a physical measurement (the forward model's Vnet and Vm at
/// every tone, through the chains, plus noise) or arbitrary values.
fn stream(u: &mut arbitrary::Unstructured<'_>, cfg: &PipelineConfig, n: usize) -> Vec<f64> {
    if u.ratio(1, 3).unwrap_or(false) {
        // arbitrary finite values, kept within the detector's limit on most runs
        let wild = u.ratio(1, 8).unwrap_or(false);
        return (0..2 * n)
            .map(|_| f64::draw(u, true))
            .map(|v| {
                if wild {
                    v
                } else {
                    v.clamp(-MAX_SAMPLE, MAX_SAMPLE)
                }
            })
            .collect();
    }
    let ca = log_uniform(u, 1e-12, 1e-8);
    let noise = if u.arbitrary().unwrap_or(false) {
        0.0
    } else {
        log_uniform(u, 1e-9, 1e-1)
    };
    let mut x = vec![0.0; 2 * n];
    for &f in core::iter::once(&cfg.detector.f).chain(&cfg.extra_tones) {
        let Ok(net) = Network::new(&cfg.circuit, &cfg.supply, f, Complex64::new(12.0, 0.0)) else {
            continue;
        };
        let vm = net.phasors(ca).vm;
        let to_codes = |c: &Option<selfsense_core::chain::Chain>, z: Complex64| {
            c.map_or(z, |c| z * c.response(f) / c.adc.lsb())
        };
        let z = [
            to_codes(&cfg.chain_vnet, Complex64::new(12.0, 0.0)),
            to_codes(&cfg.chain_vm, vm),
        ];
        let r = f / cfg.detector.fs;
        for k in 0..n {
            let (c, s) = selfsense_core::phase::unit_phasor(r, k as u64);
            for ch in 0..2 {
                x[2 * k + ch] += z[ch].re * c - z[ch].im * s;
            }
        }
    }
    for v in x.iter_mut() {
        *v += noise * finite_f64(u, 1.0) * v.abs().max(1.0);
        if !v.is_finite() {
            *v = 0.0;
        }
    }
    x
}

fn check_record(r: &WindowRecord, cfg: &PipelineConfig, setpoint: f64) {
    let solve_status = (r.status as u32) & 0xff; // (as u16 saturates: bit 16 is CALIBRATION_OVERFLOW)
    if solve_status != 0 {
        assert!(
            r.ca.is_nan()
                && r.rs.is_nan()
                && r.rp.is_nan()
                && r.x.is_nan()
                && r.x_filtered.is_nan(),
            "failed window with numbers: {r:?}"
        );
    } else {
        assert!(r.ca > 0.0 && r.ca.is_finite(), "Ok window with ca {}", r.ca);
        let want = cfg.calibration.map_or(r.ca, |c| c.eval(r.ca));
        assert!(same(r.x, want), "x {} vs calibration(ca) {want}", r.x);
        if cfg.filter_cutoff.is_none() {
            assert!(same(r.x_filtered, r.x));
        }
    }
    assert!(same(r.setpoint, setpoint));
    if cfg.pid.is_some() {
        assert!(!r.command.is_nan(), "controller gave a NaN command: {r:?}");
    } else {
        assert!(r.command.is_nan());
    }
}

/// The records of `x`, or `None` when the block is refused because a window's sums
/// overflow (then the pipeline must be exactly where it was).
fn feed<S: Sample>(p: &mut Pipeline, x: &[S]) -> Option<Vec<WindowRecord>> {
    let f = Frames::interleaved(x, 2).expect("two channels");
    let mut rec = vec![WindowRecord::default(); p.windows_for(f.len())];
    let before = p.clone();
    match p.process(&f, &mut rec) {
        Ok(m) => {
            assert_eq!(m, rec.len());
            Some(rec)
        }
        Err(e) => {
            assert!(
                matches!(e, CoreError::Overflow { name: "x", .. }),
                "finite stream refused: {e:?}"
            );
            assert_same_state(p, &before);
            None
        }
    }
}

/// `p` and `q` are in the same state: the same stream position and last record, and the
/// same records for the same next block.
fn assert_same_state(p: &Pipeline, q: &Pipeline) {
    assert_eq!(p.detector().samples_seen(), q.detector().samples_seen());
    assert_eq!(
        p.last().to_array().map(f64::to_bits),
        q.last().to_array().map(f64::to_bits),
        "a rejected call changed the last record"
    );
    assert!(
        p.state().to_bytes() == q.state().to_bytes(),
        "a rejected call changed the state"
    );
}

fn run<S: FuzzSample>(
    u: &mut arbitrary::Unstructured<'_>,
    cfg: &PipelineConfig,
    pipe: Pipeline,
    x: &[S],
    sp: f64,
) {
    let n = x.len() / 2;
    let maxabs = x.iter().fold(0.0f64, |m, v| m.max(v.to_f64().abs()));
    // samples beyond the detector's limit: refused naming the first, nothing changed
    if let Some(first) = x.iter().position(|v| !(v.to_f64().abs() <= MAX_SAMPLE)) {
        let mut p = pipe.clone();
        let f = Frames::interleaved(x, 2).unwrap();
        let e = p.process(&f, &mut []).expect_err("a huge sample accepted");
        assert!(
            matches!(e, CoreError::SampleTooLarge { name: "x", index, .. } if index == first),
            "{e:?}, first bad sample {first}"
        );
        assert_same_state(&p, &pipe);
        return;
    }
    // the whole stream at once
    let mut whole = pipe.clone();
    let Some(want) = feed(&mut whole, x) else {
        return;
    };
    for r in &want {
        check_record(r, cfg, sp);
    }
    if let Some(r) = want.last() {
        assert_eq!(
            whole.last().to_array().map(f64::to_bits),
            r.to_array().map(f64::to_bits)
        );
    }
    // the batch on two copies is the serial run, bit for bit
    if u.ratio(1, 4).unwrap_or(false) {
        let mut batch = vec![pipe.clone(), pipe.clone()];
        let f = Frames::interleaved(x, 2).unwrap();
        let mut r0 = vec![WindowRecord::default(); want.len()];
        let mut r1 = vec![WindowRecord::default(); want.len()];
        process_batch(&mut batch, &[f, f], &mut [&mut r0[..], &mut r1[..]]).expect("batch");
        for (a, b) in r0.iter().chain(&r1).zip(want.iter().chain(&want)) {
            assert_eq!(
                a.to_array().map(f64::to_bits),
                b.to_array().map(f64::to_bits),
                "batch differs"
            );
        }
    }
    // in chunks, with rejected calls in between
    let mut p = pipe;
    let mut got = Vec::new();
    let mut at = 0;
    for len in chunks(u, n) {
        let piece = &x[2 * at..2 * (at + len)];
        let untouched = (len > 0 && u.ratio(1, 4).unwrap_or(false)).then(|| p.clone());
        if untouched.is_some() {
            let mut bad = piece.to_vec();
            let e = if let Some(poison) = S::poison() {
                let i = int_in(u, 0, bad.len() - 1);
                bad[i] = poison;
                p.process(&Frames::interleaved(&bad, 2).unwrap(), &mut [])
                    .expect_err("NaN accepted")
            } else {
                p.process(&Frames::interleaved(&bad, 1).unwrap(), &mut [])
                    .expect_err("one channel accepted")
            };
            assert_eq!(e.parameter(), "x");
            assert_named(&e);
        }
        if let Some(t) = &untouched {
            assert_same_state(&p, t);
        }
        let Some(r) = feed(&mut p, piece) else {
            return;
        };
        if let Some(mut t) = untouched {
            // after the rejected call p must behave exactly like the copy taken before it
            let rt = feed(&mut t, piece).expect("the same block");
            for (a, b) in r.iter().zip(&rt) {
                assert_eq!(
                    a.to_array().map(f64::to_bits),
                    b.to_array().map(f64::to_bits),
                    "rejected call changed the state"
                );
            }
        }
        got.extend(r);
        at += len;
    }
    assert_eq!(got.len(), want.len(), "window count depends on chunking");
    let k = |c: &Option<selfsense_core::chain::Chain>| {
        c.map_or(1.0, |c| c.adc.lsb() / c.response(cfg.detector.f).norm())
    };
    let nw = cfg.detector.window_len as f64;
    for (a, b) in got.iter().zip(&want) {
        check_record(a, cfg, sp);
        let base = 32.0 * nw * f64::EPSILON * maxabs;
        let g = if cfg.detector.algorithm == selfsense_core::demod::Algorithm::Goertzel {
            let s = (core::f64::consts::TAU * cfg.detector.f / cfg.detector.fs)
                .sin()
                .abs()
                .max(1e-300);
            1.0 + nw / s
        } else {
            1.0
        };
        for (za, zb, kk) in [
            (a.vnet, b.vnet, k(&cfg.chain_vnet)),
            (a.vm, b.vm, k(&cfg.chain_vm)),
        ] {
            let tol = base * g * kk + 1e-300;
            assert!(
                close_c(za, zb, tol) || !(tol.is_finite()),
                "phasor {za} vs {zb} (tol {tol:e})"
            );
        }
    }
}
