//! The sensing network of seed Fig. 1d / S1 as a 3-state ODE, its implicit step and its
//! exact AC (phasor) and DC solutions.
//!
//! ```text
//!  vg ──Rm──●(j)──Rs──(a)──[ Ca(t) ∥ Rp(t) ]──●(o)──┬── Rpp ───────────┐
//!           │                                       └── Rps ── Cf ──────┤── vhv (ideal HV source)
//!           Ct ∥ Zener clamp                                            │
//!           │                                                          gnd (through the source)
//!          gnd
//! ```
//! States `x = [vj, q, vcf]`: the junction voltage, the charge on Ca (charge form: the
//! capacitor voltage is `q / Ca(t)`, so the current `dq/dt = d(Ca·v)/dt` is exact when Ca
//! moves under kilovolts) and the voltage on Cf. Nodes `a` and `o` are algebraic: the
//! supply network seen from `o` has the Thevenin form `Vth = α·vcf`, `Rth = Rpp ∥ Rps`,
//! `α = Rpp / (Rpp + Rps)`, so the series current through the transducer is
//! `is = (vj − vhv − q/Ca − α·vcf) / (Rs + Rth)` and
//!
//! ```text
//! Ct dvj/dt  = (vg − vj)/Rm − is − iz(vj)
//!    dq/dt   = is − (q/Ca)/Rp
//! Cf dvcf/dt = α (is − vcf/Rpp)
//! ```
//! with `iz` the bidirectional Zener clamp (piecewise linear: zero below `zener_v`,
//! `(|vj| − zener_v)/zener_r` above). Small-signal, the supply is
//! `Zsup = Rpp ∥ (Rps + 1/(jωCf))` (seed eq. A1-10, exact parallel form).
use crate::board::{self, Board, Clamp};
use crate::circuit::{Circuit, Supply};
use crate::error::Result;
use num_complex::Complex64;

/// The simulator's flattened view of a set-up's network (SI units), built from the one
/// description of it ([`Network::new`] from a [`Circuit`], a [`Supply`] and a [`Clamp`], or
/// [`Network::from_board`]); it holds no constants of its own. `zener_v = inf` disables the
/// clamp; `rpp = inf` is allowed (it is the supply's `Rpp ∥ Rsrc`). The transducer's Ca and
/// Rp are per-sample inputs of the simulator, not part of the network.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Network {
    /// Measuring resistor Rm, Ω (> 0).
    pub rm: f64,
    /// Transient-suppression capacitor Ct, F (> 0).
    pub ct: f64,
    /// Zener clamp voltage, V (> 0; `inf` for no clamp).
    pub zener_v: f64,
    /// Zener on-resistance above the clamp voltage, Ω (> 0).
    pub zener_r: f64,
    /// Transducer electrode (series) resistance Rs, Ω (>= 0).
    pub rs: f64,
    /// Supply series resistance Rps, Ω (>= 0).
    pub rps: f64,
    /// Resistance from the supply output to small-signal ground, `Rpp ∥ Rsrc`, Ω (> 0, may
    /// be `inf`).
    pub rpp: f64,
    /// Supply filter capacitor Cf, F (> 0).
    pub cf: f64,
}

impl Network {
    /// The network of a board's circuit, supply and clamp.
    pub fn new(circuit: &Circuit, supply: &Supply, clamp: &Clamp) -> Network {
        Network {
            rm: circuit.rm,
            ct: circuit.ct,
            zener_v: clamp.v,
            zener_r: clamp.r,
            rs: circuit.rs,
            rps: supply.rps,
            rpp: supply.r_parallel(),
            cf: supply.cf,
        }
    }

    /// The network of a [`Board`].
    pub fn from_board(board: &Board) -> Network {
        Network::new(&board.circuit, &board.supply, &board.clamp)
    }

