use super::tail::solve4;
use super::*;
use crate::chain::Chain;
use crate::circuit::{Circuit, Supply};
use crate::demod::Frames;
use num_complex::Complex64;

fn sensing() -> Sensing {
    let c = Circuit::SEED;
    let s = Supply::SEED;
    let ch = Chain::seed_board();
    Sensing::new(&c, &s, 1e3, [Some(ch), Some(ch)], &[1e3 / 40e3], 400, 400)
}

/// The defaults without the tail and DC tests (for the tests that feed ramps, whose
/// tails and means are not a transducer's).
fn whole_windows() -> HealthConfig {
    HealthConfig {
        tail_periods: f64::INFINITY,
        leak_conductance: f64::INFINITY,
        dc_loss_fraction: 0.0,
        ..HealthConfig::default()
    }
}

fn view(vnet: Complex64, vm: Complex64, ca: f64) -> WindowView {
    WindowView {
        vnet,
        vm,
        vm_tones: [Complex64::new(0.0, 0.0); MAX_TONES],
        ca,
        rs: 1.0,
        g: f64::NAN,
        rs_sigma: f64::NAN,
        command: 0.0,
        start: 0,
        dt: 0.01,
    }
}

/// Exact Vm phasor of the network for a transducer Rs + (Ca ∥ Rp).
fn vm_for(h: &Sensing, rs: f64, ca: f64, rp: f64) -> Complex64 {
    let w = h.omega;
    let yd = Complex64::new(1.0 / rp, w * ca);
    let za = rs + yd.inv() + h.zsup;
    let zt = Complex64::new(0.0, -1.0 / (w * h.circuit.ct));
    let zj = za * zt / (za + zt);
    let im = Complex64::new(12.0, 0.0) / (h.circuit.rm + zj);
    im * h.circuit.rm
}

/// Feed 400 frames ramping from `lo` to `hi` on both channels.
fn feed(m: &mut HealthMonitor, lo: f64, hi: f64) {
    let mut x = [0.0f64; 800];
    for i in 0..400 {
        let v = lo + (hi - lo) * (i as f64 / 399.0);
        x[2 * i] = v;
        x[2 * i + 1] = v;
    }
    m.observe(&Frames::interleaved(&x, 2).unwrap(), 0);
}

/// Feed 400 frames of `2048 + Re(z·e^{jωs})` (absolute samples from `start`) on both
/// channels, with `spike` codes added to sample 200 of the Vm channel.
fn feed_sine(m: &mut HealthMonitor, z: Complex64, start: u64, spike: f64) {
    let mut x = [0.0f64; 800];
    for i in 0..400 {
        let (c, s) = crate::phase::unit_phasor(1.0 / 40.0, start + i as u64);
        let v = 2048.0 + (z * Complex64::new(c, s)).re;
        x[2 * i] = v;
        x[2 * i + 1] = v + if i == 200 { spike } else { 0.0 };
    }
    m.observe(&Frames::interleaved(&x, 2).unwrap(), start);
}

#[test]
fn network_faults_from_the_impedance() {
    let h = sensing();
    let mut m = HealthMonitor::new(whole_windows(), h).unwrap();
    let vnet = Complex64::new(12.0, 0.0);
    let cases = [
        (1.0, 200e-12, f64::INFINITY, 0),
        (1.0, 200e-12, 1e6, faults::BREAKDOWN), // tan δ = 0.80
        (1.0, 200e-12, 1e8, 0),                 // tan δ = 0.008
        (1.0, 2e-12, f64::INFINITY, faults::OPEN),
        (1.0, 200e-12, 20.0, faults::SHORT),
    ];
    for (rs, ca, rp, want) in cases {
        let vm = vm_for(&h, rs, ca, rp);
        let z = m.impedance(vnet, vm);
        let exact = rs + Complex64::new(1.0 / rp, h.omega * ca).inv();
        assert!((z - exact).norm() < 1e-6 * exact.norm(), "{z} {exact}");
        feed(&mut m, 1900.0, 2200.0);
        let got = m.classify(&view(vnet, vm, ca)) & faults::ALL;
        assert_eq!(got & want, want, "rp {rp} ca {ca}: {got:#x}");
        m.reset();
    }
}

