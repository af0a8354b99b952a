//! Exact integration of the sensing tones: the state is split as `x = x_rest + x_ac`.
//!
//! For a tone `V·e^{jωt}` of the generator, the network's response with constant
//! `c = 1/Ca` and `gp = 1/Rp` is the phasor `X(c, gp)·V`, `X = (jωI − A(c, gp))⁻¹·b_g`
//! (per volt of generator phasor). The simulator carries
//! `x_ac(t) = Re(Σ_tones X̃(t)·V·e^{jωt})`, with `X̃` the phasor at the sample instants
//! (evaluated exactly) and linear in between, and integrates only the rest,
//!
//! ```text
//! x_rest' = A(t)·x_rest + b(offset, vhv) − iz(vj_rest + vj_ac)·e0/Ct + e(t),
//! e(t)    = −Re(Σ dX̃/dt · V·e^{jωt})        (the tones' modulation by Ca(t), Rp(t))
//! ```
//! which is exact (substitute `x = x_rest + x_ac` in the network's ODE: the terms
//! `(A − jω)·X·V + b_g·V` cancel by the definition of X). The integrator's O((ωh)²) error
//! then applies to the slow HV-driven part and to `e`, which is ≈ (dCa/dt / Ca)/ω smaller
//! than the tone's response, instead of to the tone itself, so one substep per sample is
//! as accurate for the sensing tone as many were before.
//!
//! `X(c, gp)` is evaluated per sample by Sherman–Morrison: only column 1 of `A` depends on
//! `c` (and `gp`), `A(c, gp) = A0 + c·w(gp)·e1ᵀ`, `w(gp) = w0 − gp·e1`, so with the
//! constants `z = M0⁻¹·b_g`, `y0 = M0⁻¹·w0`, `u = M0⁻¹·e1` (`M0 = jωI − A0`):
//! `X = z + β·y`, `y = y0 − gp·u`, `β = c·z1 / (1 − c·y1)`: about 40 flops and one
//! division per tone and sample.
use super::network::{solve3c, Coeffs};
use num_complex::Complex64;

/// Per-tone constants of the Sherman–Morrison form of `X(c, gp)`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ToneResponse {
    z: [Complex64; 3],
    y0: [Complex64; 3],
    u: [Complex64; 3],
}

impl ToneResponse {
    /// Placeholder for unused tone slots.
    pub const ZERO: ToneResponse = ToneResponse {
        z: [Complex64::new(0.0, 0.0); 3],
        y0: [Complex64::new(0.0, 0.0); 3],
        u: [Complex64::new(0.0, 0.0); 3],
    };

    /// Constants for a tone at `f` Hz (`f > 0`).
    pub fn new(co: &Coeffs, f: f64) -> Self {
        let zero = Complex64::new(0.0, 0.0);
        // A0: A with column 1 (the one holding c) removed; c = 0, gp = 0 gives exactly that.
        let a0 = co.matrix(0.0, 0.0);
        let jw = Complex64::new(0.0, core::f64::consts::TAU * f);
        let mut m0 = [[zero; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                m0[i][j] = Complex64::new(-a0[i][j], 0.0);
            }
            m0[i][i] += jw;
        }
        let re = |v: [f64; 3]| [v[0].into(), v[1].into(), v[2].into()];
        let bg = co.forcing(1.0, 0.0);
        // A(c, gp)[.][1] = c·[g/Ct, −(g + gp), −κg]: w0 at gp = 0, and −e1 per unit gp
        let a1 = co.matrix(1.0, 0.0);
        let w0 = [a1[0][1], a1[1][1], a1[2][1]];
        ToneResponse {
            z: solve3c(&m0, &re(bg)),
            y0: solve3c(&m0, &re(w0)),
            u: solve3c(&m0, &re([0.0, 1.0, 0.0])),
        }
    }

    /// `X(c, gp)`: the state phasor per volt of generator phasor (`c = 1/Ca`, `gp = 1/Rp`).
    #[inline(always)]
    pub fn at(&self, c: f64, gp: f64) -> [Complex64; 3] {
        let y = [
            self.y0[0] - self.u[0] * gp,
            self.y0[1] - self.u[1] * gp,
            self.y0[2] - self.u[2] * gp,
        ];
        // β = c·z1 / (1 − c·y1) = c·z1·conj(den) / |den|²
        let (dr, di) = (1.0 - c * y[1].re, -c * y[1].im);
        let k = c / (dr * dr + di * di);
        let beta = Complex64::new(
            (self.z[1].re * dr + self.z[1].im * di) * k,
            (self.z[1].im * dr - self.z[1].re * di) * k,
        );
        [
            self.z[0] + beta * y[0],
            self.z[1] + beta * y[1],
            self.z[2] + beta * y[2],
        ]
    }
}

/// `Re(x·e)` for each of the three state components.
#[inline(always)]
pub(crate) fn re3(x: &[Complex64; 3], e: Complex64) -> [f64; 3] {
    [
        x[0].re * e.re - x[0].im * e.im,
        x[1].re * e.re - x[1].im * e.im,
        x[2].re * e.re - x[2].im * e.im,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Network;

    #[test]
    fn sherman_morrison_is_the_direct_solve() {
        let co = Coeffs::new(&Network::from_board(&crate::board::Board::SEED));
        let mut worst: f64 = 0.0;
        for &f in &[100.0, 1e3, 10e3, 37e3, 100e3] {
            let t = ToneResponse::new(&co, f);
            for &ca in &[10e-12, 200e-12, 2e-9, 50e-9] {
                for &rp in &[1e3, 1e6, 1e10, f64::INFINITY] {
                    let (c, gp) = (1.0 / ca, 1.0 / rp);
                    let x = t.at(c, gp);
                    let v = Complex64::new(1.0, 0.0);
                    let y = co.phasor(f, c, gp, v, Complex64::new(0.0, 0.0)).unwrap();
                    for k in 0..3 {
                        let e = (x[k] - y[k]).norm() / y[k].norm().max(1e-300);
                        worst = worst.max(e);
                    }
                }
            }
        }
        assert!(worst < 1e-9, "worst relative difference {worst:e}");
    }
}
