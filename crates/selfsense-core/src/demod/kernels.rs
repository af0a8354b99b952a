//! Inner loops of the two demodulation algorithms.
//!
//! Each kernel accumulates one window's contribution from a contiguous run of frames and
//! carries its state in the caller's accumulator, so a window may be fed in any number of
//! pieces. The arithmetic is plain `a * b + c` (no fused multiply-add), so the scalar and the
//! AVX2-compiled copies of a kernel give bit-identical results.
use super::frames::{Channel, Sample};

/// Independent partial sums per channel: enough to hide FP-add latency and let the compiler
/// use full SIMD registers.
const LANES: usize = 8;

/// Table-driven I/Q over `C` interleaved channels: `acc[c] += Σ_j (tre[j], tim[j]) · x[j·C + c]`.
#[inline(always)]
pub(crate) fn iq_interleaved<S: Sample, const C: usize>(
    tre: &[f64],
    tim: &[f64],
    x: &[S],
    acc: &mut [[f64; 2]],
) {
    let n = tre.len().min(tim.len()).min(x.len() / C);
    let full = n / LANES * LANES;
    let mut ar = [[0.0f64; LANES]; C];
    let mut ai = [[0.0f64; LANES]; C];
    let (xh, xt) = x[..n * C].split_at(full * C);
    for ((xs, tr), ti) in xh
        .chunks_exact(LANES * C)
        .zip(tre[..full].chunks_exact(LANES))
        .zip(tim[..full].chunks_exact(LANES))
    {
        for l in 0..LANES {
            for c in 0..C {
                let v = xs[l * C + c].to_f64();
                ar[c][l] += tr[l] * v;
                ai[c][l] += ti[l] * v;
            }
        }
    }
    for (j, xs) in xt.chunks_exact(C).enumerate() {
        for c in 0..C {
            let v = xs[c].to_f64();
            ar[c][j] += tre[full + j] * v;
            ai[c][j] += tim[full + j] * v;
        }
    }
    for c in 0..C {
        acc[c][0] += reduce(&ar[c]);
        acc[c][1] += reduce(&ai[c]);
    }
}

/// Table-driven I/Q over one strided channel: `acc += Σ_j (tre[j], tim[j]) · x[j·stride]`.
#[inline(always)]
pub(crate) fn iq_strided<S: Sample>(tre: &[f64], tim: &[f64], ch: Channel<'_, S>, acc: &mut [f64; 2]) {
    if ch.stride == 1 {
        iq_interleaved::<S, 1>(tre, tim, ch.data, core::slice::from_mut(acc));
        return;
    }
    let mut ar = [0.0f64; LANES];
    let mut ai = [0.0f64; LANES];
    for (j, (tr, ti)) in tre.iter().zip(tim).enumerate() {
        let v = ch.data[j * ch.stride].to_f64();
        ar[j % LANES] += tr * v;
        ai[j % LANES] += ti * v;
    }
    acc[0] += reduce(&ar);
    acc[1] += reduce(&ai);
}

#[inline(always)]
fn reduce(a: &[f64; LANES]) -> f64 {
    ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]))
}

/// Goertzel recursion `s[n] = w[n]·x[n] + 2cos(ω)·s[n-1] − s[n-2]` over `C` interleaved
/// channels; `state[c] = [s[n-1], s[n-2]]`. `weights` is empty for a rectangular window.
#[inline(always)]
pub(crate) fn goertzel_interleaved<S: Sample, const C: usize>(
    coef: f64,
    weights: &[f64],
    x: &[S],
    state: &mut [[f64; 2]],
) {
    let mut s1 = [0.0f64; C];
    let mut s2 = [0.0f64; C];
    for c in 0..C {
        s1[c] = state[c][0];
        s2[c] = state[c][1];
    }
    if weights.is_empty() {
        for xs in x.chunks_exact(C) {
            for c in 0..C {
                let s = (xs[c].to_f64() - s2[c]) + coef * s1[c];
                s2[c] = s1[c];
                s1[c] = s;
            }
        }
    } else {
        for (xs, &w) in x.chunks_exact(C).zip(weights) {
            for c in 0..C {
                let s = (w * xs[c].to_f64() - s2[c]) + coef * s1[c];
                s2[c] = s1[c];
                s1[c] = s;
            }
        }
    }
    for c in 0..C {
        state[c] = [s1[c], s2[c]];
    }
}

/// Goertzel recursion over one strided channel of `n` samples.
#[inline(always)]
pub(crate) fn goertzel_strided<S: Sample>(
    coef: f64,
    weights: &[f64],
    ch: Channel<'_, S>,
    n: usize,
    state: &mut [f64; 2],
) {
    let [mut s1, mut s2] = *state;
    for j in 0..n {
        let w = if weights.is_empty() { 1.0 } else { weights[j] };
        let s = (w * ch.data[j * ch.stride].to_f64() - s2) + coef * s1;
        s2 = s1;
        s1 = s;
    }
    *state = [s1, s2];
}