    /// Check the fields by the rules of the parts they come from ([`Circuit`], [`Supply`],
    /// [`Clamp`], [`board::check_series`]), naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        Circuit::new(self.rm, self.ct, self.rs, f64::INFINITY)?;
        self.supply().validate()?;
        Clamp {
            v: self.zener_v,
            r: self.zener_r,
        }
        .validate()?;
        board::check_series(self.rs, self.rps)
    }

    /// The supply part as the solvers' [`Supply`] (its `rpp` already includes any source
    /// resistance).
    pub fn supply(&self) -> Supply {
        Supply {
            rps: self.rps,
            rpp: self.rpp,
            cf: self.cf,
            r_source: f64::INFINITY,
        }
    }
}

/// Derived constants of the ODE, computed once.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Coeffs {
    pub gm: f64,
    pub ict: f64,
    /// 1 / (Rs + Rth)
    pub g: f64,
    pub alpha: f64,
    pub rth: f64,
    pub gpp: f64,
    /// α / Cf
    pub kappa: f64,
    pub zv: f64,
    pub gz: f64,
}

impl Coeffs {
    pub fn new(n: &Network) -> Self {
        let (alpha, rth, gpp) = if n.rpp.is_infinite() {
            (1.0, n.rps, 0.0)
        } else {
            (
                n.rpp / (n.rpp + n.rps),
                n.rpp * n.rps / (n.rpp + n.rps),
                1.0 / n.rpp,
            )
        };
        Coeffs {
            gm: 1.0 / n.rm,
            ict: 1.0 / n.ct,
            g: 1.0 / (n.rs + rth),
            alpha,
            rth,
            gpp,
            kappa: alpha / n.cf,
            zv: n.zener_v,
            gz: 1.0 / n.zener_r,
        }
    }

    /// Series current through the transducer.
    #[inline(always)]
    pub fn is(&self, x: &[f64; 3], c: f64, vhv: f64) -> f64 {
        self.g * (x[0] - vhv - x[1] * c - self.alpha * x[2])
    }

    /// Voltage of node o.
    #[inline(always)]
    pub fn vo(&self, x: &[f64; 3], c: f64, vhv: f64) -> f64 {
        vhv + self.alpha * x[2] + self.rth * self.is(x, c, vhv)
    }

    /// Zener region of `v`: -1, 0 or +1.
    #[inline(always)]
    pub fn region(&self, v: f64) -> f64 {
        if v > self.zv {
            1.0
        } else if v < -self.zv {
            -1.0
        } else {
            0.0
        }
    }

    /// Zener current at `v`.
    #[inline(always)]
    pub fn iz(&self, v: f64) -> f64 {
        let r = self.region(v);
        if r == 0.0 {
            0.0
        } else {
            self.gz * (v - r * self.zv)
        }
    }

    /// `A(c, gp)` of `dx/dt = A x + b` (Zener excluded). `c = 1/Ca`, `gp = 1/Rp`.
    #[inline(always)]
    pub fn matrix(&self, c: f64, gp: f64) -> [[f64; 3]; 3] {
        let g = self.g;
        let a = self.alpha;
        let k = self.kappa;
        [
            [
                -(self.gm + g) * self.ict,
                g * c * self.ict,
                g * a * self.ict,
            ],
            [g, -(g + gp) * c, -g * a],
            [k * g, -k * g * c, -k * (g * a + self.gpp)],
        ]
    }

    /// `b(vg, vhv)`.
    #[inline(always)]
    pub fn forcing(&self, vg: f64, vhv: f64) -> [f64; 3] {
        [
            (self.gm * vg + self.g * vhv) * self.ict,
            -self.g * vhv,
            -self.kappa * self.g * vhv,
        ]
    }

    /// `dx/dt` at `x` including the Zener current, taken at `x[0] + vac` (the junction
    /// voltage when `x` is the rest of the exact-tone split; `vac = 0` otherwise).
    #[inline(always)]
    pub fn deriv(&self, x: &[f64; 3], c: f64, gp: f64, vg: f64, vhv: f64, vac: f64) -> [f64; 3] {
        let is = self.is(x, c, vhv);
        [
            (self.gm * (vg - x[0]) - is - self.iz(x[0] + vac)) * self.ict,
            is - gp * c * x[1],
            self.kappa * (is - self.gpp * x[2]),
        ]
    }

