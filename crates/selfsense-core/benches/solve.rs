//! Throughput of the capacitance solves (elements per second), in cache (16 Ki elements)
//! and out of cache (4 Mi elements), with a scalar Vnet as on the board.
use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use selfsense_core::circuit::{Circuit, Supply};
use selfsense_core::solve::{Method, Network, Solver, Unknown};
use selfsense_core::Complex64;

fn readings(n: usize) -> (Circuit, Supply, Vec<Complex64>) {
    let c = Circuit::new(31.1e3, 220e-12, 1.0, f64::INFINITY).unwrap();
    let s = Supply::new(70.7, 6.4e9, 3000e-12).unwrap();
    let net = Network::new(&c, &s, 1e3, Complex64::new(12.0, 0.0)).unwrap();
    let vm = (0..n)
        .map(|i| net.phasors(100e-12 + 1e-9 * (i % 1000) as f64 / 1000.0).vm)
        .collect();
    (c, s, vm)
}

fn bench(cr: &mut Criterion) {
    let mut g = cr.benchmark_group("solve");
    for n in [1usize << 14, 1 << 22] {
        let (c, s, vm) = readings(n);
        let vnet = [Complex64::new(12.0, 0.0)];
        let mut ca = vec![0.0; n];
        g.throughput(Throughput::Elements(n as u64));
        for (name, m) in [
            ("phasor", Method::Phasor(Unknown::Rs)),
            ("phasor_rp", Method::Phasor(Unknown::Rp)),
            ("a1_exact", Method::A1Exact),
            ("a1", Method::A1),
            ("a1_printed", Method::A1Printed),
        ] {
            let solver = Solver::new(&c, &s, 1e3, m).unwrap();
            g.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
                b.iter(|| {
                    solver
                        .solve_ca(black_box(&vnet), black_box(&vm), &mut ca)
                        .unwrap()
                })
            });
        }
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
