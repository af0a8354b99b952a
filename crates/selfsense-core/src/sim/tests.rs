//! Unit tests of the simulator: exactness against the AC solution, DC operating point,
//! conservation, clamp, chunking, validation.
use super::*;
use crate::board::Board;
use crate::chain::{Adc, Chain};
use std::vec;
use std::vec::Vec;

/// The seed board's chain with a `bits`-bit ADC.
fn chain(bits: u32) -> Chain {
    let seed = Chain::seed_board();
    Chain {
        adc: Adc { bits, ..seed.adc },
        ..seed
    }
}

fn config(fs: f64, f: f64, substeps: usize) -> SimConfig {
    SimConfig {
        board: Board {
            fs,
            // the board's sensing tone (a DC-only generator still has a board with a tone)
            f: if f > 0.0 && f < fs / 2.0 { f } else { fs / 4.0 },
            vm: chain(32),
            vnet: Chain {
                attenuation: 0.05,
                ..chain(32)
            },
            ..Board::SEED
        },
        substeps,
        generator: Generator::sine(12.0, f),
        amplifier: Amplifier::Ideal { gain: 1.0 },
        noise: Noise::OFF,
        exact_tones: true,
    }
}

struct Run {
    codes: Vec<u32>,
    vm: Vec<f64>,
    vj: Vec<f64>,
    q: Vec<f64>,
    ia: Vec<f64>,
    vo: Vec<f64>,
}

fn run(sim: &mut Simulator, n: usize, inputs: &Inputs<'_>) -> Run {
    let mut r = Run {
        codes: vec![0; 2 * n],
        vm: vec![0.0; n],
        vj: vec![0.0; n],
        q: vec![0.0; n],
        ia: vec![0.0; n],
        vo: vec![0.0; n],
    };
    let mut rec = Record {
        vm: Some(&mut r.vm),
        vj: Some(&mut r.vj),
        q: Some(&mut r.q),
        ia: Some(&mut r.ia),
        vo: Some(&mut r.vo),
        ..Default::default()
    };
    sim.process(n, inputs, &mut r.codes, &mut rec).unwrap();
    r
}

fn phasor(x: &[f64], f: f64, fs: f64, s0: u64) -> Complex64 {
    let mut acc = Complex64::new(0.0, 0.0);
    for (k, v) in x.iter().enumerate() {
        let (c, s) = unit_phasor(f / fs, s0 + k as u64);
        acc += Complex64::new(c, -s) * *v;
    }
    acc * (2.0 / x.len() as f64)
}

/// Vm phasor from the core's forward model (`solve::forward`, the one forward model of the
/// network; independent of the simulator's state-space form).
fn vm_exact(n: &Network, f: f64, ca: f64, vg: Complex64) -> Complex64 {
    let circuit = crate::circuit::Circuit::new(n.rm, n.ct, n.rs, f64::INFINITY).unwrap();
    crate::solve::Network::new(&circuit, &n.supply(), f, vg)
        .unwrap()
        .phasors(ca)
        .vm
}

const CONST_INPUTS: Inputs<'static> = Inputs {
    command: Input::Const(0.0),
    ca: Input::Const(200e-12),
    rp: Input::Const(f64::INFINITY),
};

fn steady_error(fs: f64, f: f64, m: usize, exact_tones: bool) -> f64 {
    let cfg = SimConfig {
        exact_tones,
        ..config(fs, f, m)
    };
    let mut sim = Simulator::new(cfg).unwrap();
    sim.settle(0.0, 200e-12, f64::INFINITY).unwrap();
    let per = (fs / f) as usize;
    let _ = run(&mut sim, 5 * per, &CONST_INPUTS); // any start-up residue
    let s0 = sim.sample_index();
    let r = run(&mut sim, 20 * per, &CONST_INPUTS);
    let got = phasor(&r.vm, f, fs, s0);
    let want = vm_exact(&cfg.network(), f, 200e-12, Complex64::new(12.0, 0.0));
    (got - want).norm() / want.norm()
}

#[test]
fn steady_state_matches_the_ac_solution() {
    // Integrated tones: TR-BDF2 is second order, error ≈ C·(ωh)². Figures quoted in
    // docs/simulator.md.
    let cases = [
        (1e6, 10e3, 1, 4e-4),
        (1e6, 10e3, 2, 1e-4),
        (1e6, 10e3, 4, 3e-5),
        (40e3, 1e3, 1, 3e-3),
        (40e3, 1e3, 4, 2e-4),
        (40e3, 1e3, 10, 4e-5),
    ];
    for &(fs, f, m, tol) in &cases {
        let e = steady_error(fs, f, m, false);
        std::println!("integrated: fs {fs} f {f} substeps {m}: |dVm|/|Vm| = {e:.3e}");
        assert!(e < tol, "fs {fs} f {f} m {m}: {e}");
        // exact tones: the tone's response is carried in closed form, whatever the step
        let e = steady_error(fs, f, m, true);
        std::println!("exact: fs {fs} f {f} substeps {m}: |dVm|/|Vm| = {e:.3e}");
        assert!(e < 1e-11, "exact tones, fs {fs} f {f} m {m}: {e}");
    }
    // second order: halving h divides the error by ≈ 4
    let (e1, e2) = (
        steady_error(1e6, 10e3, 2, false),
        steady_error(1e6, 10e3, 4, false),
    );
    assert!(e1 / e2 > 3.0 && e1 / e2 < 5.0, "{}", e1 / e2);
}