    /// Solve `(I − d·A(c, gp)) x = r + d·b(vg, vhv)` (minus the Zener current) with the Zener clamp taken
    /// implicitly (piecewise linear: the region is found by re-solving until it is
    /// consistent, at most a few passes). `guess` picks the first region.
    #[inline(always)]
    #[allow(dead_code)]
    #[allow(clippy::too_many_arguments)] // an internal kernel: the state and inputs of one step
    pub fn implicit_solve(
        &self,
        d: f64,
        c: f64,
        gp: f64,
        vg: f64,
        vhv: f64,
        r: &[f64; 3],
        guess: f64,
    ) -> [f64; 3] {
        let a = self.matrix(c, gp);
        let b = self.forcing(vg, vhv);
        let mut m = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] = -d * a[i][j];
            }
            m[i][i] += 1.0;
        }
        let rhs = [r[0] + d * b[0], r[1] + d * b[1], r[2] + d * b[2]];
        if self.zv.is_infinite() {
            return solve3(&m, &rhs);
        }
        let mut reg = self.region(guess);
        let mut x = [0.0; 3];
        for _ in 0..4 {
            let mut mm = m;
            let mut rr = rhs;
            if reg != 0.0 {
                // iz = gz·(v − reg·zv): implicit in v.
                mm[0][0] += d * self.gz * self.ict;
                rr[0] += d * self.gz * reg * self.zv * self.ict;
            }
            x = solve3(&mm, &rr);
            let nreg = self.region(x[0]);
            if nreg == reg {
                break;
            }
            reg = nreg;
        }
        x
    }
}

/// `m x = r` for a 3×3 system by the adjugate (Cramer's rule). Closed form, no pivoting:
/// `m = I − d·A` here is diagonally dominant enough in every column that matters.
#[inline(always)]
pub(crate) fn solve3(m: &[[f64; 3]; 3], r: &[f64; 3]) -> [f64; 3] {
    let c00 = m[1][1] * m[2][2] - m[1][2] * m[2][1];
    let c01 = m[1][2] * m[2][0] - m[1][0] * m[2][2];
    let c02 = m[1][0] * m[2][1] - m[1][1] * m[2][0];
    let det = m[0][0] * c00 + m[0][1] * c01 + m[0][2] * c02;
    let inv = 1.0 / det;
    let c10 = m[0][2] * m[2][1] - m[0][1] * m[2][2];
    let c11 = m[0][0] * m[2][2] - m[0][2] * m[2][0];
    let c12 = m[0][1] * m[2][0] - m[0][0] * m[2][1];
    let c20 = m[0][1] * m[1][2] - m[0][2] * m[1][1];
    let c21 = m[0][2] * m[1][0] - m[0][0] * m[1][2];
    let c22 = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    [
        (c00 * r[0] + c10 * r[1] + c20 * r[2]) * inv,
        (c01 * r[0] + c11 * r[1] + c21 * r[2]) * inv,
        (c02 * r[0] + c12 * r[1] + c22 * r[2]) * inv,
    ]
}

/// Complex 3×3 solve by Gaussian elimination with partial pivoting (backward stable: the
/// phasor problem at low frequency is ill-conditioned, ≈ 1e5, where the adjugate is not).
#[allow(clippy::needless_range_loop)] // row/column indices of a small dense matrix
pub(crate) fn solve3c(m: &[[Complex64; 3]; 3], r: &[Complex64; 3]) -> [Complex64; 3] {
    let mut a = *m;
    let mut b = *r;
    for k in 0..3 {
        let mut p = k;
        for i in k + 1..3 {
            if a[i][k].norm() > a[p][k].norm() {
                p = i;
            }
        }
        a.swap(k, p);
        b.swap(k, p);
        for i in k + 1..3 {
            let l = a[i][k] / a[k][k];
            for j in k..3 {
                let t = a[k][j];
                a[i][j] -= l * t;
            }
            let t = b[k];
            b[i] -= l * t;
        }
    }
    let mut x = [Complex64::new(0.0, 0.0); 3];
    for k in (0..3).rev() {
        let mut s = b[k];
        for j in k + 1..3 {
            s -= a[k][j] * x[j];
        }
        x[k] = s / a[k][k];
    }
    x
}

