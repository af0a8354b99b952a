//! Inner loops of the two demodulation algorithms.
//!
//! Each kernel accumulates one window's contribution from a contiguous run of frames and
//! carries its state in the caller's accumulator, so a window may be fed in any number of
//! pieces. The arithmetic is plain `a * b + c` (no fused multiply-add), so the scalar and the
//! AVX2-compiled copies of a kernel give bit-identical results.
#![cfg_attr(not(feature = "alloc"), allow(dead_code))]
use super::frames::{Channel, Sample};

/// Table-driven I/Q over `C` interleaved channels, as one flat dot product.
///
/// `tre`/`tim` hold the table *expanded* by the channel count (`t[j·C + c] = t_j` for
/// every channel `c`), so the interleaved samples multiply the table element by element
/// with no shuffles: `L` lane accumulators (`L` a multiple of `C`) each belong to channel
/// `lane % C`. Returns via `acc[c] += Σ_j (tre_j, tim_j) · x[j·C + c]`.
#[inline(always)]
pub(crate) fn iq_interleaved<S: Sample, const C: usize, const L: usize>(
    tre: &[f64],
    tim: &[f64],
    x: &[S],
    acc: &mut [[f64; 2]],
) {
    debug_assert!(L.is_multiple_of(C));
    let n = tre.len().min(tim.len()).min(x.len());
    let full = n / L * L;
    let mut ar = [0.0f64; L];
    let mut ai = [0.0f64; L];
    for ((xs, tr), ti) in x[..full]
        .chunks_exact(L)
        .zip(tre[..full].chunks_exact(L))
        .zip(tim[..full].chunks_exact(L))
    {
        for l in 0..L {
            let v = xs[l].to_f64();
            ar[l] += tr[l] * v;
            ai[l] += ti[l] * v;
        }
    }
    // the tail and the reduction are written out here and in the AVX-512 kernel, not
    // shared: a helper taking the lane arrays cost half the kernel's speed (they left
    // registers), measured with the criterion pipeline bench
    for l in 0..n - full {
        let v = x[full + l].to_f64();
        ar[l] += tre[full + l] * v;
        ai[l] += tim[full + l] * v;
    }
    for (c, a) in acc[..C].iter_mut().enumerate() {
        let (mut sr, mut si) = (0.0, 0.0);
        for l in (c..L).step_by(C) {
            sr += ar[l];
            si += ai[l];
        }
        a[0] += sr;
        a[1] += si;
    }
}

/// Table-driven I/Q over one strided channel: `acc += Σ_j (tre[j·ts], tim[j·ts]) · x[j·stride]`
/// for `n` samples, `ts` being the table's own stride (its channel expansion).
///
/// Sample `j` goes to lane `j % SUB` and the lanes are added in order, exactly as
/// [`iq_interleaved`] does for one channel of `C` with `L / C = SUB` lanes each: with
/// [`strided_lanes`] the strided and the interleaved layouts of the same samples give the
/// same bits.
#[inline(always)]
pub(crate) fn iq_strided<S: Sample, const SUB: usize>(
    tre: &[f64],
    tim: &[f64],
    ts: usize,
    ch: Channel<'_, S>,
    n: usize,
    acc: &mut [f64; 2],
) {
    let mut ar = [0.0f64; SUB];
    let mut ai = [0.0f64; SUB];
    for j in 0..n {
        let v = ch.data[j * ch.stride].to_f64();
        ar[j % SUB] += tre[j * ts] * v;
        ai[j % SUB] += tim[j * ts] * v;
    }
    let (mut sr, mut si) = (0.0, 0.0);
    for l in 0..SUB {
        sr += ar[l];
        si += ai[l];
    }
    acc[0] += sr;
    acc[1] += si;
}

/// Lanes per channel of the interleaved I/Q kernel the detector runs for `channels`
/// channels (`L / C`: 16/16, 16/2, 12/3, 16/4), so that [`iq_strided`] adds in its order.
pub(crate) const fn strided_lanes(channels: usize) -> usize {
    match channels {
        1 => 16,
        2 => 8,
        _ => 4,
    }
}