#[test]
fn state_phasor_agrees_with_impedances() {
    let n = Network::from_board(&crate::board::Board::SEED);
    let co = Coeffs::new(&n);
    for &f in &[1e3, 10e3, 100e3] {
        let x = co
            .phasor(
                f,
                1.0 / 200e-12,
                0.0,
                Complex64::new(12.0, 0.0),
                Complex64::new(0.0, 0.0),
            )
            .unwrap();
        let vm = Complex64::new(12.0, 0.0) - x[0];
        let want = vm_exact(&n, f, 200e-12, Complex64::new(12.0, 0.0));
        let e = (vm - want).norm() / want.norm();
        assert!(e < 1e-10, "{f}: {e}");
        // the charge on Ca is Ca times the voltage across it (the transducer's less Rs·Ia)
        let p = crate::solve::Network::new(
            &crate::circuit::Circuit::new(n.rm, n.ct, n.rs, f64::INFINITY).unwrap(),
            &n.supply(),
            f,
            Complex64::new(12.0, 0.0),
        )
        .unwrap()
        .phasors(200e-12);
        let q = (p.va - p.ia * n.rs) * 200e-12;
        let e = (x[1] - q).norm() / q.norm();
        assert!(e < 1e-10, "charge at {f}: {e}");
    }
}

#[test]
fn chain_output_matches_the_chain_response() {
    // ADC codes (32-bit) against Chain::response applied to the exact Vm phasor.
    let (fs, f) = (1e6, 10e3);
    let cfg = config(fs, f, 4);
    let mut sim = Simulator::new(cfg).unwrap();
    sim.settle(0.0, 200e-12, f64::INFINITY).unwrap();
    let r = run(&mut sim, 2000, &CONST_INPUTS);
    // codes are (Vnet, Vm) per sample
    let refc: Vec<f64> = r.codes.iter().step_by(2).map(|&c| c as f64).collect();
    let sig: Vec<f64> = r
        .codes
        .iter()
        .skip(1)
        .step_by(2)
        .map(|&c| c as f64)
        .collect();
    let lsb = cfg.board.vm.adc.lsb();
    let got = phasor(&sig, f, fs, 0) * lsb;
    let want =
        vm_exact(&cfg.network(), f, 200e-12, Complex64::new(12.0, 0.0)) * cfg.board.vm.response(f);
    assert!(
        (got - want).norm() / want.norm() < 5e-5,
        "{}",
        (got - want).norm() / want.norm()
    );
    let got_r = phasor(&refc, f, fs, 0) * lsb;
    let want_r = cfg.board.vnet.response(f) * 12.0;
    assert!(
        (got_r - want_r).norm() / want_r.norm() < 5e-6,
        "{}",
        (got_r - want_r).norm() / want_r.norm()
    );
    // DC level: the mean code is the offset
    let mean = sig.iter().sum::<f64>() / sig.len() as f64 * lsb;
    assert!((mean - 1.25).abs() < 1e-6, "{mean}");
}

#[test]
fn dc_operating_point_with_hv() {
    // Rp and Rpp finite: DC current hv → Rpp → Rp → Rs → Rm; vj = vhv·Rm/(Rm+Rs+Rp+Rpp).
    let mut cfg = config(40e3, 1e3, 1);
    cfg.generator.tones[0].amplitude = 0.0;
    cfg.board.supply.rpp = 1e6;
    cfg.board.clamp.v = f64::INFINITY;
    let rp = 2e6;
    let mut sim = Simulator::new(cfg).unwrap();
    let inputs = Inputs {
        command: Input::Const(3000.0),
        ca: Input::Const(200e-12),
        rp: Input::Const(rp),
    };
    // from zero state: time constants are ≤ 1 ms here, run 0.5 s
    let r = run(&mut sim, 20_000, &inputs);
    let n = cfg.network();
    let want = 3000.0 * n.rm / (n.rm + n.rs + rp + n.rpp);
    let got = *r.vj.last().unwrap();
    assert!((got - want).abs() < 1e-9 * 3000.0, "{got} {want}");
    // and settle() lands on the same point directly
    let mut sim2 = Simulator::new(cfg).unwrap();
    sim2.settle(3000.0, 200e-12, rp).unwrap();
    assert!((sim2.state()[0] - want).abs() < 1e-9, "{}", sim2.state()[0]);
}

