//! Throughput probe of the simulator kernel (the case of `benches/sim.rs`), small enough to
//! run under `valgrind --tool=callgrind` for load-independent instruction counts.
//!
//! `cargo run --release -p selfsense-core --example sim_probe -- <substeps> <noise 0|1> <samples> [exact_tones 0|1]`
//! prints simulated samples per second and a checksum of the codes (for bit-identity checks).
use selfsense_core::chain::{Adc, Chain};
use selfsense_core::sim::{
    Generator, Input, Inputs, Network, Noise, Record, SimConfig, Simulator, Supply, Table, Trek,
};
use std::time::Instant;

const FS: f64 = 1.0e6;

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

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let m: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1);
    let noise = args.get(2).map(|s| s == "1").unwrap_or(true);
    let total: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(2_000_000);
    let exact_tones = args.get(4).map(|s| s != "0").unwrap_or(true);
    let mut nz = Noise::OFF;
    if noise {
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
    let cfg = SimConfig {
        fs: FS,
        substeps: m,
        network: Network::SEED,
        generator: Generator::sine(12.0, 10e3),
        supply: Supply::Trek(Trek::DEFAULT),
        signal: chain(0.1),
        reference: chain(0.05),
        noise: nz,
        exact_tones,
    };
    const N: usize = 100_000;
    let ca: Vec<f64> = (0..N)
        .map(|k| 200e-12 * (1.0 + 0.5 * (k as f64 * 2.0 * std::f64::consts::PI * 5.0 / FS).sin()))
        .collect();
    let rp: Vec<f64> = (0..N)
        .map(|k| 1e10 * (1.0 + 0.1 * (k as f64 * 1e-5).sin()))
        .collect();
    let cmd: Vec<f64> = (0..N)
        .map(|k| 0.6 + 0.2 * (k as f64 * 2.0 * std::f64::consts::PI * 0.5 / FS).sin())
        .collect();
    let mut sim = Simulator::new(cfg).unwrap();
    sim.settle(0.6, 200e-12, 1e10).unwrap();
    let mut codes = vec![0u32; 2 * N];
    let mut sum: u64 = 0;
    let t0 = Instant::now();
    let mut done = 0;
    while done < total {
        let inputs = Inputs {
            command: Input::Samples(&cmd),
            ca: Input::Samples(&ca),
            rp: Input::Samples(&rp),
        };
        sim.process(N, &inputs, &mut codes, &mut Record::default())
            .unwrap();
        done += N;
    }
    let dt = t0.elapsed().as_secs_f64();
    for (i, &c) in codes.iter().enumerate() {
        sum = sum.wrapping_mul(31).wrapping_add(c as u64 ^ i as u64);
    }
    println!(
        "substeps {m} noise {noise}: {:.2} M samples/s checksum of the last block {sum:016x}",
        done as f64 / dt / 1e6
    );
}