#[test]
fn raw_statistics_flag_clipping_stuck_and_bursts() {
    let h = sensing();
    let vnet = Complex64::new(12.0, 0.0);
    let vm = vm_for(&h, 1.0, 200e-12, f64::INFINITY);
    let v = view(vnet, vm, 200e-12);
    let mut m = HealthMonitor::new(whole_windows(), h).unwrap();
    // a 150-code sine, modelled by the previous window: a 140-code spike passes, 160 not
    let z = Complex64::new(90.0, -120.0);
    let mut tones = [Complex64::new(0.0, 0.0); MAX_TONES];
    tones[0] = z;
    let vt = WindowView {
        vm_tones: tones,
        ..v
    };
    let mut got = [0u16; 4];
    for (k, (g, spike)) in got.iter_mut().zip([0.0, 0.0, 140.0, 160.0]).enumerate() {
        feed_sine(&mut m, z, 400 * k as u64, spike);
        *g = m.classify(&vt) & faults::HV_TRANSIENT;
    }
    assert_eq!(got, [0, 0, 0, faults::HV_TRANSIENT]);
    m.reset();
    feed(&mut m, 1900.0, 2200.0);
    assert_eq!(m.classify(&v) & faults::ALL, 0);
    m.reset();
    feed(&mut m, 2048.0, 2049.0); // 1 LSB = 0.61 mV < 2 mV
    assert_eq!(m.classify(&v) & faults::ALL, faults::STUCK);
    m.reset();
    feed(&mut m, 0.0, 4095.0); // one sample at each rail of 400: 0.5 % < 10 %
    assert_eq!(m.classify(&v) & faults::CLIPPED, 0);
    m.reset();
    for _ in 0..5 {
        feed(&mut m, 0.0, 4095.0); // 5 + 5 of 2000 samples: 0.5 %
    }
    feed(&mut m, 0.0, 0.0); // + 400 at the rail (stuck too)
    assert_eq!(m.classify(&v) & faults::CLIPPED, faults::CLIPPED);
}

#[test]
fn flags_clear_after_clear_windows_and_the_safe_state_ramps() {
    let h = sensing();
    let cfg = HealthConfig {
        clear_windows: 3,
        latch: false,
        ramp_rate: 1000.0,
        ..whole_windows()
    };
    let mut m = HealthMonitor::new(cfg, h).unwrap();
    let vnet = Complex64::new(12.0, 0.0);
    let good = vm_for(&h, 1.0, 200e-12, f64::INFINITY);
    let bad = vm_for(&h, 1.0, 200e-12, 1e5);
    let mut v = view(vnet, bad, 200e-12);
    v.command = 50.0;
    let mut seen = [0u16; 8];
    for (k, s) in seen.iter_mut().enumerate() {
        feed(&mut m, 1900.0, 2200.0);
        v.vm = if k < 2 { bad } else { good };
        *s = m.classify(&v);
        if let Some(c) = m.safe_command() {
            // 1000 V/s × 10 ms = 10 V per window from 50 V
            assert_eq!(c, (50.0 - 10.0 * (k + 1) as f64).max(0.0));
        }
    }
    let bd = seen.map(|f| f & faults::BREAKDOWN != 0);
    // fires in windows 0-1, held through the next 2 clean ones, clear from window 4
    assert_eq!(bd, [true, true, true, true, false, false, false, false]);
    let safe = seen.map(|f| f & faults::SAFE_STATE != 0);
    assert_eq!(safe, [true, true, true, true, false, false, false, false]);
    assert_eq!(m.take_resume(), Some(10.0));
    assert_eq!(m.take_resume(), None);
    // latched: stays safe until cleared
    let mut m = HealthMonitor::new(HealthConfig { latch: true, ..cfg }, h).unwrap();
    for k in 0..8 {
        feed(&mut m, 1900.0, 2200.0);
        v.vm = if k < 1 { bad } else { good };
        m.classify(&v);
    }
    assert_eq!(m.safe_command(), Some(0.0));
    m.clear_latch();
    assert!(!m.is_safe());
    assert_eq!(m.take_resume(), Some(0.0));
}

#[test]
fn baselines_drift_and_electrode() {
    let h = sensing();
    let cfg = HealthConfig {
        rs_rise: 100.0,
        drift_settle: 0.05,
        baseline_windows: 4,
        clear_windows: 1,
        ..whole_windows()
    };
    let mut m = HealthMonitor::new(cfg, h).unwrap();
    let vnet = Complex64::new(12.0, 0.0);
    let vm = vm_for(&h, 1.0, 200e-12, f64::INFINITY);
    let mut v = view(vnet, vm, 200e-12);
    let run = |m: &mut HealthMonitor, v: &WindowView| {
        feed(m, 1900.0, 2200.0);
        m.classify(v)
    };
    for _ in 0..12 {
        assert_eq!(run(&mut m, &v), 0);
    }
    v.ca = 220e-12; // +10 % at 0 V
    assert_eq!(run(&mut m, &v), faults::DRIFT);
    v.command = 3000.0; // not at 0 V: not compared
    assert_eq!(run(&mut m, &v), 0);
    v.rs = 150.0;
    assert_eq!(run(&mut m, &v), faults::ELECTRODE);
    v.rs_sigma = 50.0; // 4σ = 200 Ω > 149 Ω rise
    assert_eq!(run(&mut m, &v), 0);
}

