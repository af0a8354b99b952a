//! Criterion benchmark of the simulator kernel.
//!
//! The case of `common/sim_case.rs` (full circuit at 1 MHz, time-varying Ca and Rp, Trek
//! supply), no recording.
//! `sim/<substeps>/<exact|integrated>/<noise>`: one `process` call per 100 000-sample block;
//! criterion's `elem/s` is simulated samples per second (target ≥ 20 M/s).
//! `sim_block/<n>`: the default case (one substep, tones exact, quiet) in `process` calls
//! of `n` samples, up to out-of-cache sizes.
//!
//! Run: `cargo bench -p selfsense-core --bench sim`
use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use selfsense_core::sim::Simulator;
use std::time::Duration;

#[path = "common/sim_case.rs"]
mod sim_case;
use sim_case::{config, inputs, process, N};

fn bench(c: &mut Criterion) {
    let secs: f64 = std::env::var("SELFSENSE_BENCH_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2.0);
    let (ca, rp, cmd) = inputs();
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
                    process(&mut sim, &ca, &rp, &cmd, &mut codes);
                    black_box(&codes);
                })
            });
        }
    }
    g.finish();
    // The default case (one substep, tones exact, quiet) per `process` call size: 1 000
    // samples (inputs and codes in L1/L2) to 2 000 000 (72 MB of inputs and codes: out of
    // the 4 MB L2 and streamed from memory).
    let mut g = c.benchmark_group("sim_block");
    g.measurement_time(Duration::from_secs_f64(secs))
        .warm_up_time(Duration::from_millis(500))
        .sample_size(10);
    for &n in &[1_000usize, 100_000, 2_000_000] {
        let reps = N.div_ceil(n).max(1);
        let ca: Vec<f64> = (0..n).map(|k| ca[k % N]).collect();
        let rp: Vec<f64> = (0..n).map(|k| rp[k % N]).collect();
        let cmd: Vec<f64> = (0..n).map(|k| cmd[k % N]).collect();
        let mut codes = vec![0u32; 2 * n];
        let mut sim = Simulator::new(config(1, false, true)).unwrap();
        sim.settle(0.6, 200e-12, 1e10).unwrap();
        g.throughput(Throughput::Elements((reps * n) as u64));
        g.bench_function(BenchmarkId::from_parameter(n), |b| {
            b.iter(|| {
                for _ in 0..reps {
                    process(&mut sim, &ca, &rp, &cmd, &mut codes);
                }
                black_box(&codes);
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
