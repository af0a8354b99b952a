//! Criterion benchmarks of the phase-detector kernels.
//!
//! The target case: fs = 1 MHz, f = 10 kHz, N = H = 1000 (rectangular window).
//!
//! * `block/<alg>/<dtype>/<C>ch/<size>`: one `process` call over a whole buffer, for both
//!   algorithms, int16 and f64 input, 1 and 2 channels, in cache (64 000 frames: 256 KB of
//!   int16 2-ch, 1 MB of f64 2-ch) and out of cache (≥ 256 MiB of input per case, beyond the
//!   caches). Throughput is in *elements = frames* (sample-pairs for 2 channels, samples for
//!   1 channel): criterion's `elem/s` is frames per second.
//! * `stream/<alg>/<dtype>/2ch`: one `process` call on a 1000-frame 2-channel chunk (one
//!   window out per call), the detector's state carried across calls; time per call is the
//!   figure to compare with the streaming target (≤ 3 µs end to end from Python, which adds
//!   the binding's overhead on top of this).
//!
//! Run: `CARGO_TARGET_DIR=/work/target-bench cargo bench -p selfsense-core --bench demod`
//! (≈ 1-2 minutes). Environment knobs: `SELFSENSE_BENCH_OOC_MIB` (out-of-cache input size
//! per case, default 256; 0 skips the out-of-cache cases), `SELFSENSE_BENCH_SECS`
//! (measurement time per case, default 1.5).
use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use selfsense_core::demod::{Algorithm, DetectorConfig, Frames, PhaseDetector, Sample, WindowKind};
use selfsense_core::Complex64;
use std::time::Duration;

const FS: f64 = 1.0e6;
const F: f64 = 10.0e3;
const N: usize = 1000;
const IN_CACHE_FRAMES: usize = 64_000;
const CHUNK: usize = 1000;

fn cfg(alg: Algorithm, channels: usize) -> DetectorConfig {
    DetectorConfig {
        f: F,
        fs: FS,
        window_len: N,
        hop: N,
        channels,
        algorithm: alg,
        window: WindowKind::Rectangular,
    }
}

fn alg_name(a: Algorithm) -> &'static str {
    a.name()
}

/// Deterministic test signal: a tone at f (exact integer phase: f/fs = 1/100) plus a
/// second channel at another phase and a small pseudo-random dither, as ADC codes.
fn signal_i16(frames: usize, channels: usize) -> Vec<i16> {
    let period: Vec<[f64; 2]> = (0..100)
        .map(|k| {
            let th = core::f64::consts::TAU * k as f64 / 100.0;
            [12000.0 * (th + 0.3).cos(), 9000.0 * (th - 1.1).cos()]
        })
        .collect();
    let mut x = Vec::with_capacity(frames * channels);
    let mut lcg: u32 = 0x1234_5678;
    for i in 0..frames {
        for c in 0..channels {
            lcg = lcg.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            let d = ((lcg >> 24) as f64 - 127.5) / 16.0;
            x.push((period[i % 100][c % 2] + d).round() as i16);
        }
    }
    x
}

fn to_f64(x: &[i16]) -> Vec<f64> {
    x.iter().map(|&v| v as f64 * (1.0 / 32768.0)).collect()
}

fn bench_block<S: Sample>(
    c: &mut Criterion,
    dtype: &str,
    size: &str,
    x: &[S],
    channels: usize,
    secs: f64,
) {
    let frames = x.len() / channels;
    let mut g = c.benchmark_group(format!("block/{dtype}/{channels}ch/{size}"));
    g.throughput(Throughput::Elements(frames as u64));
    g.sample_size(10);
    g.warm_up_time(Duration::from_millis(300));
    g.measurement_time(Duration::from_secs_f64(secs));
    for alg in [Algorithm::TableIq, Algorithm::Goertzel] {
        let mut det = PhaseDetector::new(cfg(alg, channels)).unwrap();
        let fr = Frames::interleaved(x, channels).unwrap();
        let mut out = vec![Complex64::new(0.0, 0.0); det.outputs_for(frames) * channels];
        g.bench_function(BenchmarkId::new(alg_name(alg), frames), |b| {
            b.iter(|| {
                // frames is a multiple of N = H, so every call emits the same windows.
                let m = det.process(black_box(&fr), &mut out).unwrap();
                black_box(&out[..m * channels]);
            })
        });
    }
    g.finish();
}

fn bench_stream<S: Sample>(c: &mut Criterion, dtype: &str, x: &[S], channels: usize, secs: f64) {
    let chunks = x.len() / channels / CHUNK;
    let mut g = c.benchmark_group(format!("stream/{dtype}/{channels}ch/chunk{CHUNK}"));
    g.throughput(Throughput::Elements(CHUNK as u64));
    g.sample_size(20);
    g.warm_up_time(Duration::from_millis(300));
    g.measurement_time(Duration::from_secs_f64(secs));
    for alg in [Algorithm::TableIq, Algorithm::Goertzel] {
        let mut det = PhaseDetector::new(cfg(alg, channels)).unwrap();
        let frames: Vec<Frames<'_, S>> = (0..chunks)
            .map(|k| {
                Frames::interleaved(
                    &x[k * CHUNK * channels..(k + 1) * CHUNK * channels],
                    channels,
                )
                .unwrap()
            })
            .collect();
        let mut out = vec![Complex64::new(0.0, 0.0); channels];
        let mut k = 0usize;
        g.bench_function(BenchmarkId::new(alg_name(alg), CHUNK), |b| {
            b.iter(|| {
                let m = det.process(black_box(&frames[k]), &mut out).unwrap();
                k = if k + 1 == chunks { 0 } else { k + 1 };
                black_box(&out[..m * channels]);
            })
        });
    }
    g.finish();
}

fn env_f64(name: &str, default: f64) -> f64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn benches(c: &mut Criterion) {
    let secs = env_f64("SELFSENSE_BENCH_SECS", 1.5);
    let ooc_mib = env_f64("SELFSENSE_BENCH_OOC_MIB", 256.0);

    // In cache.
    for ch in [1usize, 2] {
        let xi = signal_i16(IN_CACHE_FRAMES, ch);
        let xf = to_f64(&xi);
        bench_block(c, "i16", "in_cache", &xi, ch, secs);
        bench_block(c, "f64", "in_cache", &xf, ch, secs);
    }
    // Streaming, 1000-frame chunks of 2 channels (64 distinct chunks, in cache).
    {
        let xi = signal_i16(IN_CACHE_FRAMES, 2);
        let xf = to_f64(&xi);
        bench_stream(c, "i16", &xi, 2, secs);
        bench_stream(c, "f64", &xf, 2, secs);
    }
    // Out of cache: ≥ ooc_mib MiB of input per case, a multiple of N frames.
    if ooc_mib > 0.0 {
        let bytes = (ooc_mib * 1024.0 * 1024.0) as usize;
        for ch in [1usize, 2] {
            let fi = (bytes / (2 * ch)).div_ceil(N) * N;
            let xi = signal_i16(fi, ch);
            bench_block(
                c,
                "i16",
                &format!("out_of_cache_{}MB", fi * ch * 2 / 1_000_000),
                &xi,
                ch,
                secs,
            );
            drop(xi);
            let ff = (bytes / (8 * ch)).div_ceil(N) * N;
            let xf = to_f64(&signal_i16(ff, ch));
            bench_block(
                c,
                "f64",
                &format!("out_of_cache_{}MB", ff * ch * 8 / 1_000_000),
                &xf,
                ch,
                secs,
            );
        }
    }
}

criterion_group!(demod, benches);
criterion_main!(demod);
