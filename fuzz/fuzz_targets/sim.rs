//! The circuit simulator: arbitrary configurations (network, generator with DDS,
//! Ideal/Trek/EMCO supplies, chains, noise), `settle`, and a short `process` with
//! constant or per-sample inputs, in chunks. Each run is kept cheap (<= 96 samples).
//!
//! Contract checked:
//! * `Simulator::new` and `settle` succeed or name the bad parameter;
//! * a rejected `process` or `settle` (bad input, wrong lengths) leaves the simulator as
//!   it was: afterwards it produces bit for bit what an untouched copy produces;
//! * every code is inside its ADC's range `[offset_code, offset_code + 2^bits − 1]`;
//! * after an accepted block the network state and the recordings are finite (no silent
//!   NaN behind the integer codes);
//! * chunking invariance, bit for bit: the same inputs in arbitrary chunks give the codes
//!   of one block.
#![no_main]
use libfuzzer_sys::fuzz_target;
use selfsense_core::board::{Board, Clamp};
use selfsense_core::chain::Chain;
use selfsense_core::circuit::{Circuit, Supply as CircuitSupply};
use selfsense_core::sim::{
    Amplifier, Dds, Emco, Generator, Input, Inputs, Noise, Record, SimConfig, Simulator, Table,
    Tone, Trek,
};
use selfsense_fuzz::{any_f64, assert_named, chunks, finite_f64, int_in, log_uniform, physical};

fuzz_target!(|data: &[u8]| {
    let mut u = arbitrary::Unstructured::new(data);
    let cfg = config(&mut u);
    let mut sim = match Simulator::new(cfg) {
        Ok(s) => s,
        Err(e) => return assert_named(&e),
    };
    if u.arbitrary().unwrap_or(false) {
        let (cmd, ca, rp) = (
            value(&mut u, 1.0),
            physical(&mut u, 1e-12, 1e-8),
            rp(&mut u),
        );
        let before = sim.clone();
        if let Err(e) = sim.settle(cmd, ca, rp) {
            assert_named(&e);
            assert_eq!(
                sim.state().map(f64::to_bits),
                before.state().map(f64::to_bits)
            );
        }
    }
    let n = int_in(&mut u, 0, 96);
    let per_sample = u.arbitrary::<bool>().unwrap_or(false);
    let ca_v: Vec<f64> = (0..n).map(|_| log_uniform(&mut u, 1e-12, 1e-8)).collect();
    let cmd_v: Vec<f64> = (0..n).map(|_| finite_f64(&mut u, 1.0)).collect();
    let rp_v: Vec<f64> = (0..n).map(|_| rp(&mut u)).collect();
    let (c0, a0, r0) = (
        finite_f64(&mut u, 1.0),
        log_uniform(&mut u, 1e-12, 1e-8),
        rp(&mut u),
    );
    let inputs_for = |a: usize, b: usize| {
        if per_sample {
            Inputs {
                command: Input::Samples(&cmd_v[a..b]),
                ca: Input::Samples(&ca_v[a..b]),
                rp: Input::Samples(&rp_v[a..b]),
            }
        } else {
            Inputs {
                command: Input::Const(c0),
                ca: Input::Const(a0),
                rp: Input::Const(r0),
            }
        }
    };
    // one block
    let mut whole = sim.clone();
    let mut codes = vec![0u32; 2 * n];
    let (mut vj, mut q) = (vec![0.0; n], vec![0.0; n]);
    let r = whole.process(
        n,
        &inputs_for(0, n),
        &mut codes,
        &mut Record {
            vj: Some(&mut vj),
            q: Some(&mut q),
            ..Default::default()
        },
    );
    if let Err(e) = r {
        // numerically absurd parameters: the overflow is reported, never silent
        assert!(
            matches!(
                e,
                selfsense_core::CoreError::NonPhysical { name: "config", .. }
            ),
            "{e}"
        );
        return;
    }
    check_codes(&cfg, &codes);
    assert!(
        whole.state().iter().all(|v| v.is_finite()),
        "state {:?} after {n} samples of {cfg:?}",
        whole.state()
    );
    assert!(
        vj.iter().chain(&q).all(|v| v.is_finite()),
        "non-finite recording for {cfg:?}"
    );
    // in chunks, with rejected calls in between
    let mut got = Vec::with_capacity(2 * n);
    let mut at = 0;
    for len in chunks(&mut u, n) {
        if u.ratio(1, 4).unwrap_or(false) {
            let untouched = sim.clone();
            reject(&mut u, &mut sim, len);
            let mut a = vec![0u32; 2 * len];
            let mut b = vec![0u32; 2 * len];
            sim.process(
                len,
                &inputs_for(at, at + len),
                &mut a,
                &mut Record::default(),
            )
            .expect("valid");
            let mut t = untouched;
            t.process(
                len,
                &inputs_for(at, at + len),
                &mut b,
                &mut Record::default(),
            )
            .expect("valid");
            assert_eq!(a, b, "a rejected call changed the simulator");
            got.extend(a);
        } else {
            let mut a = vec![0u32; 2 * len];
            sim.process(
                len,
                &inputs_for(at, at + len),
                &mut a,
                &mut Record::default(),
            )
            .expect("valid");
            got.extend(a);
        }
        at += len;
    }
    assert_eq!(got, codes, "chunked simulation differs from one block");
});

