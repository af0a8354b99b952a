use super::*;
use crate::calibrate::{CalibrationMap, Polynomial};
use crate::chain::Chain;
use crate::circuit::{Circuit, Supply};
use crate::control::{Biquad, LowPass1, Pid, PidConfig};
use crate::demod::{Algorithm, DetectorConfig, Frames, PhaseDetector, WindowKind};
use crate::pipeline::{Pipeline, PipelineConfig, WindowRecord};
use crate::solve::{Method, Unknown};
use alloc::vec;
use num_complex::Complex64;

/// A deterministic, non-periodic two-channel signal (xorshift noise on two tones).
fn signal(n: usize, scale: f64) -> Vec<f64> {
    let mut s = 0x2545_f491_4f6c_dd1du64;
    let mut x = Vec::with_capacity(2 * n);
    for m in 0..n {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        let noise = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        let th = core::f64::consts::TAU * crate::phase::frac_cycles(0.0123, m as u64);
        x.push(scale * (12.0 * libm::cos(th) + 0.01 * noise));
        x.push(scale * (4.0 * libm::cos(th + 0.7) + 0.01 * noise));
    }
    x
}

fn bits(z: &[Complex64]) -> Vec<(u64, u64)> {
    z.iter().map(|c| (c.re.to_bits(), c.im.to_bits())).collect()
}

fn det_run(d: &mut PhaseDetector, x: &[f64]) -> Vec<Complex64> {
    let fr = Frames::interleaved(x, 2).unwrap();
    let mut out = vec![Complex64::new(0.0, 0.0); 2 * d.outputs_for(fr.len())];
    d.process(&fr, &mut out).unwrap();
    out
}

#[test]
fn detector_resumes_bit_identically_at_any_split() {
    let x = signal(3000, 1.0);
    for alg in [
        Algorithm::TableIq,
        Algorithm::Goertzel,
        Algorithm::TableIqF32,
    ] {
        for w in [WindowKind::Rectangular, WindowKind::Hann] {
            for (n, h) in [(400, 150), (333, 333), (500, 7), (2, 1)] {
                let cfg = DetectorConfig {
                    f: 492.0,
                    fs: 40_000.0,
                    window_len: n,
                    hop: h,
                    channels: 2,
                    algorithm: alg,
                    window: w,
                };
                for p in [0usize, 1, 149, 150, 399, 400, 401, 1234, 2999, 3000] {
                    // the uninterrupted run with the same call boundaries (a window fed
                    // in two pieces is summed in another order than in one: rounding)
                    let mut u = PhaseDetector::new(cfg).unwrap();
                    let mut whole = det_run(&mut u, &x[..2 * p]);
                    whole.extend(det_run(&mut u, &x[2 * p..]));
                    let mut a = PhaseDetector::new(cfg).unwrap();
                    let mut got = det_run(&mut a, &x[..2 * p]);
                    let bytes = a.state().to_bytes();
                    let mut b = PhaseDetector::new(cfg).unwrap();
                    b.restore(&DetectorState::from_bytes(&bytes).unwrap())
                        .unwrap();
                    assert_eq!(b.samples_seen(), p as u64);
                    got.extend(det_run(&mut b, &x[2 * p..]));
                    assert_eq!(bits(&got), bits(&whole), "{alg:?} {w:?} n={n} h={h} p={p}");
                }
            }
        }
    }
}

#[test]
fn detector_refuses_foreign_or_damaged_state() {
    let cfg = DetectorConfig {
        f: 1e3,
        fs: 40e3,
        window_len: 400,
        hop: 100,
        channels: 2,
        algorithm: Algorithm::TableIq,
        window: WindowKind::Hann,
    };
    let mut a = PhaseDetector::new(cfg).unwrap();
    det_run(&mut a, &signal(650, 1.0));
    let s = a.state();
    for other in [
        DetectorConfig { hop: 200, ..cfg },
        DetectorConfig {
            f: 1e3 + 1e-9,
            ..cfg
        },
        DetectorConfig {
            window: WindowKind::Hamming,
            ..cfg
        },
        DetectorConfig {
            algorithm: Algorithm::Goertzel,
            ..cfg
        },
    ] {
        let mut b = PhaseDetector::new(other).unwrap();
        assert_eq!(b.restore(&s).unwrap_err().parameter(), "state");
        assert_eq!(b.samples_seen(), 0);
    }
    // custom weights that differ in one value
    let mut w = vec![1.0; 400];
    let c1 = PhaseDetector::with_weights(cfg, &w).unwrap().state();
    w[3] = 0.5;
    assert!(PhaseDetector::with_weights(cfg, &w)
        .unwrap()
        .restore(&c1)
        .is_err());
    let mut b = PhaseDetector::new(cfg).unwrap();
    let mut bad = s.clone();
    bad.accumulators[5][1] = f64::NAN;
    assert!(b.restore(&bad).is_err());
    let mut bad = s.clone();
    bad.windows_emitted += 1; // claims a window that is not complete
    assert!(b.restore(&bad).is_err());
    let mut bad = s.clone();
    bad.windows_emitted -= 1; // misses a complete window
    assert!(b.restore(&bad).is_err());
    assert_eq!(b.samples_seen(), 0);
    b.restore(&s).unwrap();
    assert_eq!(b.samples_seen(), 650);
}

