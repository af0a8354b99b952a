//! Inner loops of the two demodulation algorithms.
//!
//! Each kernel accumulates one window's contribution from a contiguous run of frames and
//! carries its state in the caller's accumulator, so a window may be fed in any number of
//! pieces. The arithmetic is plain `a * b + c` (no fused multiply-add), so the scalar and the
//! AVX2-compiled copies of a kernel give bit-identical results.
#![cfg_attr(not(feature = "alloc"), allow(dead_code))]
use super::frames::{Channel, Sample};

/// The arithmetic of the floating-point table I/Q kernels: `f64` (the host's, and the
/// reference precision) or `f32` (for MCUs whose FPU is single precision, such as the
/// Cortex-M4F). A window's partial sums are added to the caller's `f64` accumulator.
pub(crate) trait Lane:
    Copy + core::ops::Add<Output = Self> + core::ops::Mul<Output = Self> + core::ops::AddAssign
{
    /// Zero.
    const ZERO: Self;
    /// A sample in this precision.
    fn of<S: Sample>(x: S) -> Self;
    /// The value as `f64` (exact).
    fn wide(self) -> f64;
}

impl Lane for f64 {
    const ZERO: f64 = 0.0;
    #[inline(always)]
    fn of<S: Sample>(x: S) -> f64 {
        x.to_f64()
    }
    #[inline(always)]
    fn wide(self) -> f64 {
        self
    }
}

impl Lane for f32 {
    const ZERO: f32 = 0.0;
    #[inline(always)]
    fn of<S: Sample>(x: S) -> f32 {
        x.to_f32()
    }
    #[inline(always)]
    fn wide(self) -> f64 {
        self as f64
    }
}

/// Table-driven I/Q over `C` interleaved channels, as one flat dot product.
///
/// `tre`/`tim` hold the table *expanded* by the channel count (`t[j·C + c] = t_j` for
/// every channel `c`), so the interleaved samples multiply the table element by element
/// with no shuffles: `L` lane accumulators (`L` a multiple of `C`) each belong to channel
/// `lane % C`. Returns via `acc[c] += Σ_j (tre_j, tim_j) · x[j·C + c]`, summed in the
/// table's precision `T`.
#[inline(always)]
pub(crate) fn iq_interleaved<T: Lane, S: Sample, const C: usize, const L: usize>(
    tre: &[T],
    tim: &[T],
    x: &[S],
    acc: &mut [[f64; 2]],
) {
    debug_assert!(L.is_multiple_of(C));
    let n = tre.len().min(tim.len()).min(x.len());
    let full = n / L * L;
    let mut ar = [T::ZERO; L];
    let mut ai = [T::ZERO; L];
    for ((xs, tr), ti) in x[..full]
        .chunks_exact(L)
        .zip(tre[..full].chunks_exact(L))
        .zip(tim[..full].chunks_exact(L))
    {
        for l in 0..L {
            let v = T::of(xs[l]);
            ar[l] += tr[l] * v;
            ai[l] += ti[l] * v;
        }
    }
    // the tail and the reduction are written out here and in the AVX-512 kernel, not
    // shared: a helper taking the lane arrays cost half the kernel's speed (they left
    // registers), measured with the criterion pipeline bench
    for l in 0..n - full {
        let v = T::of(x[full + l]);
        ar[l] += tre[full + l] * v;
        ai[l] += tim[full + l] * v;
    }
    for (c, a) in acc[..C].iter_mut().enumerate() {
        let (mut sr, mut si) = (T::ZERO, T::ZERO);
        for l in (c..L).step_by(C) {
            sr += ar[l];
            si += ai[l];
        }
        a[0] += sr.wide();
        a[1] += si.wide();
    }
}