impl Coeffs {
    /// Phasor of the state for a generator phasor `vg` (and HV phasor `vhv`) at `f` Hz
    /// with constant Ca, Rp (Zener off): solves `(jωI − A) X = b(vg, vhv)`. `f = 0` is the
    /// DC operating point. Returns `None` if the system is singular (e.g. `rp = rpp = inf`
    /// at DC).
    pub fn phasor(
        &self,
        f: f64,
        c: f64,
        gp: f64,
        vg: Complex64,
        vhv: Complex64,
    ) -> Option<[Complex64; 3]> {
        let a = self.matrix(c, gp);
        let jw = Complex64::new(0.0, core::f64::consts::TAU * f);
        let mut m = [[Complex64::new(0.0, 0.0); 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] = Complex64::new(-a[i][j], 0.0);
            }
            m[i][i] += jw;
        }
        // b is linear in (vg, vhv)
        let bg = self.forcing(1.0, 0.0);
        let bh = self.forcing(0.0, 1.0);
        let r = [
            bg[0] * vg + bh[0] * vhv,
            bg[1] * vg + bh[1] * vhv,
            bg[2] * vg + bh[2] * vhv,
        ];
        let x = solve3c(&m, &r);
        if x.iter().all(|v| v.re.is_finite() && v.im.is_finite()) {
            Some(x)
        } else {
            None
        }
    }
}

/// The implicit stage solve `(I − d·A(c, gp)) x = r + d·b(vg, vhv)` (Zener implicit),
/// specialised for speed: only column 1 of `M = I − d·A` depends on `c = 1/Ca` (and
/// `M11` on `gp`), so the cofactors of that column and the inverse of the 2×2 block
/// `[[M00, M02], [M20, M22]]` are constants (one set per Zener state), computed once.
/// One solve is then ≈ 25 flops and one division: `x1` by Cramer's rule along column 1,
/// then `x0`, `x2` from the constant 2×2 block.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Stepper {
    /// M01 = p·c, M21 = s·c, M11 = 1 + (dg + d·gp)·c
    p: f64,
    s: f64,
    dg: f64,
    d: f64,
    m02: f64,
    m20: f64,
    m22: f64,
    m10: f64,
    m12: f64,
    m00: [f64; 2],
    c01: [f64; 2],
    c11: [f64; 2],
    c21: [f64; 2],
    ic11: [f64; 2],
    // d·b(vg, vhv) = [fg·vg + fh0·vhv, fh1·vhv, fh2·vhv]
    fg: f64,
    fh0: f64,
    fh1: f64,
    fh2: f64,
    /// d·gz·zv/Ct (Zener constant term, times the region sign)
    zc: f64,
    /// d·gz/Ct
    dgz: f64,
    zv: f64,
    zener: bool,
}