#[test]
fn controllers_and_filters_resume_bit_identically() {
    let cfg = PidConfig {
        tf: 0.003,
        out_min: -1.0,
        out_max: 1.0,
        slew: 40.0,
        ..PidConfig::new(0.8, 5.0, 0.01, 0.01)
    };
    let ys: Vec<f64> = (0..500).map(|k| libm::sin(k as f64 * 0.05) * 0.7).collect();
    let run_pid = |p: &mut Pid, ys: &[f64]| -> Vec<u64> {
        ys.iter()
            .map(|&y| p.step(0.3, y, 0.01).u.to_bits())
            .collect()
    };
    let whole = run_pid(&mut Pid::new(cfg).unwrap(), &ys);
    for split in [0, 1, 2, 137, 499] {
        let mut a = Pid::new(cfg).unwrap();
        let mut got = run_pid(&mut a, &ys[..split]);
        let mut b = Pid::new(cfg).unwrap();
        b.restore(&PidState::from_bytes(&a.state().to_bytes()).unwrap())
            .unwrap();
        got.extend(run_pid(&mut b, &ys[split..]));
        assert_eq!(got, whole, "split {split}");
    }
    let mut manual = Pid::new(cfg).unwrap();
    manual.set_manual(0.4);
    let s = manual.state();
    let mut b = Pid::new(cfg).unwrap();
    b.restore(&s).unwrap();
    assert!(b.is_manual());
    assert!(Pid::new(PidConfig { kp: 0.81, ..cfg })
        .unwrap()
        .restore(&s)
        .is_err());

    let mut lp = LowPass1::new(5.0, 0.01).unwrap();
    let mut bq = Biquad::lowpass(3.0, 0.7, 100.0).unwrap();
    let (mut lw, mut bw) = (Vec::new(), Vec::new());
    for &y in &ys {
        lw.push(lp.step(y).to_bits());
        bw.push(bq.step(y).to_bits());
    }
    let (mut lp2, mut bq2) = (
        LowPass1::new(5.0, 0.01).unwrap(),
        Biquad::lowpass(3.0, 0.7, 100.0).unwrap(),
    );
    let (mut lg, mut bg) = (Vec::new(), Vec::new());
    for &y in &ys[..250] {
        lg.push(lp2.step(y).to_bits());
        bg.push(bq2.step(y).to_bits());
    }
    let (ls, bs) = (lp2.state(), bq2.state());
    let mut lp3 = LowPass1::new(5.0, 0.01).unwrap();
    let mut bq3 = Biquad::lowpass(3.0, 0.7, 100.0).unwrap();
    lp3.restore(&LowPass1State::from_bytes(&ls.to_bytes()).unwrap())
        .unwrap();
    bq3.restore(&BiquadState::from_bytes(&bs.to_bytes()).unwrap())
        .unwrap();
    for &y in &ys[250..] {
        lg.push(lp3.step(y).to_bits());
        bg.push(bq3.step(y).to_bits());
    }
    assert_eq!((lg, bg), (lw, bw));
    assert!(LowPass1::new(5.0, 0.02).unwrap().restore(&ls).is_err());
    assert!(Biquad::lowpass(3.1, 0.7, 100.0)
        .unwrap()
        .restore(&bs)
        .is_err());
}