/// Goertzel recursion `s[n] = w[n]·x[n] + 2cos(ω)·s[n-1] − s[n-2]` over `C` interleaved
/// channels; `state[c] = [s1, s2]` (that is `[s[n-1], s[n-2]]`). `weights` is empty for a
/// rectangular window. With `dc` not empty, `dc[c][0]` accumulates `Σ w[n]·x[n]` as well (the
/// window's weighted sum, for the DC correction; the extra add is free beside the
/// latency-bound recursion).
#[inline(always)]
pub(crate) fn goertzel_interleaved<S: Sample, const C: usize>(
    coef: f64,
    weights: &[f64],
    x: &[S],
    state: &mut [[f64; 2]],
    dc: &mut [[f64; 2]],
) {
    let mut s1 = [0.0f64; C];
    let mut s2 = [0.0f64; C];
    let mut d = [0.0f64; C];
    for c in 0..C {
        s1[c] = state[c][0];
        s2[c] = state[c][1];
    }
    // carried in the sum itself (not added per call), so chunking keeps the bits
    for (d, a) in d.iter_mut().zip(dc.iter()) {
        *d = a[0];
    }
    if weights.is_empty() {
        for xs in x.chunks_exact(C) {
            for c in 0..C {
                let u = xs[c].to_f64();
                let s = (u - s2[c]) + coef * s1[c];
                d[c] += u;
                s2[c] = s1[c];
                s1[c] = s;
            }
        }
    } else {
        for (xs, &w) in x.chunks_exact(C).zip(weights) {
            for c in 0..C {
                let u = w * xs[c].to_f64();
                let s = (u - s2[c]) + coef * s1[c];
                d[c] += u;
                s2[c] = s1[c];
                s1[c] = s;
            }
        }
    }
    for c in 0..C {
        state[c] = [s1[c], s2[c]];
    }
    for (a, dc) in dc.iter_mut().zip(d) {
        a[0] = dc;
    }
}

/// Goertzel recursion over one strided channel of `n` samples (`dc[0]` accumulates `Σ w·x`, as in
/// [`goertzel_interleaved`]).
#[inline(always)]
pub(crate) fn goertzel_strided<S: Sample>(
    coef: f64,
    weights: &[f64],
    ch: Channel<'_, S>,
    n: usize,
    state: &mut [f64; 2],
    dc: &mut [f64; 2],
) {
    let [mut s1, mut s2] = *state;
    let mut d = dc[0];
    for j in 0..n {
        let w = if weights.is_empty() { 1.0 } else { weights[j] };
        let u = w * ch.data[j * ch.stride].to_f64();
        let s = (u - s2) + coef * s1;
        d += u;
        s2 = s1;
        s1 = s;
    }
    *state = [s1, s2];
    dc[0] = d;
}

