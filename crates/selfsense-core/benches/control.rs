//! Throughput of the controllers' step functions (steps per second on one core).
use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use selfsense_core::control::{AntiWindup, LowPass1, Pid, PidConfig};

fn bench_pid(c: &mut Criterion) {
    let n = 100_000usize;
    let y: Vec<f64> = (0..n).map(|k| (k as f64 * 1e-3).sin()).collect();
    let mut g = c.benchmark_group("pid");
    g.throughput(Throughput::Elements(n as u64));
    g.sample_size(20);
    for (name, aw) in [
        ("conditional", AntiWindup::Conditional),
        ("back_calculation", AntiWindup::BackCalculation),
    ] {
        let cfg = PidConfig {
            tf: 0.002,
            out_min: 0.0,
            out_max: 1.2,
            slew: 500.0,
            anti_windup: aw,
            ..PidConfig::new(0.045, 0.9, 0.001, 1e-3)
        };
        g.bench_function(format!("step_{name}"), |b| {
            let mut pid = Pid::new(black_box(cfg)).unwrap(); // a runtime configuration, as from Python
            b.iter(|| {
                let mut acc = 0.0;
                for &m in &y {
                    acc += pid.step(black_box(0.5), m, 0.0).u;
                }
                acc
            })
        });
    }
    g.bench_function("lowpass1", |b| {
        let mut lp = LowPass1::new(5.0, 1e-3).unwrap();
        b.iter(|| {
            let mut acc = 0.0;
            for &m in &y {
                acc += lp.step(m);
            }
            acc
        })
    });
    g.finish();
}

criterion_group!(benches, bench_pid);
criterion_main!(benches);