fn pipeline_config(extra_tones: Vec<f64>) -> PipelineConfig {
    let (fs, hop) = (40e3, 200);
    let multi = !extra_tones.is_empty();
    PipelineConfig {
        detector: DetectorConfig {
            f: 1e3,
            fs,
            window_len: 400,
            hop,
            channels: 2,
            algorithm: Algorithm::TableIq,
            window: WindowKind::Hann,
        },
        chain_vnet: (!multi).then(Chain::seed_board),
        chain_vm: (!multi).then(Chain::seed_board),
        circuit: Circuit::SEED,
        supply: Supply::SEED,
        method: Method::Phasor(Unknown::Rs),
        calibration: Some(CalibrationMap::Polynomial(
            Polynomial::new(&[0.0, 1e9], 0.0, 1.0).unwrap(),
        )),
        filter_cutoff: Some(5.0),
        pid: Some(PidConfig {
            out_min: 0.0,
            out_max: 2.0,
            ..PidConfig::new(0.045, 0.9, 0.001, hop as f64 / fs)
        }),
        extra_tones,
    }
}

fn pipe_run(p: &mut Pipeline, x: &[f64]) -> Vec<u64> {
    let fr = Frames::interleaved(x, 2).unwrap();
    let mut r = vec![WindowRecord::default(); p.windows_for(fr.len())];
    p.process(&fr, &mut r).unwrap();
    r.iter()
        .flat_map(|w| w.to_array().map(f64::to_bits))
        .collect()
}

#[test]
fn pipeline_resumes_bit_identically_at_any_split() {
    let health = [None, Some(crate::health::HealthConfig::default())];
    for (tones, h) in [
        (vec![], health[0]),
        (vec![3_100.0], health[0]),
        (vec![], health[1]),
    ] {
        let cfg = pipeline_config(tones);
        let x = signal(4000, 300.0);
        let new = || {
            let mut p = Pipeline::new(&cfg).unwrap();
            p.set_health(h).unwrap();
            p
        };
        for p in [0usize, 1, 199, 200, 201, 399, 400, 1777, 3999] {
            let mut ref_pipe = new();
            ref_pipe.set_setpoint(0.2);
            let mut whole = pipe_run(&mut ref_pipe, &x[..2 * p]);
            whole.extend(pipe_run(&mut ref_pipe, &x[2 * p..]));
            assert_eq!(whole.len(), 19 * WindowRecord::FIELDS.len());
            let mut a = new();
            a.set_setpoint(0.2);
            let mut got = pipe_run(&mut a, &x[..2 * p]);
            let bytes = a.state().to_bytes();
            let mut b = new(); // no setpoint: the state carries it
            b.restore(&PipelineState::from_bytes(&bytes).unwrap())
                .unwrap();
            got.extend(pipe_run(&mut b, &x[2 * p..]));
            assert_eq!(got, whole, "tones {} split {p}", cfg.extra_tones.len());
            assert_eq!(
                b.last().to_array().map(f64::to_bits),
                ref_pipe.last().to_array().map(f64::to_bits)
            );
        }
    }
}