/// Exact integer I/Q over `C` interleaved channels of int16 ADC codes: `tq` holds the
/// Q15 table un-expanded and interleaved, `(re_j, im_j)`, and
/// `acc[c] += (Σ_j re_j·x[j·C + c], Σ_j im_j·x[j·C + c])` is summed exactly in `i64`
/// (each product is below 2^30 in magnitude) and added as `f64`, which is exact while a
/// window's sums stay below 2^53 (the detector allows at most 2^23 samples per window
/// for this kernel). Integer sums do not depend on their order, so the result is the
/// same bits on every machine and for every way of cutting the stream into blocks. Each
/// product is a 16 × 16 → 64-bit multiply-accumulate, one `SMLALBB`/`SMLALBT` on a
/// Cortex-M4 or M7.
#[inline(always)]
pub(crate) fn iq_q15_interleaved<const C: usize>(tq: &[i16], x: &[i16], acc: &mut [[f64; 2]]) {
    let (mut ar, mut ai) = ([0i64; C], [0i64; C]);
    q15_sums::<C>(tq, x, &mut ar, &mut ai);
    for c in 0..C {
        acc[c][0] += ar[c] as f64;
        acc[c][1] += ai[c] as f64;
    }
}

/// The integer sums of [`iq_q15_interleaved`], added to `ar` (real parts) and `ai`.
#[inline(always)]
fn q15_sums<const C: usize>(tq: &[i16], x: &[i16], ar: &mut [i64; C], ai: &mut [i64; C]) {
    for (xs, t) in x.chunks_exact(C).zip(tq.chunks_exact(2)) {
        let (re, im) = (t[0] as i32, t[1] as i32);
        for c in 0..C {
            let v = xs[c] as i32;
            ar[c] += (v * re) as i64;
            ai[c] += (v * im) as i64;
        }
    }
}

/// [`iq_q15_interleaved`] for two channels, the fused pipeline's (the same sums). On
/// Arm cores with the DSP extension (Cortex-M4, M7) the loop is written out
/// ([`iq_q15_two_dsp`]); elsewhere it is the portable kernel.
#[inline(always)]
pub(crate) fn iq_q15_two(tq: &[i16], x: &[i16], acc: &mut [[f64; 2]]) {
    #[cfg(all(target_arch = "arm", target_feature = "dsp", target_endian = "little"))]
    {
        iq_q15_two_dsp(tq, x, acc)
    }
    #[cfg(not(all(target_arch = "arm", target_feature = "dsp", target_endian = "little")))]
    {
        iq_q15_interleaved::<2>(tq, x, acc)
    }
}

/// The Cortex-M4/M7 loop of [`iq_q15_two`]: a frame `(vnet, vm)` and a table entry
/// `(re, im)` are each one 32-bit word of two int16 halves, and the frame's four products
/// are one `SMLALBB`, `SMLALBT`, `SMLALTB` and `SMLALTT` each (16 × 16 + 64 bits, one
/// cycle each on an M4), four frames per iteration with the four 64-bit sums in eight
/// registers: 27 instructions per four frames. The compiler's own loop spilled the sums
/// to the stack, which made it several times slower on the emulated M4.
#[cfg(all(target_arch = "arm", target_feature = "dsp", target_endian = "little"))]
#[inline(never)]
fn iq_q15_two_dsp(tq: &[i16], x: &[i16], acc: &mut [[f64; 2]]) {
    let n = (x.len() / 2).min(tq.len() / 2);
    let whole = n & !3; // whole iterations of four frames
    let mut s = [[0u32; 2]; 4];
    if whole > 0 {
        let (mut xp, mut tp) = (x.as_ptr(), tq.as_ptr());
        // SAFETY: reads the first `whole` frames of `x` and entries of `tq` (in bounds:
        // `whole <= n`, a multiple of four, the frames of one iteration) as words of two
        // int16 (unaligned word loads are allowed on the M4/M7 for normal memory); the
        // end pointer is kept in an 8-byte stack slot that the block pushes and pops, so
        // the register that brought it in is free for the frame word.
        unsafe {
            let end = xp.add(2 * whole);
            // one frame: its word and its table entry's, and the four products
            macro_rules! frame {
                () => {
                    concat!(
                        "ldr {w}, [{xp}], #4\n",
                        "ldr {u}, [{tp}], #4\n",
                        "smlalbb {a0l}, {a0h}, {w}, {u}\n",
                        "smlalbt {a1l}, {a1h}, {w}, {u}\n",
                        "smlaltb {a2l}, {a2h}, {w}, {u}\n",
                        "smlaltt {a3l}, {a3h}, {w}, {u}",
                    )
                };
            }
            core::arch::asm!(
                "str {w}, [sp, #-8]!",
                "2:",
                frame!(),
                frame!(),
                frame!(),
                frame!(),
                "ldr {w}, [sp]",
                "cmp {xp}, {w}",
                "bne 2b",
                "add sp, sp, #8",
                xp = inout(reg) xp,
                tp = inout(reg) tp,
                w = inout(reg) end => _,
                u = out(reg) _,
                a0l = inout(reg) s[0][0],
                a0h = inout(reg) s[0][1],
                a1l = inout(reg) s[1][0],
                a1h = inout(reg) s[1][1],
                a2l = inout(reg) s[2][0],
                a2h = inout(reg) s[2][1],
                a3l = inout(reg) s[3][0],
                a3h = inout(reg) s[3][1],
                options(readonly),
            );
            let _ = (xp, tp);
        }
    }
    let sum = |k: usize| ((s[k][1] as u64) << 32 | s[k][0] as u64) as i64;
    let (mut ar, mut ai) = ([sum(0), sum(2)], [sum(1), sum(3)]);
    // the last frames, fewer than four, into the same integer sums
    q15_sums::<2>(
        &tq[2 * whole..2 * n],
        &x[2 * whole..2 * n],
        &mut ar,
        &mut ai,
    );
    for c in 0..2 {
        acc[c][0] += ar[c] as f64;
        acc[c][1] += ai[c] as f64;
    }
}