#[test]
fn capacitance_jumps_against_their_running_mean() {
    let h = sensing();
    let cfg = HealthConfig {
        jump_factor: 10.0,
        jump_floor: 0.01,
        baseline_windows: 8,
        clear_windows: 1,
        ..whole_windows()
    };
    let vnet = Complex64::new(12.0, 0.0);
    let vm = vm_for(&h, 1.0, 200e-12, f64::INFINITY);
    // ±0.1 pF of noise: mean |ΔCa| 0.2 pF, threshold 10 × 0.2 + 2 = 4 pF
    for (spur, want) in [(3e-12, [false; 2]), (5e-12, [true; 2])] {
        let mut m = HealthMonitor::new(cfg, h).unwrap();
        let mut got = [false; 24];
        for (k, g) in got.iter_mut().enumerate() {
            let noise = if k % 2 == 0 { 0.1e-12 } else { -0.1e-12 };
            let s = if k == 20 { spur } else { 0.0 };
            feed(&mut m, 1900.0, 2200.0);
            let f = m.classify(&view(vnet, vm, 200e-12 + noise + s));
            *g = f & faults::BREAKDOWN != 0;
        }
        // the jump in (window 20) and back out (21), nothing else
        assert_eq!(&got[20..22], &want, "spur {spur}");
        assert!(!got[..20].iter().chain(&got[22..]).any(|&b| b));
    }
}

#[test]
fn the_tail_fit_recovers_the_tone_under_a_slope_and_rejects_a_burst() {
    let h = sensing();
    let mut m = HealthMonitor::new(whole_windows(), h).unwrap();
    m.cfg.tail_periods = 1.0; // the last 40 samples of each 400-sample window
    let z = Complex64::new(90.0, -120.0);
    let frames = |spike: f64| {
        let mut x = [0.0f64; 800];
        for i in 0..400 {
            let (c, s) = crate::phase::unit_phasor(1.0 / 40.0, 400 + i as u64);
            let v = 2048.0 + (z * Complex64::new(c, s)).re + 0.3 * i as f64;
            x[2 * i] = v;
            x[2 * i + 1] = v + if i == 390 { spike } else { 0.0 };
        }
        x
    };
    m.state.tail_from = 800 - 40; // the second window, [400, 800)
    let x = frames(0.0);
    m.observe(&Frames::interleaved(&x, 2).unwrap(), 400);
    let (vnet, vm) = m.tail_phasors(0).unwrap();
    for (got, k) in [(vnet, h.deembed[0]), (vm, h.deembed[1])] {
        let want = z * k;
        assert!((got - want).norm() < 1e-9 * want.norm(), "{got} {want}");
    }
    // an 80-code spike in the tail: rms ≈ 12 codes about the fit > 5 % of 150 codes
    m.reset();
    m.state.tail_from = 800 - 40;
    let x = frames(80.0);
    m.observe(&Frames::interleaved(&x, 2).unwrap(), 400);
    assert!(m.tail_phasors(0).is_none());
}

#[test]
fn a_frozen_run_of_a_quarter_period_is_stuck_but_not_at_a_rail() {
    let h = sensing();
    let mut m = HealthMonitor::new(whole_windows(), h).unwrap();
    let v = view(Complex64::new(12.0, 0.0), Complex64::new(0.1, 0.0), 200e-12);
    // a 150-code sine frozen for its last `len` samples: 10 samples is a quarter period,
    // counted in whole groups of four (so 13 frozen samples always hold 10)
    for (len, code, want) in [
        (9, 2000.0, 0),
        (13, 2000.0, faults::STUCK),
        (50, 0.0, faults::CLIPPED),
    ] {
        m.reset();
        let mut x = [0.0f64; 800];
        for i in 0..400 {
            let (_, s) = crate::phase::unit_phasor(1.0 / 40.0, i as u64);
            x[2 * i] = 2048.0 + 150.0 * s;
            x[2 * i + 1] = if i >= 400 - len {
                code
            } else {
                2048.0 + 150.0 * s
            };
        }
        m.observe(&Frames::interleaved(&x, 2).unwrap(), 0);
        let got = m.classify(&v) & (faults::STUCK | faults::CLIPPED);
        assert_eq!(got, want, "frozen {len} at {code}");
    }
}