/// Hostile checkpoints that pass the checksum (re-signed after random edits, or random
/// bodies behind a valid header): parsing and restoring return errors or succeed, and
/// never panic or allocate without bound; a restored pipeline still processes.
#[test]
fn resigned_random_edits_never_panic() {
    let cfg = pipeline_config(vec![3_100.0]);
    let x = signal(1500, 300.0);
    let mut a = Pipeline::new(&cfg).unwrap();
    a.set_setpoint(0.2);
    pipe_run(&mut a, &x[..2 * 777]);
    let good = a.state().to_bytes();
    let resign = |mut b: Vec<u8>| {
        if b.len() >= 8 {
            let n = b.len() - 8;
            let sum = Fingerprint::new().bytes(&b[..n]).value();
            b[n..].copy_from_slice(&sum.to_le_bytes());
        }
        b
    };
    let mut rng = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        rng
    };
    let (mut parsed, mut restored) = (0, 0);
    for trial in 0..4000 {
        let mut b = good.clone();
        match trial % 4 {
            0 => {
                // a few random bytes anywhere after the header
                for _ in 0..1 + next() % 4 {
                    let i = 8 + (next() as usize) % (b.len() - 16);
                    b[i] = next() as u8;
                }
            }
            1 => {
                // a random word: counters, lengths, flags, floats
                let i = 8 + (next() as usize) % (b.len() - 24);
                b[i..i + 8].copy_from_slice(&next().to_le_bytes());
            }
            2 => b.truncate(8 + (next() as usize) % (b.len() - 8)),
            _ => {
                // a random body behind a valid header
                let n = (next() as usize) % 600;
                b.truncate(8);
                b.extend((0..n).map(|_| next() as u8));
                b.extend_from_slice(&[0; 8]);
            }
        }
        let b = resign(b);
        if let Ok(st) = PipelineState::from_bytes(&b) {
            parsed += 1;
            let mut p = Pipeline::new(&cfg).unwrap();
            if p.restore(&st).is_ok() {
                restored += 1;
                pipe_run(&mut p, &x[2 * 777..]);
            }
        }
    }
    // and edits of the nested detector checkpoints (re-signed at both levels), and of
    // the state values themselves, extremes included
    let extremes = [
        0,
        1,
        199,
        200,
        777,
        1000,
        u64::MAX / 2,
        u64::MAX / 2 + 1,
        u64::MAX - 1,
        u64::MAX,
    ];
    let st = a.state();
    for trial in 0..3000 {
        let mut s2 = st.clone();
        let d = &mut s2.detectors[trial % 2];
        let pick = |r: u64| {
            if r.is_multiple_of(3) {
                extremes[(r / 3) as usize % extremes.len()]
            } else {
                r % 5000
            }
        };
        d.samples_seen = pick(next());
        d.windows_emitted = pick(next());
        if trial % 5 == 0 {
            let i = (next() as usize) % d.accumulators.len();
            d.accumulators[i][(trial / 5) % 2] = f64::from_bits(next());
        }
        let mut nested = d.to_bytes();
        let i = 8 + (next() as usize) % (nested.len() - 16);
        nested[i] ^= (next() as u8) | 1;
        let nested = resign(nested);
        let _ = DetectorState::from_bytes(&nested);
        let mut p = Pipeline::new(&cfg).unwrap();
        if p.restore(&s2).is_ok() {
            restored += 1;
            pipe_run(&mut p, &x[..2 * 400]);
        }
        let mut det = PhaseDetector::new(cfg.detector).unwrap();
        if det.restore(&s2.detectors[trial % 2]).is_ok() {
            det_run(&mut det, &x[..2 * 400]);
        }
    }
    // some edits land in floats the checks cannot judge (finite accumulator values):
    // those parse and restore; the rest are refused
    assert!(
        parsed > 0 && restored > 0 && restored < 7000,
        "{parsed} {restored}"
    );
}

#[test]
fn pipeline_refuses_a_foreign_state_and_stays_unchanged() {
    let cfg = pipeline_config(vec![]);
    let x = signal(900, 300.0);
    let mut a = Pipeline::new(&cfg).unwrap();
    a.set_setpoint(0.2);
    pipe_run(&mut a, &x);
    let s = a.state();
    let mut others = vec![];
    let mut c = cfg.clone();
    c.pid.as_mut().unwrap().ki = 0.95;
    others.push(c);
    let mut c = cfg.clone();
    c.filter_cutoff = None;
    others.push(c);
    let mut c = cfg.clone();
    c.calibration = Some(CalibrationMap::Polynomial(
        Polynomial::new(&[0.0, 1.1e9], 0.0, 1.0).unwrap(),
    ));
    others.push(c);
    let mut c = cfg.clone();
    c.circuit.rm = 31.2e3;
    others.push(c);
    let mut c = cfg.clone();
    c.chain_vm.as_mut().unwrap().adc.bits = 16;
    others.push(c);
    let mut c = cfg.clone();
    c.method = Method::Phasor(Unknown::Rp);
    others.push(c);
    for c in &others {
        let mut b = Pipeline::new(c).unwrap();
        b.set_setpoint(0.1);
        pipe_run(&mut b, &x[..400]);
        let before = b.state().to_bytes();
        assert_eq!(b.restore(&s).unwrap_err().parameter(), "state");
        assert_eq!(b.state().to_bytes(), before);
    }
    // a damaged component: nothing at all changes (the detectors are checked first,
    // the controller last)
    let mut bad = s.clone();
    bad.pid.as_mut().unwrap().integral = f64::INFINITY;
    let mut b = Pipeline::new(&cfg).unwrap();
    let before = b.state().to_bytes();
    assert!(b.restore(&bad).is_err());
    assert_eq!(b.state().to_bytes(), before);
    assert!(PipelineState::from_bytes(&s.detectors[0].to_bytes()).is_err());
}
