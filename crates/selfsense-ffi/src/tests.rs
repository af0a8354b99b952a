//! The ABI called from Rust: the same records as the core's pipeline, every error path a
//! status and a message naming the parameter, and a rejected call changing nothing.
use super::*;
use core::ptr::{null, null_mut};
use selfsense_core::solve::Network;
use selfsense_core::Complex64;
use std::ffi::CStr;

const FS: f64 = 40e3;
const F: f64 = 1e3;
const N: u32 = 400;

/// Interleaved int16 codes of the seed board's network for a slowly varying Ca (Vnet 12 V
/// peak at 1000 codes per volt, Vm at its forward-model phasor), as `scripts/mcu.py` makes
/// them.
fn codes(windows: usize) -> Vec<i16> {
    let vnet = Complex64::new(12.0, 0.0);
    let net = Network::new(&Circuit::SEED, &Supply::SEED, F, vnet).unwrap();
    let n = N as usize;
    let mut x = Vec::with_capacity(2 * n * windows);
    for w in 0..windows {
        let ca = 200e-12 + 60e-12 * (w as f64 * 0.15).sin();
        let vm = net.phasors(ca).vm;
        for m in w * n..(w + 1) * n {
            let ph = core::f64::consts::TAU * F / FS * m as f64;
            let e = Complex64::new(ph.cos(), ph.sin());
            x.push((1000.0 * (vnet * e).re).round() as i16);
            x.push((1000.0 * (vm * e).re).round() as i16);
        }
    }
    x
}

/// The records' bits (NaN equals NaN).
fn bits(r: &[SsRecord]) -> Vec<[u64; 13]> {
    r.iter().map(|r| r.to_array().map(f64::to_bits)).collect()
}

fn control_config() -> SsConfig {
    let mut c = SsConfig::defaults(FS, F, N);
    c.filter_cutoff = 50.0;
    c.has_pid = 1;
    // gains in V/F: 10 pF of error is 20 V proportional
    (c.kp, c.ki, c.kd, c.out_min, c.out_max) = (2e12, 5e13, 1e9, 0.0, 6000.0);
    c.setpoint = 230e-12;
    c
}

fn new(cfg: &SsConfig) -> (c_int, *mut SsPipeline, String) {
    let mut p = null_mut();
    let mut msg = [0 as c_char; 256];
    let st = unsafe { ss_pipeline_new(cfg, &mut p, msg.as_mut_ptr(), msg.len()) };
    let m = unsafe { CStr::from_ptr(msg.as_ptr()) };
    (st, p, m.to_str().unwrap().to_owned())
}

fn last_error(p: *const SsPipeline) -> String {
    let mut buf = [0 as c_char; 512];
    let n = unsafe { ss_pipeline_last_error(p, buf.as_mut_ptr(), buf.len()) };
    let s = unsafe { CStr::from_ptr(buf.as_ptr()) }
        .to_str()
        .unwrap()
        .to_owned();
    assert_eq!(n, s.len());
    s
}

fn process(p: *mut SsPipeline, x: &[i16], out: &mut [SsRecord]) -> (c_int, usize) {
    let mut written = usize::MAX;
    let st = unsafe {
        ss_pipeline_process_i16(
            p,
            x.as_ptr(),
            x.len() / 2,
            out.as_mut_ptr(),
            out.len(),
            &mut written,
        )
    };
    (st, written)
}