/// A call the simulator must refuse without changing its state.
fn reject(u: &mut arbitrary::Unstructured<'_>, sim: &mut Simulator, len: usize) {
    let bad = [f64::NAN, f64::INFINITY, -1.0, 0.0][int_in(u, 0, 3)];
    let m = len.max(1);
    let mut codes = vec![0u32; 2 * m];
    let e = match int_in(u, 0, 4) {
        0 => sim.process(
            m,
            &Inputs {
                command: Input::Const(if bad.is_finite() { f64::NAN } else { bad }),
                ca: Input::Const(1e-10),
                rp: Input::Const(f64::INFINITY),
            },
            &mut codes,
            &mut Record::default(),
        ),
        1 => sim.process(
            m,
            &Inputs {
                command: Input::Const(0.0),
                ca: Input::Const(bad),
                rp: Input::Const(f64::INFINITY),
            },
            &mut codes,
            &mut Record::default(),
        ),
        2 => sim.process(
            m,
            &Inputs {
                command: Input::Const(0.0),
                ca: Input::Samples(&vec![1e-10; m + 1]),
                rp: Input::Const(1e9),
            },
            &mut codes,
            &mut Record::default(),
        ),
        3 => sim.process(
            m,
            &Inputs {
                command: Input::Const(0.0),
                ca: Input::Const(1e-10),
                rp: Input::Const(1e9),
            },
            &mut codes[1..],
            &mut Record::default(),
        ),
        _ => sim.settle(0.0, bad, 1e9),
    };
    assert_named(&e.expect_err("a bad call was accepted"));
}

fn check_codes(cfg: &SimConfig, codes: &[u32]) {
    for (i, &c) in codes.iter().enumerate() {
        // (Vnet, Vm) per sample
        let chain = if i % 2 == 0 {
            &cfg.board.vnet
        } else {
            &cfg.board.vm
        };
        let (lo, hi) = chain.adc.code_range();
        assert!(
            (lo..=hi).contains(&(c as f64)),
            "code {c} outside [{lo}, {hi}]"
        );
    }
}

fn value(u: &mut arbitrary::Unstructured<'_>, bound: f64) -> f64 {
    if u.ratio(1, 16).unwrap_or(false) {
        any_f64(u)
    } else {
        finite_f64(u, bound)
    }
}

/// A valid Rp, Ω (`inf` half the time).
fn rp(u: &mut arbitrary::Unstructured<'_>) -> f64 {
    if u.arbitrary().unwrap_or(true) {
        f64::INFINITY
    } else {
        log_uniform(u, 1e3, 1e15)
    }
}

fn chain(u: &mut arbitrary::Unstructured<'_>) -> Chain {
    let mut c = selfsense_fuzz::chain(u);
    // keep the ADC ranges sane here: the chain target covers the rest
    c.adc.bits = int_in(u, 1, 32) as u32;
    // the simulator writes unsigned codes: a non-negative offset code (or none)
    c.adc.offset_code = if u.ratio(1, 4).unwrap_or(false) {
        int_in(u, 0, 4096) as i64
    } else {
        0
    };
    c
}

