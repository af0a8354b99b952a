//! The window's tail: a least-squares fit of a mean, a slope and tone 0 per channel.

use super::*;
use crate::demod::{Frames, Sample};
use num_complex::Complex64;

impl HealthMonitor {
    /// Add frames `[k0, k1)` of `x` (absolute index `start + k`) to the tail's normal
    /// equations (a mean, a slope and tone 0 per channel: the HV drive's displacement
    /// current moves the mean of Vm within a tail).
    pub(super) fn tail_sums<S: Sample>(
        &mut self,
        x: &Frames<'_, S>,
        start: u64,
        k0: usize,
        k1: usize,
    ) {
        let s = &mut self.state;
        let nu = self.sensing.tones[0];
        let (c, si) = crate::phase::unit_phasor(nu, start + k0 as u64);
        let (c1, s1) = crate::phase::unit_phasor(nu, 1);
        let step = Complex64::new(c1, s1);
        let mut e = Complex64::new(c, si); // e^{jωs}
        let chans = [x.channel(0), x.channel(1)];
        let rails = self
            .sensing
            .rails
            .map(|r| r.unwrap_or((f64::NEG_INFINITY, f64::INFINITY)));
        let (mut g, mut rhs, mut sq, mut clip) = (s.tail_gram, s.tail_rhs, s.tail_sq, 0u64);
        let t0 = (start + k0 as u64 - s.tail_from) as f64;
        for (j, k) in (k0..k1).enumerate() {
            let t = t0 + j as f64;
            let r = [1.0, t, e.re, e.im];
            let mut m = 0;
            for p in 0..4 {
                for q in p..4 {
                    g[m] += r[p] * r[q];
                    m += 1;
                }
            }
            for (c, ch) in chans.iter().enumerate() {
                let v = ch.data.get(k * ch.stride).map_or(0.0, |v| v.to_f64());
                for p in 0..4 {
                    rhs[c][p] += v * r[p];
                }
                sq[c] += v * v;
                clip += ((v <= rails[c].0) | (v >= rails[c].1)) as u64;
            }
            e *= step;
        }
        (s.tail_gram, s.tail_rhs, s.tail_sq) = (g, rhs, sq);
        s.tail_clipped += clip;
        s.tail_n += (k1 - k0) as u64;
    }

    /// The tail's tone-0 (Vnet, Vm) phasors at the chain input, V: least-squares fits of
    /// a mean, a slope and the tone over the window's last `tail_periods` periods, if the
    /// tail is complete, holds no rail sample, each channel's rms residual about its fit is
    /// at most `tail_residual` × its tone amplitude, and the window has no stuck channel
    /// and no lost sample.
    #[allow(clippy::needless_range_loop)] // row/column indices of a small dense matrix
    pub(super) fn tail_phasors(&self, raw: u16) -> Option<(Complex64, Complex64)> {
        let (s, hw, cfg) = (&self.state, &self.sensing, &self.cfg);
        let l = hw.tail_len(cfg);
        if !(l > 0
            && s.tail_n == l
            && s.tail_clipped == 0
            && raw & (faults::STUCK | faults::LOST_SAMPLES) == 0)
        {
            return None;
        }
        let mut a = [[0.0; 4]; 4];
        let mut m = 0;
        for p in 0..4 {
            for q in p..4 {
                (a[p][q], a[q][p]) = (s.tail_gram[m], s.tail_gram[m]);
                m += 1;
            }
        }
        let mut z = [Complex64::new(0.0, 0.0); 2];
        for c in 0..2 {
            let beta = solve4(a, s.tail_rhs[c])?;
            // Re(z·e^{jωs}) = Re z·cos − Im z·sin
            let zc = Complex64::new(beta[2], -beta[3]);
            let fit: f64 = beta.iter().zip(&s.tail_rhs[c]).map(|(b, r)| b * r).sum();
            let rms = libm::sqrt((s.tail_sq[c] - fit).max(0.0) / l as f64);
            let bound = cfg.tail_residual * zc.norm();
            if rms.is_nan() || bound.is_nan() || rms > bound {
                return None;
            }
            z[c] = zc * hw.deembed[c];
        }
        Some((z[0], z[1]))
    }
}

/// Solve the 4×4 system `a·x = b` by Gaussian elimination with partial pivoting
/// (`None` if singular or not finite).
#[allow(clippy::needless_range_loop)] // row/column indices of a small dense matrix
pub(super) fn solve4(mut a: [[f64; 4]; 4], mut b: [f64; 4]) -> Option<[f64; 4]> {
    for k in 0..4 {
        let p = (k..4).max_by(|&i, &j| libm::fabs(a[i][k]).total_cmp(&libm::fabs(a[j][k])))?;
        let pivot = libm::fabs(a[p][k]);
        if pivot.is_nan() || pivot <= 0.0 {
            return None;
        }
        a.swap(k, p);
        b.swap(k, p);
        for i in k + 1..4 {
            let f = a[i][k] / a[k][k];
            for j in k..4 {
                a[i][j] -= f * a[k][j];
            }
            b[i] -= f * b[k];
        }
    }
    let mut x = [0.0; 4];
    for k in (0..4).rev() {
        let r: f64 = (k + 1..4).map(|j| a[k][j] * x[j]).sum();
        x[k] = (b[k] - r) / a[k][k];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}