#[test]
fn charge_is_conserved_exactly_with_no_dc_path() {
    // Rp = Rpp = inf: the charge on the island between Ca and Cf is q − Cf·vcf, a linear
    // invariant, which a Runge-Kutta-type method preserves to rounding whatever Ca does.
    let mut cfg = config(1e6, 10e3, 1);
    cfg.board.supply.rpp = f64::INFINITY;
    cfg.amplifier = Amplifier::Trek(Trek::DEFAULT);
    let mut sim = Simulator::new(cfg).unwrap();
    let n = 20_000;
    let ca: Vec<f64> = (0..n)
        .map(|k| 200e-12 * (1.0 + 0.5 * libm::sin(k as f64 * 1e-3)))
        .collect();
    let cmd: Vec<f64> = (0..n).map(|k| if k < 5000 { 0.0 } else { 0.6 }).collect();
    let inputs = Inputs {
        command: Input::Samples(&cmd),
        ca: Input::Samples(&ca),
        rp: Input::Const(f64::INFINITY),
    };
    let mut codes = vec![0; 2 * n];
    let mut q = vec![0.0; n];
    let mut vo = vec![0.0; n];
    let mut vhv = vec![0.0; n];
    let mut vj = vec![0.0; n];
    let mut rec = Record {
        q: Some(&mut q),
        vo: Some(&mut vo),
        vhv: Some(&mut vhv),
        vj: Some(&mut vj),
        ..Default::default()
    };
    sim.process(n, &inputs, &mut codes, &mut rec).unwrap();
    // vcf from vo: with Rpp = inf, vo = vhv + vcf + Rps·is; recompute through the state
    // instead: the invariant in terms of recorded quantities is q − Cf·vcf; read vcf back.
    let st = sim.state();
    let inv_end = st[1] - cfg.board.supply.cf * st[2];
    let qmax = q.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(inv_end.abs() < 1e-8 * qmax, "{inv_end} vs {qmax}");
    // the HV step really moved charge (3 kV across ~100 pF)
    assert!(q.iter().fold(0.0f64, |a, v| a.max(v.abs())) > 1e-7);
    // the charge form: vj stays at the sensing level although Ca and vhv move by kV·50 %
    assert!(vj.iter().all(|v| v.abs() < 20.0));
}

#[test]
fn zener_clamps_the_junction() {
    // 3 kV step through Ca into the junction with a tiny Ct: the clamp holds vj near zener_v.
    let mut cfg = config(1e6, 10e3, 1);
    cfg.board.circuit.ct = 1e-12;
    let mut sim = Simulator::new(cfg).unwrap();
    let n = 200;
    let cmd: Vec<f64> = (0..n).map(|k| if k < 50 { 0.0 } else { 3000.0 }).collect();
    let inputs = Inputs {
        command: Input::Samples(&cmd),
        ..CONST_INPUTS
    };
    let r = run(&mut sim, n, &inputs);
    let vmax = r.vj.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(r.vj.iter().all(|v| v.is_finite()));
    assert!(vmax > 13.0 && vmax < 40.0, "{vmax}");
    // without the clamp the same step drives the junction to hundreds of volts
    cfg.board.clamp.v = f64::INFINITY;
    let mut sim = Simulator::new(cfg).unwrap();
    let r = run(&mut sim, n, &inputs);
    let vmax2 = r.vj.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(vmax2 > 200.0, "{vmax2}");
}

#[test]
fn energy_decays_without_sources() {
    // vg = 0, vhv = 0, charged capacitors: stored energy never increases (passive network,
    // L-stable integrator, even with h ≫ the ns time constant).
    let mut cfg = config(1e6, 10e3, 1);
    cfg.generator.n_tones = 0;
    cfg.board.clamp.v = f64::INFINITY;
    cfg.board.supply.rpp = 1e4;
    let mut sim = Simulator::new(cfg).unwrap();
    sim.x = [5.0, 200e-12 * 3.0, -2.0];
    let n = 2000;
    let r = run(&mut sim, n, &CONST_INPUTS);
    let _ = r;
    let mut sim = Simulator::new(cfg).unwrap();
    sim.x = [5.0, 200e-12 * 3.0, -2.0];
    let nw = cfg.network();
    let mut last = f64::INFINITY;
    let mut codes = vec![0; 2];
    for _ in 0..n {
        let mut q = [0.0];
        let mut vj = [0.0];
        sim.process(
            1,
            &CONST_INPUTS,
            &mut codes,
            &mut Record {
                q: Some(&mut q),
                vj: Some(&mut vj),
                ..Default::default()
            },
        )
        .unwrap();
        let st = sim.state();
        let e = 0.5 * nw.ct * st[0] * st[0]
            + 0.5 * st[1] * st[1] / 200e-12
            + 0.5 * nw.cf * st[2] * st[2];
        assert!(e <= last * (1.0 + 1e-12), "{e} > {last}");
        last = e;
    }
    assert!(last < 1e-20, "{last}");
}

/// Codes and Vm of `n` samples in one call and in chunks of `lens` (cycled) are the same.
fn check_chunked(cfg: SimConfig, cmd: &[f64], lens: &[usize]) {
    let n = cmd.len();
    let ca: Vec<f64> = (0..n)
        .map(|k| 200e-12 * (1.0 + 0.3 * libm::sin(k as f64 * 2e-3)))
        .collect();
    let rp: Vec<f64> = (0..n).map(|k| 1e9 * (1.0 + k as f64 * 1e-4)).collect();
    let mut whole = Simulator::new(cfg).unwrap();
    whole.settle(cmd[0], 200e-12, 1e9).unwrap();
    let mut chunked = whole.clone();
    let inputs = Inputs {
        command: Input::Samples(cmd),
        ca: Input::Samples(&ca),
        rp: Input::Samples(&rp),
    };
    let a = run(&mut whole, n, &inputs);
    let mut codes = Vec::new();
    let mut vm = Vec::new();
    let mut start = 0;
    for len in lens.iter().cycle() {
        if start >= n {
            break;
        }
        let len = (*len).min(n - start);
        let sub = Inputs {
            command: Input::Samples(&cmd[start..start + len]),
            ca: Input::Samples(&ca[start..start + len]),
            rp: Input::Samples(&rp[start..start + len]),
        };
        let r = run(&mut chunked, len, &sub);
        codes.extend_from_slice(&r.codes);
        vm.extend_from_slice(&r.vm);
        start += len;
    }
    assert_eq!(a.codes, codes, "substeps {}", cfg.substeps);
    assert_eq!(a.vm, vm, "substeps {}", cfg.substeps);
}

