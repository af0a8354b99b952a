use selfsense_core::circuit::{Circuit, Supply};
use selfsense_core::solve::{Method, Network, Solver, Unknown};
use selfsense_core::Complex64;
use std::time::Instant;
fn main() {
    let n = 1usize << 14;
    let c = Circuit::new(31.1e3, 220e-12, 1.0, f64::INFINITY).unwrap();
    let s = Supply::new(70.7, 6.4e9, 3000e-12).unwrap();
    let net = Network::new(&c, &s, 1e3, Complex64::new(12.0, 0.0)).unwrap();
    let vm: Vec<Complex64> = (0..n).map(|i| net.phasors(100e-12 + 1e-9 * (i % 1000) as f64 / 1000.0).vm).collect();
    let vnet = [Complex64::new(12.0, 0.0)];
    let mut ca = vec![0.0; n];
    for (name, m) in [("phasor", Method::Phasor(Unknown::Rs)), ("phasor_rp", Method::Phasor(Unknown::Rp)), ("a1_exact", Method::A1Exact), ("a1", Method::A1)] {
        let solver = Solver::new(&c, &s, 1e3, m).unwrap();
        let mut best = f64::INFINITY;
        for _ in 0..40 {
            let t = Instant::now();
            for _ in 0..50 { solver.solve_ca(std::hint::black_box(&vnet), std::hint::black_box(&vm), &mut ca).unwrap(); }
            best = best.min(t.elapsed().as_secs_f64() / 50.0);
        }
        println!("{name:10} {:8.1} M/s (best of 40x50 reps, n = {n})  ca[7] = {:e}", n as f64 / best / 1e6, ca[7]);
    }
}