/// Explicit AVX-512 form of [`iq_interleaved`] for `i16` samples and `L = 16` lanes
/// (`C` = 1, 2 or 4): the same lanes, the same `a*b + c` order and the same reduction, so
/// the result is bit-identical to the portable kernel; written out because the compiler's
/// auto-vectorisation of the generic body varies with what it is inlined into (measured
/// 0.37 against 1.0 ns per sample-pair).
///
/// # Safety
/// The CPU must support AVX-512F/BW (checked by the caller).
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx2")]
pub(crate) unsafe fn iq_i16_avx512<const C: usize>(
    tre: &[f64],
    tim: &[f64],
    x: &[i16],
    acc: &mut [[f64; 2]],
) {
    use core::arch::x86_64::*;
    const L: usize = 16;
    let n = tre.len().min(tim.len()).min(x.len());
    let full = n / L * L;
    let (mut r0, mut r1, mut i0, mut i1) = (
        _mm512_setzero_pd(),
        _mm512_setzero_pd(),
        _mm512_setzero_pd(),
        _mm512_setzero_pd(),
    );
    let mut j = 0;
    while j < full {
        // SAFETY: j + 16 <= full <= n <= len of x, tre and tim; unaligned loads.
        unsafe {
            let v32 =
                _mm512_cvtepi16_epi32(_mm256_loadu_si256(x.as_ptr().add(j) as *const __m256i));
            let lo = _mm512_cvtepi32_pd(_mm512_castsi512_si256(v32));
            let hi = _mm512_cvtepi32_pd(_mm512_extracti64x4_epi64::<1>(v32));
            r0 = _mm512_add_pd(r0, _mm512_mul_pd(_mm512_loadu_pd(tre.as_ptr().add(j)), lo));
            r1 = _mm512_add_pd(
                r1,
                _mm512_mul_pd(_mm512_loadu_pd(tre.as_ptr().add(j + 8)), hi),
            );
            i0 = _mm512_add_pd(i0, _mm512_mul_pd(_mm512_loadu_pd(tim.as_ptr().add(j)), lo));
            i1 = _mm512_add_pd(
                i1,
                _mm512_mul_pd(_mm512_loadu_pd(tim.as_ptr().add(j + 8)), hi),
            );
        }
        j += L;
    }
    let mut ar = [0.0f64; L];
    let mut ai = [0.0f64; L];
    // SAFETY: the arrays hold 16 f64 each.
    unsafe {
        _mm512_storeu_pd(ar.as_mut_ptr(), r0);
        _mm512_storeu_pd(ar.as_mut_ptr().add(8), r1);
        _mm512_storeu_pd(ai.as_mut_ptr(), i0);
        _mm512_storeu_pd(ai.as_mut_ptr().add(8), i1);
    }
    for l in 0..n - full {
        let v = x[full + l] as f64;
        ar[l] += tre[full + l] * v;
        ai[l] += tim[full + l] * v;
    }
    for (c, a) in acc[..C].iter_mut().enumerate() {
        let (mut sr, mut si) = (0.0, 0.0);
        for l in (c..L).step_by(C) {
            sr += ar[l];
            si += ai[l];
        }
        a[0] += sr;
        a[1] += si;
    }
}

#[cfg(all(test, feature = "std", target_arch = "x86_64"))]
mod tests {
    use super::*;

    #[test]
    fn avx512_i16_kernel_is_bit_identical_to_the_portable_one() {
        if !std::arch::is_x86_feature_detected!("avx512bw") {
            return;
        }
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) as i64
        };
        for &(c, frames) in &[
            (1usize, 1000usize),
            (2, 1000),
            (2, 37),
            (4, 250),
            (2, 7),
            (1, 3),
        ] {
            let n = c * frames;
            let x: Vec<i16> = (0..n).map(|_| (rnd() % 65536 - 32768) as i16).collect();
            let tre: Vec<f64> = (0..n).map(|i| ((i / c) as f64 * 0.0628).cos()).collect();
            let tim: Vec<f64> = (0..n).map(|i| -((i / c) as f64 * 0.0628).sin()).collect();
            let mut a = vec![[0.25f64, -0.5]; c];
            let mut b = a.clone();
            match c {
                1 => {
                    iq_interleaved::<i16, 1, 16>(&tre, &tim, &x, &mut a);
                    unsafe { iq_i16_avx512::<1>(&tre, &tim, &x, &mut b) };
                }
                2 => {
                    iq_interleaved::<i16, 2, 16>(&tre, &tim, &x, &mut a);
                    unsafe { iq_i16_avx512::<2>(&tre, &tim, &x, &mut b) };
                }
                _ => {
                    iq_interleaved::<i16, 4, 16>(&tre, &tim, &x, &mut a);
                    unsafe { iq_i16_avx512::<4>(&tre, &tim, &x, &mut b) };
                }
            }
            assert_eq!(a, b, "C = {c}, frames = {frames}");
        }
    }
}