fn table(u: &mut arbitrary::Unstructured<'_>) -> Table {
    let n = int_in(u, 0, 9);
    let mut t = Table::ZERO;
    t.n = n;
    let mut v = 0.0;
    for i in 0..n.min(8) {
        v += physical(u, 1.0, 1e3);
        t.v[i] = v;
        t.rms[i] = physical(u, 1e-3, 10.0);
    }
    t
}

fn config(u: &mut arbitrary::Unstructured<'_>) -> SimConfig {
    let fs = physical(u, 1e3, 1e7);
    let n_tones = int_in(u, 0, 9);
    let mut tones = [Tone::default(); 8];
    for t in tones.iter_mut().take(n_tones.min(8)) {
        *t = Tone {
            amplitude: value(u, 20.0),
            frequency: if u.ratio(1, 16).unwrap_or(false) {
                any_f64(u)
            } else {
                fs * log_uniform(u, 1e-6, 0.4999)
            },
            phase: value(u, 7.0),
        };
    }
    let dds = u.ratio(1, 4).unwrap_or(false).then(|| Dds {
        clock: physical(u, 1e5, 1e8),
        acc_bits: int_in(u, 0, 50) as u32,
        phase_bits: int_in(u, 0, 50) as u32,
        dac_bits: int_in(u, 0, 20) as u32,
    });
    let supply = match int_in(u, 0, 2) {
        0 => Amplifier::Ideal {
            gain: value(u, 1e4),
        },
        1 => Amplifier::Trek(Trek {
            gain: physical(u, 1.0, 1e4),
            slew: physical(u, 1e3, 1e9),
            bandwidth: physical(u, 1.0, 1e6),
            i_limit: physical(u, 1e-6, 1.0),
            v_max: physical(u, 1.0, 2e4),
        }),
        _ => Amplifier::Emco(Emco {
            gain: physical(u, 1.0, 1e4),
            dead_time: physical(u, 1e-4, 0.3),
            tau_rise: physical(u, 1e-4, 1.0),
            tau_fall: physical(u, 1e-3, 10.0),
            v_max: physical(u, 1.0, 1e4),
        }),
    };
    let s = Board::SEED;
    let board = Board {
        circuit: Circuit {
            rm: physical(u, s.circuit.rm / 100.0, s.circuit.rm * 100.0),
            ct: physical(u, s.circuit.ct / 100.0, s.circuit.ct * 100.0),
            rs: if u.arbitrary().unwrap_or(false) {
                0.0
            } else {
                physical(u, 0.01, 1e5)
            },
            rp: f64::INFINITY,
        },
        supply: CircuitSupply {
            rps: physical(u, 0.1, 1e4),
            rpp: if u.arbitrary().unwrap_or(false) {
                f64::INFINITY
            } else {
                physical(u, 1e5, 1e12)
            },
            cf: physical(u, 1e-11, 1e-6),
            r_source: f64::INFINITY,
        },
        clamp: Clamp {
            v: if u.arbitrary().unwrap_or(false) {
                f64::INFINITY
            } else {
                physical(u, 1.0, 100.0)
            },
            r: physical(u, 0.1, 1e3),
        },
        vnet: chain(u),
        vm: chain(u),
        f: fs / 8.0,
        fs,
        ..s
    };
    SimConfig {
        board,
        substeps: int_in(u, 0, 33),
        generator: Generator {
            tones,
            n_tones,
            offset: value(u, 5.0),
            dds,
        },
        amplifier: supply,
        noise: Noise {
            seed: u.arbitrary().unwrap_or(0),
            adc_rms: [physical(u, 1e-6, 1e-2), physical(u, 1e-6, 1e-2)],
            amp_density: physical(u, 1e-10, 1e-6),
            ripple_frequency: physical(u, 1.0, 1e5),
            ripple: table(u),
            lf: table(u),
            lf_cutoff: physical(u, 1.0, 1e5),
            supply_scale: physical(u, 1e-3, 10.0),
        },
        // both formulations: tones carried exactly (the default) or integrated
        exact_tones: u.arbitrary().unwrap_or(true),
    }
}
