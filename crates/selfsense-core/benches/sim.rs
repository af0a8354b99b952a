//! Criterion benchmark of the simulator kernel (issue 4, item 3).
//!
//! Full circuit of seed Fig. 1d at fs = 1 MHz: 12 V / 10 kHz generator, seed network with
//! the Zener clamp, Trek 50/12-like supply driven by a 0.5 Hz sine command (3 kV ± 1 kV),
//! Ca(t) and Rp(t) changing every sample, both chains with their 100 kHz low-pass and 16-bit ADCs,
//! no recording (the `upgrade_board` preset of the Python layer with a Trek supply).
//! `sim/<substeps>/<exact|integrated>/<noise>`: one `process` call per 100 000-sample block;
//! criterion's `elem/s` is simulated samples per second (target ≥ 20 M/s).
//!
//! Run: `CARGO_TARGET_DIR=/work/target-sim cargo bench -p selfsense-core --bench sim`
use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use selfsense_core::chain::{Adc, Chain};
use selfsense_core::sim::{
    Generator, Input, Inputs, Network, Noise, Record, SimConfig, Simulator, Supply, Table, Trek,
};
use std::time::Duration;

const FS: f64 = 1.0e6;
const N: usize = 100_000;

fn chain(att: f64) -> Chain {
    Chain {
        gain: 1.0,
        attenuation: att,
        cutoff: 100e3,
        q: core::f64::consts::FRAC_1_SQRT_2,
        offset: 1.25,
        adc: Adc {
            bits: 16,
            v_min: 0.0,
            v_max: 2.5,
        },
    }
}

fn config(substeps: usize, noise: bool, exact_tones: bool) -> SimConfig {
    let mut nz = Noise::OFF;
    if noise {
        // the Python `trek_noise` preset: 1 V rms ripple at 40 kHz, 0-2 kHz supply noise of
        // 1e-4·|vhv| rms, 0.5 LSB ADC noise, 8 nV/√Hz amplifier noise
        let mut ripple = Table::ZERO;
        ripple.n = 1;
        ripple.rms[0] = 1.0;
        let mut lf = Table::ZERO;
        lf.n = 2;
        lf.v[..2].copy_from_slice(&[0.0, 10000.0]);
        lf.rms[..2].copy_from_slice(&[0.0, 1.0]);
        nz = Noise {
            seed: 1,
            adc_rms: [0.5 * 2.5 / 65536.0; 2],
            amp_density: 8e-9,
            ripple,
            lf,
            ..Noise::OFF
        };
    }
    SimConfig {
        fs: FS,
        substeps,
        network: Network::SEED,
        generator: Generator::sine(12.0, 10e3),
        supply: Supply::Trek(Trek::DEFAULT),
        signal: chain(0.1),
        reference: chain(0.05),
        noise: nz,
        exact_tones,
    }
}

fn bench(c: &mut Criterion) {
    let secs: f64 = std::env::var("SELFSENSE_BENCH_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2.0);
    let ca: Vec<f64> = (0..N)
        .map(|k| 200e-12 * (1.0 + 0.5 * (k as f64 * 2.0 * std::f64::consts::PI * 5.0 / FS).sin()))
        .collect();
    let rp: Vec<f64> = (0..N)
        .map(|k| 1e10 * (1.0 + 0.1 * (k as f64 * 1e-5).sin()))
        .collect();
    let cmd: Vec<f64> = (0..N)
        .map(|k| 0.6 + 0.2 * (k as f64 * 2.0 * std::f64::consts::PI * 0.5 / FS).sin())
        .collect();
    let mut codes = vec![0u32; 2 * N];
    let mut g = c.benchmark_group("sim");
    g.measurement_time(Duration::from_secs_f64(secs))
        .warm_up_time(Duration::from_millis(500))
        .sample_size(10);
    g.throughput(Throughput::Elements(N as u64));
    // (substeps, exact tones): the accuracy default at 1 MHz and 10 kHz is one substep with
    // the tones exact; the integrated-tone cases are the previous formulation.
    for &(m, exact) in &[(1usize, true), (2, true), (1, false), (3, false)] {
        for &noise in &[false, true] {
            let mut sim = Simulator::new(config(m, noise, exact)).unwrap();
            sim.settle(0.6, 200e-12, 1e10).unwrap();
            let id = BenchmarkId::new(
                format!("{m}/{}", if exact { "exact" } else { "integrated" }),
                if noise { "noise" } else { "quiet" },
            );
            g.bench_function(id, |b| {
                b.iter(|| {
                    let inputs = Inputs {
                        command: Input::Samples(&cmd),
                        ca: Input::Samples(&ca),
                        rp: Input::Samples(&rp),
                    };
                    sim.process(N, &inputs, &mut codes, &mut Record::default())
                        .unwrap();
                    black_box(&codes);
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
