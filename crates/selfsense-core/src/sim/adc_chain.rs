//! The measurement chain in the time domain: the [`Chain`]'s 2nd-order low-pass
//! discretised exactly, then offset, ADC noise and the chain's own ADC quantisation.
//!
//! The low-pass `H(s) = ωc² / (s² + (ωc/q)s + ωc²)` in state form (`y`, `y'`) is
//! discretised once per substep length `h` for an input that is *quadratic* inside each
//! substep through the three points the integrator produces (`t0`, `t0 + γh`, `t0 + h`):
//! `x⁺ = Φx + Γ0·u0 + Γγ·uγ + Γ1·u1`, with Φ and the Γ from one matrix exponential of the
//! augmented 5×5 generator (scaling and squaring of a Taylor series). This is exact for
//! piecewise-quadratic input; for a sampled sine its error is O((ωh)³), well below the
//! network integrator's O((ωh)²).
use crate::chain::Chain;

/// `exp(a)` of a small dense matrix (scaling and squaring, 18-term Taylor series).
pub(crate) fn expm<const N: usize>(a: &[[f64; N]; N]) -> [[f64; N]; N] {
    let mut norm: f64 = 0.0;
    for row in a {
        norm = norm.max(row.iter().map(|v| libm::fabs(*v)).sum());
    }
    let mut sq = 0;
    let mut scale = 1.0;
    while norm * scale > 0.25 && sq < 60 {
        scale *= 0.5;
        sq += 1;
    }
    let mut x = [[0.0; N]; N];
    for i in 0..N {
        for j in 0..N {
            x[i][j] = a[i][j] * scale;
        }
    }
    let mut res = [[0.0; N]; N];
    let mut term = [[0.0; N]; N];
    for i in 0..N {
        res[i][i] = 1.0;
        term[i][i] = 1.0;
    }
    for k in 1..=18 {
        term = matmul(&term, &x);
        for row in term.iter_mut() {
            for v in row.iter_mut() {
                *v /= k as f64;
            }
        }
        for i in 0..N {
            for j in 0..N {
                res[i][j] += term[i][j];
            }
        }
    }
    for _ in 0..sq {
        res = matmul(&res, &res);
    }
    res
}

fn matmul<const N: usize>(a: &[[f64; N]; N], b: &[[f64; N]; N]) -> [[f64; N]; N] {
    let mut c = [[0.0; N]; N];
    for i in 0..N {
        for k in 0..N {
            let aik = a[i][k];
            for j in 0..N {
                c[i][j] += aik * b[k][j];
            }
        }
    }
    c
}

/// The chain's analogue part stepped in the time domain.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ChainState {
    /// volts at the chain input → volts before the offset
    k: f64,
    pub offset: f64,
    bypass: bool,
    phi: [[f64; 2]; 2],
    g0: [f64; 2],
    gg: [f64; 2],
    g1: [f64; 2],
    /// low-pass state (y, y'), in filter-input volts
    pub x: [f64; 2],
    pub chain: Chain,
    /// codes per volt
    cpv: f64,
    max_code: f64,
    /// the ADC's offset code (the code of v_min)
    off: u32,
}

