//! Throughput probe of the simulator kernel (the case of `benches/common/sim_case.rs`), small enough to
//! run under `valgrind --tool=callgrind` for load-independent instruction counts.
//!
//! `cargo run --release -p selfsense-core --example sim_probe -- <substeps> <noise 0|1> <samples> [exact_tones 0|1]`
//! prints simulated samples per second and a checksum of the codes (for bit-identity checks).
use selfsense_core::sim::Simulator;
use std::time::Instant;

#[path = "../benches/common/sim_case.rs"]
mod sim_case;
use sim_case::{config, inputs, process, N};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let m: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1);
    let noise = args.get(2).map(|s| s == "1").unwrap_or(true);
    let total: usize = args
        .get(3)
        .and_then(|s| s.parse().ok())
        .unwrap_or(2_000_000);
    let exact_tones = args.get(4).map(|s| s != "0").unwrap_or(true);
    let cfg = config(m, noise, exact_tones);
    let (ca, rp, cmd) = inputs();
    let mut sim = Simulator::new(cfg).unwrap();
    sim.settle(0.6, 200e-12, 1e10).unwrap();
    let mut codes = vec![0u32; 2 * N];
    let mut sum: u64 = 0;
    let t0 = Instant::now();
    let mut done = 0;
    while done < total {
        process(&mut sim, &ca, &rp, &cmd, &mut codes);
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