/// [`iq_q15_interleaved`] over one strided channel of `n` int16 codes.
#[inline(always)]
pub(crate) fn iq_q15_strided(
    tq: &[i16],
    data: &[i16],
    stride: usize,
    n: usize,
    acc: &mut [f64; 2],
) {
    let (mut ar, mut ai) = (0i64, 0i64);
    for j in 0..n {
        let v = data[j * stride] as i32;
        ar += (v * tq[2 * j] as i32) as i64;
        ai += (v * tq[2 * j + 1] as i32) as i64;
    }
    acc[0] += ar as f64;
    acc[1] += ai as f64;
}

/// Table-driven I/Q over one strided channel: `acc += Σ_j (tre[j·ts], tim[j·ts]) · x[j·stride]`
/// for `n` samples, `ts` being the table's own stride (its channel expansion).
///
/// Sample `j` goes to lane `j % SUB` and the lanes are added in order, exactly as
/// [`iq_interleaved`] does for one channel of `C` with `L / C = SUB` lanes each: with
/// [`strided_lanes`] the strided and the interleaved layouts of the same samples give the
/// same bits.
#[inline(always)]
pub(crate) fn iq_strided<T: Lane, S: Sample, const SUB: usize>(
    tre: &[T],
    tim: &[T],
    ts: usize,
    ch: Channel<'_, S>,
    n: usize,
    acc: &mut [f64; 2],
) {
    let mut ar = [T::ZERO; SUB];
    let mut ai = [T::ZERO; SUB];
    for j in 0..n {
        let v = T::of(ch.data[j * ch.stride]);
        ar[j % SUB] += tre[j * ts] * v;
        ai[j % SUB] += tim[j * ts] * v;
    }
    let (mut sr, mut si) = (T::ZERO, T::ZERO);
    for l in 0..SUB {
        sr += ar[l];
        si += ai[l];
    }
    acc[0] += sr.wide();
    acc[1] += si.wide();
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
                    iq_interleaved::<f64, i16, 1, 16>(&tre, &tim, &x, &mut a);
                    unsafe { iq_i16_avx512::<1>(&tre, &tim, &x, &mut b) };
                }
                2 => {
                    iq_interleaved::<f64, i16, 2, 16>(&tre, &tim, &x, &mut a);
                    unsafe { iq_i16_avx512::<2>(&tre, &tim, &x, &mut b) };
                }
                _ => {
                    iq_interleaved::<f64, i16, 4, 16>(&tre, &tim, &x, &mut a);
                    unsafe { iq_i16_avx512::<4>(&tre, &tim, &x, &mut b) };
                }
            }
            assert_eq!(a, b, "C = {c}, frames = {frames}");
        }
    }
}