impl ChainState {
    /// `h`: substep, s; `gamma`: position of the middle point in the substep (0 < γ < 1).
    pub fn new(chain: &Chain, h: f64, gamma: f64) -> Self {
        let mut s = ChainState {
            k: chain.gain * chain.attenuation,
            offset: chain.offset,
            bypass: chain.cutoff.is_infinite(),
            phi: [[1.0, 0.0], [0.0, 1.0]],
            g0: [0.0; 2],
            gg: [0.0; 2],
            g1: [0.0; 2],
            x: [0.0; 2],
            chain: *chain,
            cpv: chain.adc.codes_per_volt(),
            max_code: chain.adc.max_code(),
            // validated by SimConfig: 0 <= offset_code <= u32::MAX − max_code
            off: chain.adc.offset_code as u32,
        };
        if s.bypass {
            return s;
        }
        let wc = core::f64::consts::TAU * chain.cutoff;
        // Augmented generator [[A, B, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 0, 0]] · h
        let mut m = [[0.0; 5]; 5];
        m[0][1] = h;
        m[1][0] = -wc * wc * h;
        m[1][1] = -wc / chain.q * h;
        m[1][2] = wc * wc * h;
        m[2][3] = 1.0;
        m[3][4] = 1.0;
        // With the last two rows scaled by 1 (not h), the blocks are
        //   G0 = ∫0^h e^{As}B ds, G1 = ∫0^h e^{As}B (h−s)/h ds, G2 = ∫0^h e^{As}B ((h−s)/h)²/2 ds.
        let e = expm(&m);
        s.phi = [[e[0][0], e[0][1]], [e[1][0], e[1][1]]];
        let g0 = [e[0][2], e[1][2]];
        let g1 = [e[0][3], e[1][3]];
        let g2 = [e[0][4], e[1][4]];
        // u(τ) = p0 + p1 (τ/h) + p2 (τ/h)²  →  x⁺ = Φx + G0 p0 + G1 p1 + 2 G2 p2,
        // with p0 = u0, p1 + p2 = u1 − u0, γ p1 + γ² p2 = uγ − u0.
        //   p2 = (γ(u1 − u0) − (uγ − u0)) / (γ(1 − γ)),  p1 = (u1 − u0) − p2.
        let den = gamma * (1.0 - gamma);
        for i in 0..2 {
            // coefficients of p2 in (u0, uγ, u1)
            let p2 = [(1.0 - gamma) / den, -1.0 / den, gamma / den];
            let p1 = [-1.0 - p2[0], -p2[1], 1.0 - p2[2]];
            s.g0[i] = g0[i] + g1[i] * p1[0] + 2.0 * g2[i] * p2[0];
            s.gg[i] = g1[i] * p1[1] + 2.0 * g2[i] * p2[1];
            s.g1[i] = g1[i] * p1[2] + 2.0 * g2[i] * p2[2];
        }
        s
    }

    /// Advance one substep with the chain-input volts at the three points; returns nothing:
    /// read [`ChainState::output`] at a sample instant.
    #[inline(always)]
    pub fn step(&mut self, u0: f64, ug: f64, u1: f64) {
        if self.bypass {
            self.x[0] = u1;
            return;
        }
        let x = self.x;
        self.x = [
            self.phi[0][0] * x[0]
                + self.phi[0][1] * x[1]
                + self.g0[0] * u0
                + self.gg[0] * ug
                + self.g1[0] * u1,
            self.phi[1][0] * x[0]
                + self.phi[1][1] * x[1]
                + self.g0[1] * u0
                + self.gg[1] * ug
                + self.g1[1] * u1,
        ];
    }

    /// Volts at the ADC pin (before ADC noise).
    #[inline(always)]
    pub fn output(&self) -> f64 {
        self.k * self.x[0] + self.offset
    }

    /// The ADC code of `v` volts: the same arithmetic as [`crate::chain::Adc::quantize`]
    /// (round to nearest, clip), with the codes per volt and the largest code computed once; the floor
    /// of a value already clipped to `[0, 2^bits − 1]` is its truncation. (`max`/`min`
    /// instead of `clamp`: the same codes, NaN included (0), without `clamp`'s check of
    /// its bounds.)
    #[inline(always)]
    pub fn quantize(&self, v: f64) -> u32 {
        let x = ((v - self.chain.adc.v_min) * self.cpv + 0.5)
            .max(0.0)
            .min(self.max_code);
        // SAFETY: `x` is finite and within [0, 2^bits − 1] (bits ≤ 32): `max` returns
        // 0 for NaN, `min` bounds it above, so the conversion cannot overflow.
        // (`off + 2^bits − 1 <= u32::MAX` is checked by `SimConfig::validate`.)
        unsafe { x.to_int_unchecked::<u32>() }.wrapping_add(self.off)
    }
}