/// Chunks of any size, across the kernel's blocks of `plan::BLOCK` substeps (sizes just
/// below, at and above a block, and odd ones), give the stream of one call: one and two
/// substeps with the tones exact, three with them integrated, noise on, a kV step into
/// the Zener clamp (micro steps) and two tones.
#[test]
fn chunked_equals_whole_bit_for_bit() {
    use super::plan::BLOCK;
    let lens = [1usize, 7, BLOCK - 1, BLOCK, BLOCK + 1, 63, 64, 65, 999, 1];
    for (m, exact) in [(1usize, true), (2, true), (3, false)] {
        let mut cfg = config(1e6, 10e3, m);
        cfg.exact_tones = exact;
        cfg.generator.n_tones = 2;
        cfg.generator.tones[1] = Tone {
            amplitude: 3.0,
            frequency: 23e3,
            phase: 0.3,
        };
        cfg.amplifier = Amplifier::Trek(Trek::DEFAULT);
        cfg.board.vm = chain(12);
        cfg.noise = Noise {
            seed: 42,
            adc_rms: [1e-3, 1e-3],
            amp_density: 20e-9,
            ripple: Table {
                v: [0.0, 5000.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                rms: [1.0, 50.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                n: 2,
            },
            lf: Table {
                v: [0.0, 5000.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                rms: [0.5, 20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                n: 2,
            },
            ..Noise::OFF
        };
        let n = 5000;
        let sine: Vec<f64> = (0..n)
            .map(|k| 0.6 + 0.2 * libm::sin(k as f64 * 1e-3))
            .collect();
        check_chunked(cfg, &sine, &lens);
        // 0 → 5 kV in 15 µs at sample 2000: the junction is clamped
        let step: Vec<f64> = (0..n)
            .map(|k| (k as f64 - 2000.0).clamp(0.0, 15.0) / 15.0)
            .collect();
        let mut quiet = cfg;
        quiet.noise = Noise::OFF;
        check_chunked(quiet, &step, &lens);
    }
}

#[test]
fn oscillator_does_not_drift() {
    // the generator at sample 3.6e9 equals the exact cosine
    let cfg = config(1e6, 10e3 + 1.0 / 3.0, 1);
    let mut g = source::GenState::new(&cfg.generator, cfg.board.fs, &[]);
    let mut buf = [0.0; 4];
    for &s in &[0u64, 12_345, 3_600_000_000, 3_600_000_000 + 63] {
        let v = g.eval(s, &[], &mut buf);
        let want = 12.0
            * libm::cos(
                core::f64::consts::TAU
                    * crate::phase::frac_cycles(cfg.generator.tones[0].frequency / cfg.board.fs, s),
            );
        assert!((v - want).abs() < 1e-12, "{s}: {v} {want}");
    }
}

#[test]
fn validation_names_the_parameter() {
    let ok = config(1e6, 10e3, 1);
    let name = |c: SimConfig| Simulator::new(c).unwrap_err().parameter();
    let with = |edit: fn(&mut Board)| {
        let mut c = ok;
        edit(&mut c.board);
        c
    };
    assert_eq!(name(with(|b| b.fs = -1.0)), "fs");
    assert_eq!(name(SimConfig { substeps: 0, ..ok }), "substeps");
    assert_eq!(name(with(|b| b.circuit.rm = 0.0)), "rm");
    assert_eq!(name(with(|b| b.supply.cf = f64::NAN)), "cf");
    assert_eq!(name(with(|b| b.clamp.v = 0.0)), "clamp_v");
    assert_eq!(
        name(SimConfig {
            generator: Generator::sine(1.0, 6e5),
            ..ok
        }),
        "frequency"
    );
    assert_eq!(
        name(SimConfig {
            amplifier: Amplifier::Trek(Trek {
                slew: 0.0,
                ..Trek::DEFAULT
            }),
            ..ok
        }),
        "slew"
    );
    assert_eq!(
        name(SimConfig {
            amplifier: Amplifier::Emco(Emco {
                dead_time: 1.0,
                ..Emco::DEFAULT
            }),
            ..ok
        }),
        "dead_time"
    );
    let mut sim = Simulator::new(ok).unwrap();
    let mut codes = vec![0; 4];
    let bad = [1e-10, -1.0];
    let e = sim
        .process(
            2,
            &Inputs {
                ca: Input::Samples(&bad),
                ..CONST_INPUTS
            },
            &mut codes,
            &mut Record::default(),
        )
        .unwrap_err();
    assert_eq!(e.parameter(), "ca");
    let nan = [0.0, f64::NAN];
    let e = sim
        .process(
            2,
            &Inputs {
                command: Input::Samples(&nan),
                ..CONST_INPUTS
            },
            &mut codes,
            &mut Record::default(),
        )
        .unwrap_err();
    assert!(matches!(
        e,
        CoreError::NotFinite {
            name: "command",
            index: 1
        }
    ));
    let e = sim
        .process(3, &CONST_INPUTS, &mut codes, &mut Record::default())
        .unwrap_err();
    assert_eq!(e.parameter(), "codes");
    assert_eq!(sim.sample_index(), 0);
}

#[test]
fn supplies_follow_their_models() {
    let h = 1e-6;
    // Trek: slew-limited ramp to 5000 × 1 V
    let mut t = amplifier::AmplifierState::new(
        Amplifier::Trek(Trek {
            i_limit: f64::INFINITY,
            bandwidth: f64::INFINITY,
            ..Trek::DEFAULT
        }),
        h,
    );
    let mut v = 0.0;
    for _ in 0..10 {
        v = t.step(1.0, 1.0 / 100e-12);
    }
    assert!((v - 3500.0).abs() < 1e-6, "{v}");
    // current limit: 12 mA into 1 nF is 12 V/µs
    let mut t = amplifier::AmplifierState::new(Amplifier::Trek(Trek::DEFAULT), h);
    for _ in 0..10 {
        v = t.step(1.0, 1.0 / 1e-9);
    }
    assert!((v - 120.0).abs() < 1e-6, "{v}");
    // EMCO: nothing before the dead time, 10-90 % rise = 2.197 τ, slow passive fall
    let e = Emco::DEFAULT;
    let h = 1e-5;
    let mut s = amplifier::AmplifierState::new(Amplifier::Emco(e), h);
    let mut out = Vec::new();
    for k in 0..100_000 {
        out.push(s.step(if k < 50_000 { 2.5 } else { 0.0 }, 1e10));
    }
    let dead = out.iter().position(|v| *v > 0.0).unwrap() as f64 * h;
    assert!((dead - e.dead_time).abs() < 1e-4, "{dead}");
    let t10 = out.iter().position(|v| *v > 400.0).unwrap() as f64 * h;
    let t90 = out.iter().position(|v| *v > 3600.0).unwrap() as f64 * h;
    assert!(
        ((t90 - t10) - 2.197 * e.tau_rise).abs() < 1e-3,
        "{}",
        t90 - t10
    );
    let fall_end = out[99_999];
    let expect = 4000.0 * libm::exp(-(0.5 - e.dead_time) / e.tau_fall);
    assert!(
        (fall_end / expect - 1.0).abs() < 0.01,
        "{fall_end} {expect}"
    );
}

/// Timing probe (ignored): `perf stat -e task-clock` on it gives CPU time per sample.
#[test]
#[ignore]
fn timing_probe() {
    let mut cfg = config(1e6, 10e3, 1);
    cfg.amplifier = Amplifier::Trek(Trek::DEFAULT);
    cfg.board.vm = chain(12);
    cfg.board.vnet = chain(12);
    let n = 100_000;
    let ca: Vec<f64> = (0..n)
        .map(|k| 200e-12 * (1.0 + 0.5 * libm::sin(k as f64 * 3e-5)))
        .collect();
    let rp: Vec<f64> = (0..n)
        .map(|k| 1e10 * (1.0 + 0.1 * libm::sin(k as f64 * 1e-5)))
        .collect();
    let cmd: Vec<f64> = (0..n)
        .map(|k| 0.6 + 0.2 * libm::sin(k as f64 * 3e-6))
        .collect();
    let variant = std::env::var("VARIANT").unwrap_or_default();
    if variant.contains("ideal") {
        cfg.amplifier = Amplifier::Ideal { gain: 5000.0 };
    }
    if variant.contains("nozener") {
        cfg.board.clamp.v = f64::INFINITY;
    }
    if variant.contains("nolp") {
        cfg.board.vm.cutoff = f64::INFINITY;
        cfg.board.vnet.cutoff = f64::INFINITY;
    }
    let ca_c = [200e-12];
    let ca: Vec<f64> = if variant.contains("constca") {
        vec![200e-12; n]
    } else {
        ca
    };
    let _ = ca_c;
    let mut sim = Simulator::new(cfg).unwrap();
    let mut codes = vec![0; 2 * n];
    let reps: usize = std::env::var("REPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(50);
    let t = std::time::Instant::now();
    for _ in 0..reps {
        let inputs = Inputs {
            command: Input::Samples(&cmd),
            ca: Input::Samples(&ca),
            rp: Input::Samples(&rp),
        };
        sim.process(n, &inputs, &mut codes, &mut Record::default())
            .unwrap();
    }
    std::println!(
        "wall {:.1} ns/sample over {} samples",
        t.elapsed().as_secs_f64() * 1e9 / (reps * n) as f64,
        reps * n
    );
    // calibration: a dependent chain of float multiply-adds (≈ 8 cycles per iteration)
    let t = std::time::Instant::now();
    let mut x = 1.0f64;
    for _ in 0..100_000_000u64 {
        x = core::hint::black_box(x * 0.999_999_9 + 1e-9);
    }
    std::println!(
        "calibration: {:.2} ns per dependent mul+add ({x})",
        t.elapsed().as_secs_f64() * 1e9 / 1e8
    );
}

#[test]
fn fast_stage_solve_equals_the_generic_solve() {
    let mut n = Network::from_board(&crate::board::Board::SEED);
    for &zv in &[f64::INFINITY, 13.0] {
        n.zener_v = zv;
        let co = Coeffs::new(&n);
        let d = D * 1e-6;
        let st = Stepper::new(&co, d);
        for &(c, gp, vg, vhv, guess) in &[
            (5e9, 0.0, 3.0, 100.0, 0.0),
            (1e10, 1e-9, -12.0, -3000.0, 20.0),
            (2e9, 1e-6, 0.5, 5e3, -30.0),
        ] {
            let r = [guess, 1e-7, 2.0];
            let a = st.solve(c, gp, vg, vhv, &r, guess);
            let b = co.implicit_solve(d, c, gp, vg, vhv, &r, guess);
            for k in 0..3 {
                assert!(
                    (a[k] - b[k]).abs() <= 1e-12 * b[k].abs().max(1e-12),
                    "{k}: {} {}",
                    a[k],
                    b[k]
                );
            }
            // the explicit inverse (clamp off) gives the same stage solution
            if !st.clamped(guess) && !st.clamped(b[0]) {
                let f = st.forcing(vg, vhv);
                let e =
                    network::matvec(&st.inverse(c, gp), &[r[0] + f[0], r[1] + f[1], r[2] + f[2]]);
                for k in 0..3 {
                    assert!(
                        (e[k] - b[k]).abs() <= 1e-12 * b[k].abs().max(1e-12),
                        "inverse {k}: {} {}",
                        e[k],
                        b[k]
                    );
                }
            }
        }
    }
}

#[test]
fn quantize_is_the_chains_quantize() {
    let ch = chain(12);
    let st = ChainState::new(&ch, 1e-6, GAMMA);
    for i in -3000..9000 {
        let v = i as f64 * 3.3e-4 + 1e-9 * (i % 7) as f64;
        assert_eq!(st.quantize(v) as f64, ch.adc.quantize(v), "{v}");
    }
    assert_eq!(st.quantize(f64::NAN), 0);
    let ch32 = chain(32);
    let st = ChainState::new(&ch32, 1e-6, GAMMA);
    assert_eq!(st.quantize(9.0) as f64, ch32.adc.quantize(9.0));
}

#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[test]
fn avx2_build_of_the_loop_is_bit_identical() {
    if !std::arch::is_x86_feature_detected!("avx2") {
        return;
    }
    let mut cfg = config(1e6, 10e3, 2);
    cfg.amplifier = Amplifier::Trek(Trek::DEFAULT);
    cfg.board.vm = chain(16);
    cfg.noise = Noise {
        seed: 5,
        adc_rms: [1e-4, 1e-4],
        amp_density: 1e-8,
        ..Noise::OFF
    };
    let n = 3000;
    let ca: Vec<f64> = (0..n)
        .map(|k| 200e-12 * (1.0 + 0.3 * libm::sin(k as f64 * 2e-3)))
        .collect();
    let cmd: Vec<f64> = (0..n).map(|k| if k < 1500 { 0.2 } else { 0.6 }).collect();
    let inputs = Inputs {
        command: Input::Samples(&cmd),
        ca: Input::Samples(&ca),
        rp: Input::Const(1e9),
    };
    let mut a = Simulator::new(cfg).unwrap();
    let mut b = a.clone();
    let (mut ca_, mut cb) = (vec![0; 2 * n], vec![0; 2 * n]);
    let (mut va, mut vb) = (vec![0.0; n], vec![0.0; n]);
    a.run::<true>(
        n,
        &inputs,
        &mut ca_,
        &mut Record {
            vm: Some(&mut va),
            ..Default::default()
        },
    );
    unsafe {
        b.run_avx2::<true>(
            n,
            &inputs,
            &mut cb,
            &mut Record {
                vm: Some(&mut vb),
                ..Default::default()
            },
        )
    };
    assert_eq!(ca_, cb);
    assert_eq!(va, vb);
}

/// The exact-tone split against the integrated formulation at a fine step, on a hard
/// case: Ca swinging ±40 % at 50 Hz, Rp moving, a kV sine and a kV step through a
/// Trek-like supply (slew-limited), and the junction driven into the Zener clamp by the
/// step. Both formulations solve the same ODE; the split only moves the tones' response
/// out of the integrated state.
#[test]
fn exact_tones_agree_with_the_integrated_tones() {
    let fs = 1e6;
    let n = 40_000;
    let ca: std::vec::Vec<f64> = (0..n)
        .map(|k| 200e-12 * (1.0 + 0.4 * (core::f64::consts::TAU * 50.0 * k as f64 / fs).sin()))
        .collect();
    let rp: std::vec::Vec<f64> = (0..n)
        .map(|k| 1e8 * (1.0 + 0.5 * (k as f64 * 1e-4).sin()))
        .collect();
    let cmd: std::vec::Vec<f64> = (0..n)
        .map(|k| {
            let t = k as f64 / fs;
            0.4 + 0.1 * (core::f64::consts::TAU * 100.0 * t).sin()
                + if k > 20_000 { 0.4 } else { 0.0 }
        })
        .collect();
    let inputs = Inputs {
        command: Input::Samples(&cmd),
        ca: Input::Samples(&ca),
        rp: Input::Samples(&rp),
    };
    let sim_of = |m: usize, exact: bool, trek: bool| {
        let cfg = SimConfig {
            amplifier: if trek {
                Amplifier::Trek(crate::sim::Trek {
                    gain: 5000.0,
                    ..crate::sim::Trek::DEFAULT
                })
            } else {
                Amplifier::Ideal { gain: 5000.0 }
            },
            exact_tones: exact,
            ..config(fs, 10e3, m)
        };
        let mut sim = Simulator::new(cfg).unwrap();
        sim.settle(0.4, 200e-12, 1e8).unwrap();
        run(&mut sim, n, &inputs)
    };
    for trek in [false, true] {
        let fine = sim_of(32, false, trek);
        let clamped = fine.vj.iter().filter(|v| v.abs() > 13.0).count();
        assert!(
            clamped > 0,
            "the step must drive the junction into the clamp"
        );
        let rms = |a: &[f64]| (a.iter().map(|v| v * v).sum::<f64>() / a.len() as f64).sqrt();
        let vm_rms = rms(&fine.vm);
        // (substeps, exact tones, bound before the step, in the 100 µs after it, after that);
        // measured (docs/simulator.md §2): ideal 1.2e-6 / - / 4.0e-6 and Trek 1.6e-6 / 1.2e-2 /
        // 1.9e-5 at one substep with exact tones, 1.2e-4 before the step with them integrated
        let cases: &[(usize, bool, f64, f64, f64)] = &[
            (1, true, 5e-6, if trek { 3e-2 } else { 0.5 }, 5e-5),
            (1, false, 5e-4, if trek { 3e-2 } else { 0.5 }, 5e-4),
            (2, true, 2e-6, if trek { 1e-3 } else { 1e-5 }, 2e-6),
            (4, true, 5e-7, 3e-4, 5e-7),
            (32, true, 3e-7, 3e-7, 3e-7),
        ];
        for &(m, exact, b1, b2, b3) in cases {
            let r = sim_of(m, exact, trek);
            let d: std::vec::Vec<f64> = r.vm.iter().zip(&fine.vm).map(|(a, b)| a - b).collect();
            let e1 = rms(&d[..20_000]) / vm_rms;
            let e2 = rms(&d[20_000..20_100]) / vm_rms;
            let e3 = rms(&d[20_100..]) / vm_rms;
            std::println!("trek {trek} exact {exact} {m} substeps: before step {e1:.2e}, step {e2:.2e}, after {e3:.2e}");
            assert!(
                e1 < b1 && e2 < b2 && e3 < b3,
                "trek {trek} exact {exact} m {m}: {e1:e} {e2:e} {e3:e}"
            );
        }
        // the split is what buys the accuracy at one substep: ≥ 30× before the step
        let d = |r: &Run| {
            rms(&r.vm[..20_000]
                .iter()
                .zip(&fine.vm)
                .map(|(a, b)| a - b)
                .collect::<std::vec::Vec<_>>())
        };
        assert!(d(&sim_of(1, false, trek)) > 30.0 * d(&sim_of(1, true, trek)));
    }
}

/// With exact tones `state()` and the recorded internals are the whole network state (the
/// tone part added back), equal to the integrated formulation's after a change of Ca.
#[test]
fn exact_tones_state_is_the_network_state() {
    // state() returns the whole network state (tone part included): compare with the
    // integrated formulation after the same run.
    let fs = 1e6;
    let inputs = Inputs {
        command: Input::Const(0.0),
        ca: Input::Const(150e-12),
        rp: Input::Const(1e9),
    };
    let mut a = Simulator::new(SimConfig {
        exact_tones: true,
        ..config(fs, 10e3, 8)
    })
    .unwrap();
    let mut b = Simulator::new(SimConfig {
        exact_tones: false,
        ..config(fs, 10e3, 32)
    })
    .unwrap();
    a.settle(0.0, 200e-12, 1e9).unwrap();
    b.settle(0.0, 200e-12, 1e9).unwrap();
    let (ra, rb) = (run(&mut a, 3000, &inputs), run(&mut b, 3000, &inputs));
    let (xa, xb) = (a.state(), b.state());
    assert!((xa[0] - xb[0]).abs() < 1e-5 * 12.0, "{xa:?} {xb:?}");
    assert!(
        (xa[1] - xb[1]).abs() < 1e-5 * xb[1].abs().max(1e-9),
        "{xa:?} {xb:?}"
    );
    assert!(
        (ra.vj[2999] - xa[0]).abs() < 1e-15,
        "record and state agree"
    );
    assert!(
        (rb.vj[2999] - xb[0]).abs() < 1e-15,
        "record and state agree"
    );
}

/// Fuzz finding (sim target): valid but numerically absurd parameters (a supply gain of
/// 1.8e308, fs = 7e-304 Hz) overflowed the integrator; `process` returned `Ok` with codes
/// computed from NaN. Such a block is now an error, and `settle` recovers.
#[test]
fn overflowing_state_is_an_error_not_garbage_codes() {
    let n = 37;
    let ok_inputs = Inputs {
        command: Input::Const(0.0),
        ca: Input::Const(1e-10),
        rp: Input::Const(f64::INFINITY),
    };
    let mut cfg = config(1e3, 100.0, 19);
    cfg.amplifier = Amplifier::Ideal { gain: f64::MAX };
    let mut sim = Simulator::new(cfg).unwrap();
    let mut codes = vec![0u32; 2 * n];
    let hot = Inputs {
        command: Input::Const(1.0),
        ..ok_inputs
    };
    let e = sim
        .process(n, &hot, &mut codes, &mut Record::default())
        .unwrap_err();
    assert_eq!(e.parameter(), "config");
    sim.settle(0.0, 1e-10, f64::INFINITY).unwrap();
    sim.process(n, &ok_inputs, &mut codes, &mut Record::default())
        .unwrap();
    assert!(sim.state().iter().all(|v| v.is_finite()));

    let mut tiny = Simulator::new(config(7.29e-304, 0.0, 19)).unwrap();
    let e = tiny
        .process(n, &ok_inputs, &mut codes, &mut Record::default())
        .unwrap_err();
    assert_eq!(e.parameter(), "config");
}

/// The command given per substep, as the values the per-sample form interpolates
/// linearly, gives the per-sample form's codes exactly; between samples it then follows
/// what it is given (a step inside a sample changes the codes); its length and the
/// inputs that may not take it are checked by name.
#[test]
fn command_per_substep_matches_the_per_sample_form_and_is_checked() {
    let m = 4;
    let n = 300;
    let mut cfg = config(1e6, 10e3, m);
    cfg.amplifier = Amplifier::Trek(Trek::DEFAULT);
    let cmd: Vec<f64> = (0..n)
        .map(|k| 0.4 + 0.1 * (k as f64 * 0.05).sin())
        .collect();
    // the substep ends of sample k lie between the instants of samples k − 1 and k
    let mut fine = vec![0.0; n * m];
    for k in 0..n {
        let prev = if k == 0 { cmd[0] } else { cmd[k - 1] };
        for j in 0..m {
            let o = (j + 1) as f64 / m as f64;
            fine[k * m + j] = if j + 1 == m {
                cmd[k]
            } else {
                prev + o * (cmd[k] - prev)
            };
        }
    }
    let ca = Input::Const(200e-12);
    let rp = Input::Const(f64::INFINITY);
    let mut a = Simulator::new(cfg).unwrap();
    let mut b = Simulator::new(cfg).unwrap();
    let ra = run(
        &mut a,
        n,
        &Inputs {
            command: Input::Samples(&cmd),
            ca,
            rp,
        },
    );
    let rb = run(
        &mut b,
        n,
        &Inputs {
            command: Input::Substeps(&fine),
            ca,
            rp,
        },
    );
    assert_eq!(ra.codes, rb.codes);
    assert_eq!(ra.vm, rb.vm);
    // a step in the middle of a sample: different from the linear ramp across it
    let mut stepped = fine.clone();
    for v in &mut stepped[200 * m + 2..] {
        *v += 0.2;
    }
    let mut c = Simulator::new(cfg).unwrap();
    let rc = run(
        &mut c,
        n,
        &Inputs {
            command: Input::Substeps(&stepped),
            ca,
            rp,
        },
    );
    assert_eq!(rc.vm[..200], rb.vm[..200]);
    assert!((rc.vm[205] - rb.vm[205]).abs() > 1e-3);
    // checks: the length, and per-substep values for ca
    let mut codes = vec![0u32; 2 * n];
    let e = c
        .process(
            n,
            &Inputs {
                command: Input::Substeps(&fine[1..]),
                ca,
                rp,
            },
            &mut codes,
            &mut Record::default(),
        )
        .unwrap_err();
    assert!(
        matches!(e, CoreError::Shape { name: "command", expected, got, .. } if expected == n * m && got == n * m - 1),
        "{e:?}"
    );
    let e = c
        .process(
            n,
            &Inputs {
                command: Input::Const(0.0),
                ca: Input::Substeps(&fine),
                rp,
            },
            &mut codes,
            &mut Record::default(),
        )
        .unwrap_err();
    assert_eq!(e.parameter(), "ca");
}

#[test]
fn a_steady_state_outside_the_numeric_range_is_refused_and_changes_nothing() {
    // Rm = 1e-250 Ω: the tone's steady state overflows; it was NaN in the state
    let mut cfg = config(50e3, 5.7, 4);
    cfg.board.circuit.rm = 1.2e-250;
    let mut sim = Simulator::new(cfg).unwrap();
    let before = sim.clone();
    let e = sim.settle(0.0, 200e-12, f64::INFINITY).unwrap_err();
    assert!(
        matches!(e, CoreError::NonPhysical { name: "config", .. }),
        "{e:?}"
    );
    assert_eq!(
        sim.state().map(f64::to_bits),
        before.state().map(f64::to_bits)
    );
    // a network in range still settles
    let mut ok = Simulator::new(config(50e3, 5.7, 4)).unwrap();
    ok.settle(0.0, 200e-12, f64::INFINITY).unwrap();
    assert!(ok.state().iter().all(|v| v.is_finite()));
}