#[test]
fn the_records_are_the_core_pipelines() {
    let cfg = control_config();
    let x = codes(12);
    // the core's pipeline on the same codes
    let mut core = Pipeline::new(&cfg.to_core().unwrap()).unwrap();
    core.set_setpoint(cfg.setpoint);
    let mut want = vec![WindowRecord::default(); 12];
    let fr = Frames::interleaved(&x, 2).unwrap();
    assert_eq!(core.process(&fr, &mut want).unwrap(), 12);
    // the ABI on the whole block: the same arithmetic
    let (st, p, msg) = new(&cfg);
    assert_eq!((st, msg.as_str()), (SS_OK, ""));
    let mut all = vec![SsRecord::default(); 12];
    assert_eq!(process(p, &x, &mut all), (SS_OK, 12));
    assert_eq!(all, want);
    unsafe { ss_pipeline_free(p) };
    // in uneven blocks (the I/Q sums split at other samples: the last bits may differ)
    let (_, p, _) = new(&cfg);
    let mut got = Vec::new();
    let mut i = 0;
    for size in [1usize, 399, 0, 1234, 7, 800].iter().cycle() {
        if i >= x.len() / 2 {
            break;
        }
        let e = (i + size).min(x.len() / 2);
        let block = &x[2 * i..2 * e];
        let need = unsafe { ss_pipeline_outputs_for(p, e - i) };
        let mut out = vec![SsRecord::default(); need];
        assert_eq!(process(p, block, &mut out), (SS_OK, need));
        got.extend_from_slice(&out);
        i = e;
    }
    assert_eq!(got.len(), 12);
    let scale = want.iter().map(|r| r.command.abs()).fold(0.0, f64::max);
    for (g, w) in got.iter().zip(&want) {
        assert!((g.ca - w.ca).abs() <= 1e-12 * w.ca, "{} {}", g.ca, w.ca);
        assert!((g.command - w.command).abs() <= 1e-12 * scale);
    }
    assert!(want.iter().all(|r| r.status as u32 & 0xff == 0));
    assert!(scale > 10.0 && want.iter().any(|r| r.command < scale));
    assert!(
        (want[0].ca - 200e-12).abs() < 1e-3 * 200e-12,
        "{}",
        want[0].ca
    );
    let mut last = SsRecord::default();
    assert_eq!(unsafe { ss_pipeline_last(p, &mut last) }, SS_OK);
    assert_eq!(last, want[11]);
    unsafe { ss_pipeline_free(p) };
}

#[test]
fn a_small_buffer_is_refused_and_changes_nothing() {
    let cfg = control_config();
    let x = codes(6);
    let (_, a, _) = new(&cfg);
    let (_, b, _) = new(&cfg);
    let mut ra = vec![SsRecord::default(); 6];
    assert_eq!(process(a, &x, &mut ra), (SS_OK, 6));
    let mut small = vec![SsRecord::default(); 5];
    assert_eq!(process(b, &x, &mut small), (SS_ERR_CAPACITY, 0));
    assert!(small.iter().all(|r| *r == SsRecord::default()));
    let m = last_error(b);
    assert!(
        m.contains("capacity = 5") && m.contains("completes 6"),
        "{m}"
    );
    // NULL out with capacity 0 is the same refusal when windows complete
    let mut w = 9usize;
    let st = unsafe { ss_pipeline_process_i16(b, x.as_ptr(), x.len() / 2, null_mut(), 0, &mut w) };
    assert_eq!((st, w), (SS_ERR_CAPACITY, 0));
    let mut rb = vec![SsRecord::default(); 6];
    assert_eq!(process(b, &x, &mut rb), (SS_OK, 6));
    assert_eq!(bits(&ra), bits(&rb));
    assert_eq!(last_error(b), "");
    unsafe { (ss_pipeline_free(a), ss_pipeline_free(b)) };
}