#[test]
fn the_dc_balance_names_a_leak_and_not_a_moving_charge() {
    let h = sensing();
    let cfg = HealthConfig {
        clear_windows: 1,
        leak_windows: 1,
        tail_periods: f64::INFINITY,
        ..HealthConfig::default()
    };
    let (a, b) = h.dc[1];
    // the Vm code whose chain-input DC is −I·Rm (a current I into the junction)
    let code = |i: f64| (-i * h.circuit.rm - b) / a;
    let mut m = HealthMonitor::new(cfg, h).unwrap();
    let vm = vm_for(&h, 1.0, 200e-12, f64::INFINITY);
    let mut v = view(Complex64::new(12.0, 0.0), vm, 200e-12);
    v.command = 1000.0;
    let ramp = |m: &mut HealthMonitor, level: f64| {
        let mut x = [0.0f64; 800];
        for i in 0..400 {
            let saw = 7.5 * ((i % 40) as f64 - 19.5); // zero mean
            x[2 * i] = 2048.0 + saw;
            x[2 * i + 1] = level + saw;
        }
        m.observe(&Frames::interleaved(&x, 2).unwrap(), 0);
    };
    // Q = 200 pF × 1 kV = 200 nC: the threshold is 5 nS × 1 kV × 10 ms + 0.15 Q + 1 µA ×
    // 10 ms = 90 nC, i.e. 9 µA; a Ca rising by 200 pF at 1 kV in 10 ms carries 20 µA
    for (i, dca, want) in [
        (0.0, 0.0, 0),
        (5e-6, 0.0, 0),
        (12e-6, 0.0, faults::LEAK),
        (20e-6, 200e-12, 0),
    ] {
        m.reset();
        for _ in 0..3 {
            ramp(&mut m, code(i));
            m.classify(&v);
        }
        let mut w = v;
        w.ca += dca;
        ramp(&mut m, code(i));
        assert_eq!(m.classify(&w) & faults::LEAK, want, "{i} A, ΔCa {dca}");
        let g = m.state().leak_g;
        assert!((g * 1000.0 - (i - dca * 1000.0 / 0.01)).abs() < 1e-7, "{g}");
    }
}

#[test]
fn solve4_solves() {
    let a = [
        [4.0, 1.0, 0.0, 2.0],
        [1.0, 3.0, 1.0, 0.0],
        [0.0, 1.0, 5.0, 1.0],
        [2.0, 0.0, 1.0, 6.0],
    ];
    let x = [1.0, -2.0, 0.5, 3.0];
    let b = core::array::from_fn(|i| (0..4).map(|j| a[i][j] * x[j]).sum());
    let got = solve4(a, b).unwrap();
    assert!(got.iter().zip(&x).all(|(g, w)| (g - w).abs() < 1e-12));
    assert!(solve4([[0.0; 4]; 4], b).is_none());
}

#[test]
fn configuration_is_validated_by_name() {
    let bad = [
        HealthConfig {
            clip_fraction: 0.0,
            ..Default::default()
        },
        HealthConfig {
            stuck_span: f64::NAN,
            ..Default::default()
        },
        HealthConfig {
            max_tan_delta: -1.0,
            ..Default::default()
        },
        HealthConfig {
            clear_windows: 0,
            ..Default::default()
        },
        HealthConfig {
            ramp_rate: 0.0,
            ..Default::default()
        },
    ];
    for (c, n) in [
        (
            HealthConfig {
                tail_residual: 0.0,
                ..Default::default()
            },
            "tail_residual",
        ),
        (
            HealthConfig {
                leak_windows: 33,
                ..Default::default()
            },
            "leak_windows",
        ),
        (
            HealthConfig {
                dc_loss_fraction: 1.0,
                ..Default::default()
            },
            "dc_loss_fraction",
        ),
        (
            HealthConfig {
                stuck_periods: f64::NAN,
                ..Default::default()
            },
            "stuck_periods",
        ),
    ] {
        assert_eq!(HealthMonitor::new(c, sensing()).unwrap_err().parameter(), n);
    }
    let names = [
        "clip_fraction",
        "stuck_span",
        "max_tan_delta",
        "clear_windows",
        "ramp_rate",
    ];
    for (c, n) in bad.iter().zip(names) {
        assert_eq!(
            HealthMonitor::new(*c, sensing()).unwrap_err().parameter(),
            n
        );
    }
}
