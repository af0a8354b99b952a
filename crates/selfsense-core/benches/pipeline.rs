//! Fused pipeline throughput: one actuator (in cache, out of cache, 1000-frame streaming
//! chunks) and batches of actuators across threads. One element = one sample-pair.
use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use selfsense_core::demod::{Algorithm, Frames};
use selfsense_core::pipeline::{process_batch, Pipeline, PipelineConfig, WindowRecord};
use selfsense_core::solve::Network;
use selfsense_core::Complex64;

const FS: f64 = 1e6;
const F: f64 = 1e4;
const N: usize = 1000;

fn config() -> PipelineConfig {
    PipelineConfig::seed_loop(F, FS, N, Algorithm::TableIq)
}

/// int16 codes of `windows` windows (Ca = 200 pF, 1 mV per code).
fn codes(windows: usize) -> Vec<i16> {
    let c = config();
    let vm = Network::new(&c.circuit, &c.supply, F, Complex64::new(12.0, 0.0))
        .unwrap()
        .phasors(200e-12)
        .vm;
    let mut x = Vec::with_capacity(2 * N * windows);
    for m in 0..N * windows {
        let e = Complex64::from_polar(1.0, core::f64::consts::TAU * F / FS * (m % 100) as f64);
        x.push((12_000.0 * e.re).round() as i16);
        x.push(((vm * e).re * 1000.0).round() as i16);
    }
    x
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("pipeline");
    g.sample_size(10);
    let ooc_mib: usize = std::env::var("SELFSENSE_BENCH_OOC_MIB")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(128);
    for (label, windows) in [
        ("in_cache_256KB", 64usize),
        ("out_of_cache", ooc_mib * 1024 * 1024 / (4 * N)),
    ] {
        if windows == 0 {
            continue;
        }
        let x = codes(windows);
        let frames = Frames::interleaved(&x, 2).unwrap();
        g.throughput(Throughput::Elements((N * windows) as u64));
        g.bench_function(label, |b| {
            let mut p = Pipeline::new(&config()).unwrap();
            p.set_setpoint(0.02);
            let mut recs = vec![WindowRecord::default(); windows];
            b.iter(|| {
                p.reset();
                p.process(black_box(&frames), &mut recs).unwrap()
            })
        });
    }
    let x = codes(64);
    g.throughput(Throughput::Elements(N as u64));
    g.bench_function("streaming_1000_frame_chunks", |b| {
        let mut p = Pipeline::new(&config()).unwrap();
        let mut recs = [WindowRecord::default(); 1];
        let mut k = 0usize;
        b.iter(|| {
            let chunk = Frames::interleaved(&x[2 * N * k..2 * N * (k + 1)], 2).unwrap();
            k = (k + 1) % 64;
            p.process(&chunk, &mut recs).unwrap()
        })
    });
    // batches of actuators on 1 and 2 threads
    let per = 64;
    let x = codes(per);
    for actuators in [16usize, 64] {
        for threads in [1usize, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            g.throughput(Throughput::Elements((N * per * actuators) as u64));
            g.bench_with_input(
                BenchmarkId::new(format!("batch_{actuators}_actuators"), threads),
                &threads,
                |b, _| {
                    let mut pipes: Vec<Pipeline> = (0..actuators)
                        .map(|_| Pipeline::new(&config()).unwrap())
                        .collect();
                    let frames: Vec<Frames<'_, i16>> = (0..actuators)
                        .map(|_| Frames::interleaved(&x, 2).unwrap())
                        .collect();
                    let mut bufs = vec![vec![WindowRecord::default(); per]; actuators];
                    b.iter(|| {
                        pipes.iter_mut().for_each(Pipeline::reset);
                        let mut views: Vec<&mut [WindowRecord]> =
                            bufs.iter_mut().map(|v| v.as_mut_slice()).collect();
                        pool.install(|| process_batch(&mut pipes, &frames, &mut views))
                            .unwrap()
                    })
                },
            );
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