#[test]
fn configuration_errors_name_the_parameter() {
    let base = SsConfig::defaults(FS, F, N);
    type Case = (fn(&mut SsConfig), c_int, &'static str);
    let cases: Vec<Case> = vec![
        (|c| c.window_length = 1, SS_ERR_CONFIG, "window_length = 1"),
        (|c| c.f = 20e3, SS_ERR_CONFIG, "f = 20000"),
        (|c| c.fs = 0.0, SS_ERR_CONFIG, "fs = 0"),
        (|c| c.hop = 0, SS_ERR_CONFIG, "hop = 0"),
        (|c| c.hop = N + 1, SS_ERR_CONFIG, "hop = 401"),
        (|c| c.algorithm = 9, SS_ERR_CONFIG, "algorithm = 9"),
        (|c| c.window = 7, SS_ERR_CONFIG, "window = 7"),
        (|c| c.method = 5, SS_ERR_CONFIG, "method = 5"),
        (
            |c| (c.window, c.window_beta) = (SS_WINDOW_KAISER, -1.0),
            SS_ERR_CONFIG,
            "beta = -1",
        ),
        (|c| c.circuit.rm = -1.0, SS_ERR_CONFIG, "rm = -1"),
        (|c| c.supply.cf = f64::NAN, SS_ERR_CONFIG, "cf = NaN"),
        (
            |c| c.filter_cutoff = f64::INFINITY,
            SS_ERR_CONFIG,
            "filter_cutoff = inf",
        ),
        (
            |c| (c.has_pid, c.out_min, c.out_max) = (1, 1.0, 0.0),
            SS_ERR_CONFIG,
            "out_max = 0",
        ),
        (
            |c| (c.has_pid, c.kp) = (1, f64::NAN),
            SS_ERR_CONFIG,
            "kp = NaN",
        ),
    ];
    for (edit, status, text) in cases {
        let mut c = base;
        edit(&mut c);
        let (st, p, msg) = new(&c);
        assert_eq!(st, status, "{msg}");
        assert!(p.is_null());
        assert!(msg.starts_with(text), "{msg:?} should start with {text:?}");
    }
    // negative or NaN cutoffs mean no filter; Kaiser with a valid beta builds
    for c in [
        SsConfig {
            filter_cutoff: -1.0,
            ..base
        },
        SsConfig {
            filter_cutoff: f64::NAN,
            ..base
        },
        SsConfig {
            window: SS_WINDOW_KAISER,
            window_beta: 8.0,
            ..base
        },
    ] {
        let (st, p, msg) = new(&c);
        assert_eq!((st, msg.as_str()), (SS_OK, ""));
        unsafe { ss_pipeline_free(p) };
    }
}

#[test]
fn every_algorithm_builds() {
    for (a, name) in [
        (SS_ALGORITHM_IQ, "iq"),
        (SS_ALGORITHM_GOERTZEL, "goertzel"),
        (SS_ALGORITHM_IQ_F32, "iq_f32"),
        (SS_ALGORITHM_IQ_Q15, "iq_q15"),
    ] {
        let c = SsConfig {
            algorithm: a,
            ..SsConfig::defaults(FS, F, N)
        };
        let (st, p, msg) = new(&c);
        assert_eq!((st, msg.as_str()), (SS_OK, ""), "{name}");
        assert!(!p.is_null());
        unsafe { ss_pipeline_free(p) };
    }
}

#[test]
fn null_and_misaligned_pointers_are_statuses() {
    let cfg = SsConfig::defaults(FS, F, N);
    let mut p = null_mut();
    assert_eq!(
        unsafe { ss_pipeline_new(null(), &mut p, null_mut(), 0) },
        SS_ERR_NULL
    );
    assert!(p.is_null());
    assert_eq!(
        unsafe { ss_pipeline_new(&cfg, null_mut(), null_mut(), 0) },
        SS_ERR_NULL
    );
    let mut msg = [1 as c_char; 4];
    assert_eq!(
        unsafe { ss_pipeline_new(null(), &mut p, msg.as_mut_ptr(), msg.len()) },
        SS_ERR_NULL
    );
    assert_eq!(unsafe { CStr::from_ptr(msg.as_ptr()) }.to_bytes(), b"cfg");
    let (_, p, _) = new(&cfg);
    let x = codes(2);
    let mut out = vec![SsRecord::default(); 2];
    let mut w = 7usize;
    let call = |p, codes, pairs, out, cap, w| unsafe {
        ss_pipeline_process_i16(p, codes, pairs, out, cap, w)
    };
    assert_eq!(
        call(null_mut(), x.as_ptr(), 800, out.as_mut_ptr(), 2, &mut w),
        SS_ERR_NULL
    );
    assert_eq!(w, 0);
    w = 7;
    assert_eq!(
        call(p, null(), 800, out.as_mut_ptr(), 2, &mut w),
        SS_ERR_NULL
    );
    assert_eq!(w, 0);
    assert_eq!(last_error(p), "codes is NULL");
    assert_eq!(call(p, x.as_ptr(), 800, null_mut(), 2, &mut w), SS_ERR_NULL);
    assert_eq!(last_error(p), "out is NULL");
    assert_eq!(
        call(p, x.as_ptr(), 800, out.as_mut_ptr(), 2, null_mut()),
        SS_ERR_NULL
    );
    assert_eq!(last_error(p), "written is NULL");
    let odd = unsafe { x.as_ptr().cast::<u8>().add(1).cast::<i16>() };
    assert_eq!(call(p, odd, 10, out.as_mut_ptr(), 2, &mut w), SS_ERR_INPUT);
    assert_eq!(last_error(p), "codes is not aligned to 2 bytes");
    assert_eq!(
        call(p, x.as_ptr(), usize::MAX / 2, out.as_mut_ptr(), 2, &mut w),
        SS_ERR_INPUT
    );
    assert!(last_error(p).starts_with("pairs = "));
    // codes and records in the same memory
    let mut shared = vec![SsRecord::default(); 40]; // room for 1040 code pairs
    let as_codes = shared.as_ptr().cast::<i16>();
    assert_eq!(
        call(p, as_codes, 1000, shared.as_mut_ptr(), 40, &mut w),
        SS_ERR_INPUT
    );
    assert_eq!(last_error(p), "codes and out overlap in memory");
    // NULL codes with no pairs: nothing to do
    assert_eq!(call(p, null(), 0, null_mut(), 0, &mut w), SS_OK);
    assert_eq!(w, 0);
    // after all that, the pipeline is where it started
    assert_eq!(process(p, &x, &mut out), (SS_OK, 2));
    let (_, q, _) = new(&cfg);
    let mut fresh = vec![SsRecord::default(); 2];
    assert_eq!(process(q, &x, &mut fresh), (SS_OK, 2));
    assert_eq!(bits(&out), bits(&fresh));
    // handle-less calls
    assert_eq!(unsafe { ss_pipeline_outputs_for(null(), 1000) }, 0);
    assert_eq!(
        unsafe { ss_pipeline_set_setpoint(null_mut(), 1.0) },
        SS_ERR_NULL
    );
    assert_eq!(unsafe { ss_pipeline_reset(null_mut()) }, SS_ERR_NULL);
    assert_eq!(unsafe { ss_pipeline_last(p, null_mut()) }, SS_ERR_NULL);
    assert_eq!(unsafe { ss_pipeline_last_error(null(), null_mut(), 0) }, 0);
    unsafe { ss_config_default(null_mut(), FS, F, N) };
    unsafe {
        (
            ss_pipeline_free(null_mut()),
            ss_pipeline_free(p),
            ss_pipeline_free(q),
        )
    };
}

#[test]
fn reset_and_setpoint() {
    let cfg = control_config();
    let x = codes(4);
    let (_, p, _) = new(&cfg);
    let mut a = vec![SsRecord::default(); 4];
    assert_eq!(process(p, &x, &mut a), (SS_OK, 4));
    assert_eq!(unsafe { ss_pipeline_reset(p) }, SS_OK);
    let mut b = vec![SsRecord::default(); 4];
    assert_eq!(process(p, &x, &mut b), (SS_OK, 4));
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(unsafe { ss_pipeline_set_setpoint(p, 250e-12) }, SS_OK);
    assert_eq!(process(p, &x[..2 * N as usize], &mut b), (SS_OK, 1));
    assert_eq!(b[0].setpoint, 250e-12);
    unsafe { ss_pipeline_free(p) };
}

#[test]
fn the_last_error_is_cut_to_the_buffer() {
    let mut c = SsConfig::defaults(FS, F, N);
    c.window_length = 1;
    let (_, _, full) = new(&c);
    let mut p = null_mut();
    let mut small = [0x55 as c_char; 8];
    let n = unsafe { ss_pipeline_new(&c, &mut p, small.as_mut_ptr(), small.len()) };
    assert_eq!(n, SS_ERR_CONFIG);
    assert_eq!(
        unsafe { CStr::from_ptr(small.as_ptr()) }.to_bytes(),
        &full.as_bytes()[..7]
    );
    let (_, p, _) = new(&SsConfig::defaults(FS, F, N));
    let x = codes(1);
    let mut w = 0;
    let st = unsafe { ss_pipeline_process_i16(p, x.as_ptr(), 400, null_mut(), 0, &mut w) };
    assert_eq!(st, SS_ERR_CAPACITY);
    let len = unsafe { ss_pipeline_last_error(p, null_mut(), 0) };
    assert_eq!(len, last_error(p).len());
    unsafe { ss_pipeline_free(p) };
}

#[test]
fn status_messages_are_static_strings() {
    for s in -8..=1 {
        let m = unsafe { CStr::from_ptr(ss_status_message(s)) }
            .to_str()
            .unwrap();
        assert_eq!(m == "unknown status", !(-7..=0).contains(&s), "{s}: {m}");
    }
    assert_eq!(ss_abi_version(), SS_ABI_VERSION);
}

#[test]
fn the_allocation_estimate_covers_the_tables() {
    let d = SsConfig::defaults(FS, F, N).to_core().unwrap().detector;
    assert_eq!(estimated_bytes(&d), Some(400 * 40 + 128));
    let huge = DetectorConfig {
        window_len: usize::MAX,
        ..d
    };
    assert_eq!(estimated_bytes(&huge), None);
    assert!(matches!(
        probe(&huge),
        Err(Error::Alloc { bytes: usize::MAX })
    ));
}