impl Stepper {
    pub fn new(co: &Coeffs, d: f64) -> Self {
        let g = co.g;
        let m00_off = 1.0 + d * (co.gm + g) * co.ict;
        let m00_on = m00_off + d * co.gz * co.ict;
        let m02 = -d * g * co.alpha * co.ict;
        let m10 = -d * g;
        let m12 = d * g * co.alpha;
        let m20 = -d * co.kappa * g;
        let m22 = 1.0 + d * co.kappa * (g * co.alpha + co.gpp);
        let mut st = Stepper {
            p: -d * g * co.ict,
            s: d * co.kappa * g,
            dg: d * g,
            d,
            m02,
            m20,
            m22,
            m10,
            m12,
            m00: [m00_off, m00_on],
            c01: [0.0; 2],
            c11: [0.0; 2],
            c21: [0.0; 2],
            ic11: [0.0; 2],
            fg: d * co.gm * co.ict,
            fh0: d * g * co.ict,
            fh1: -d * g,
            fh2: -d * co.kappa * g,
            zc: if co.zv.is_finite() {
                d * co.gz * co.zv * co.ict
            } else {
                0.0
            },
            dgz: d * co.gz * co.ict,
            zv: co.zv,
            zener: co.zv.is_finite(),
        };
        for (i, &m00) in [m00_off, m00_on].iter().enumerate() {
            st.c01[i] = -(m10 * m22 - m12 * m20);
            st.c11[i] = m00 * m22 - m02 * m20;
            st.c21[i] = -(m00 * m12 - m02 * m10);
            st.ic11[i] = 1.0 / st.c11[i];
        }
        st
    }

    /// Stage solve with the clamp in region `reg` (of `x[0] + vac`).
    #[inline(always)]
    fn solve_region(&self, c: f64, gp: f64, b: &[f64; 3], reg: f64, vac: f64) -> [f64; 3] {
        let z = (reg != 0.0) as usize;
        let m00 = self.m00[z];
        // iz = gz·(x0 + vac − reg·zv) taken implicitly in x0
        let b0 = if z == 1 {
            b[0] + (self.zc * reg - self.dgz * vac)
        } else {
            b[0]
        };
        let m01 = self.p * c;
        let m21 = self.s * c;
        let m11 = 1.0 + (self.dg + self.d * gp) * c;
        // det depends on c, gp only: its reciprocal is off the critical path through x.
        let inv_det = 1.0 / (m01 * self.c01[z] + m11 * self.c11[z] + m21 * self.c21[z]);
        let x1 = (self.c01[z] * b0 + self.c11[z] * b[1] + self.c21[z] * b[2]) * inv_det;
        let e0 = b0 - m01 * x1;
        let e2 = b[2] - m21 * x1;
        [
            (self.m22 * e0 - self.m02 * e2) * self.ic11[z],
            x1,
            (m00 * e2 - self.m20 * e0) * self.ic11[z],
        ]
    }

    /// `(I − d·A(c, gp))⁻¹` with the clamp off, by the adjugate (the column-1 cofactors are
    /// the stored constants). It depends on the inputs only, so computing it is off the
    /// dependency chain through the state: the stage itself is then one 3×3 mat-vec.
    #[inline(always)]
    pub fn inverse(&self, c: f64, gp: f64) -> [[f64; 3]; 3] {
        let m00 = self.m00[0];
        let (m02, m20, m22) = (self.m02, self.m20, self.m22);
        let (m10, m12) = (self.m10, self.m12);
        let m01 = self.p * c;
        let m21 = self.s * c;
        let m11 = 1.0 + (self.dg + self.d * gp) * c;
        let inv = 1.0 / (m01 * self.c01[0] + m11 * self.c11[0] + m21 * self.c21[0]);
        [
            [
                (m11 * m22 - m12 * m21) * inv,
                (m02 * m21 - m01 * m22) * inv,
                (m01 * m12 - m02 * m11) * inv,
            ],
            [self.c01[0] * inv, self.c11[0] * inv, self.c21[0] * inv],
            [
                (m10 * m21 - m11 * m20) * inv,
                (m01 * m20 - m00 * m21) * inv,
                (m00 * m11 - m01 * m10) * inv,
            ],
        ]
    }

    /// The part of the stage matrix's column 1 that depends on `c`, `gp`: `M(c, gp) =
    /// M(0, 0) + μ·e1ᵀ`.
    #[inline(always)]
    pub fn column1(&self, c: f64, gp: f64) -> [f64; 3] {
        [self.p * c, (self.dg + self.d * gp) * c, self.s * c]
    }

    /// `M(c, gp)·x`, the stage matrix (clamp off) applied to `x`.
    #[inline(always)]
    pub fn apply(&self, c: f64, gp: f64, x: &[f64; 3]) -> [f64; 3] {
        let m01 = self.p * c;
        let m21 = self.s * c;
        let m11 = 1.0 + (self.dg + self.d * gp) * c;
        [
            self.m00[0] * x[0] + m01 * x[1] + self.m02 * x[2],
            self.m10 * x[0] + m11 * x[1] + self.m12 * x[2],
            self.m20 * x[0] + m21 * x[1] + self.m22 * x[2],
        ]
    }

    /// `d·b(vg, vhv)`, the forcing term of a stage.
    #[inline(always)]
    pub fn forcing(&self, vg: f64, vhv: f64) -> [f64; 3] {
        [
            self.fg * vg + self.fh0 * vhv,
            self.fh1 * vhv,
            self.fh2 * vhv,
        ]
    }

    /// The clamp voltage (`inf` without a clamp), V.
    #[inline(always)]
    pub fn zener_v(&self) -> f64 {
        self.zv
    }

    /// Whether the clamp is enabled and `v` is beyond it.
    #[inline(always)]
    pub fn clamped(&self, v: f64) -> bool {
        libm::fabs(v) > self.zv
    }

    /// Whether the Zener is enabled and the three junction voltages are not all in one
    /// region of the clamp law.
    #[inline(always)]
    pub fn zener_crossed(&self, a: f64, b: f64, c: f64) -> bool {
        if !self.zener {
            return false;
        }
        let zv = self.zv;
        if libm::fabs(a) <= zv && libm::fabs(b) <= zv && libm::fabs(c) <= zv {
            return false;
        }
        let r = |v: f64| (v > zv) as i8 - (v < -zv) as i8;
        let ra = r(a);
        ra != r(b) || ra != r(c)
    }

    /// Solve the stage; `guess` (a junction voltage) picks the first Zener region.
    #[inline(always)]
    pub fn solve(&self, c: f64, gp: f64, vg: f64, vhv: f64, r: &[f64; 3], guess: f64) -> [f64; 3] {
        let b = [
            r[0] + self.fg * vg + self.fh0 * vhv,
            r[1] + self.fh1 * vhv,
            r[2] + self.fh2 * vhv,
        ];
        self.solve_b(c, gp, &b, guess, 0.0)
    }

    /// Solve the stage for the whole right-hand side `b`, the clamp acting on
    /// `x[0] + vac` (`vac`: the tone part of the junction voltage at the stage point, 0
    /// without the exact-tone split); `guess` (a junction voltage, tone part included)
    /// picks the first Zener region.
    #[inline(always)]
    pub fn solve_b(&self, c: f64, gp: f64, b: &[f64; 3], guess: f64, vac: f64) -> [f64; 3] {
        if !self.zener {
            return self.solve_region(c, gp, b, 0.0, vac);
        }
        // fast path: clamp off at the guess and at the solution (one comparison each)
        if libm::fabs(guess) <= self.zv {
            let x = self.solve_region(c, gp, b, 0.0, vac);
            if libm::fabs(x[0] + vac) <= self.zv {
                return x;
            }
        }
        let region = |v: f64| {
            if v > self.zv {
                1.0
            } else if v < -self.zv {
                -1.0
            } else {
                0.0
            }
        };
        let mut reg = region(guess);
        let mut x = self.solve_region(c, gp, b, reg, vac);
        for _ in 0..3 {
            let nreg = region(x[0] + vac);
            if nreg == reg {
                break;
            }
            reg = nreg;
            x = self.solve_region(c, gp, b, reg, vac);
        }
        x
    }
}

/// `m · v` for a 3×3 matrix.
#[inline(always)]
pub(crate) fn matvec(m: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}
