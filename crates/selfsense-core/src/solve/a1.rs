//! The paper's Appendix-A1 chain (`docs/a1-derivation.md` §3-6).
//!
//! * `Method::A1Printed` (`Solver::a1_chain` with `printed = true`): eqs. A1-1 … A1-19
//!   exactly as printed (A1-3 with cos θ, A1-7 with θ).
//! * `Method::A1` (`printed = false`): A1-3 with sin θ and A1-7 with ζ. Both keep A1-10/14
//!   (supply magnitudes combined in parallel) and A1-18.
//! * `Method::A1Exact` (`Solver::a1_exact`; [`Solver::a1_exact_polar`] for polar input):
//!   the same chain, step for step, corrected and exact: each triangle is solved by
//!   projection (law of sines and of cosines in one stable form), every angle is carried as
//!   a (cos, sin) pair (angle sums by the addition theorems), the supply impedance is exact,
//!   and A1-18 is replaced by `Xca = (Va/Ia)·sin β`. Real arithmetic only, and no
//!   trigonometric call: what a microcontroller without a floating-point library affords.
#![allow(clippy::neg_cmp_op_on_partial_ord)] // NaN must fail these checks: `!(x > 0.0)` is meant
use super::{in_range, screen, unit_pair, unit_scale, Solution, Solver, Status};
use core::f64::consts::FRAC_PI_2;
use libm::{asin, atan2, cos, fabs, sin, sqrt, tan};
use num_complex::Complex64;

/// Arguments beyond ±1 by at most this much are rounding, not a domain error: a lossless
/// network puts A1-3's argument exactly at 1, and rounding must not decide its fate.
pub const ASIN_ROUNDING: f64 = 1e-12;

#[inline(always)]
fn checked_asin(s: f64) -> Result<f64, Status> {
    if fabs(s) <= 1.0 {
        Ok(asin(s))
    } else if fabs(s) <= 1.0 + ASIN_ROUNDING {
        Ok(if s > 0.0 { FRAC_PI_2 } else { -FRAC_PI_2 })
    } else {
        Err(Status::AsinDomain)
    }
}

impl Solver {
    /// The A1 chain as printed (`printed`) or with A1-3 and A1-7 corrected.
    ///
    /// The chain works on magnitudes and one angle, so it loses the sign information
    /// that tells a capacitive transducer from an impossible one: fed a dead Vm channel
    /// (a few codes of noise) or a Vm tending to zero it returns a plausible Ca. The
    /// measurement therefore first passes the gate every method shares, the exact
    /// inversion's test that some capacitive transducer produces it ([`Solver::phasor_rs`],
    /// whose status is returned when it fails): every method refuses such a measurement
    /// with the same status.
    pub(crate) fn a1_chain(&self, vnet: Complex64, vm: Complex64, printed: bool) -> Solution {
        let gate = self.phasor_rs(vnet, vm).status;
        if gate != Status::Ok {
            return Solution::failed(gate);
        }
        match self.a1_chain_inner(vnet, vm, printed) {
            Ok(ca) => Solution {
                ca,
                rs: self.rs,
                rp: f64::INFINITY,
                tan_delta: 0.0,
                status: Status::Ok,
            },
            Err(s) => Solution::failed(s),
        }
    }

    fn a1_chain_inner(&self, vnet: Complex64, vm: Complex64, printed: bool) -> Result<f64, Status> {
        match screen(vnet, vm) {
            Status::Ok => {}
            s => return Err(s),
        }
        let (vnet, vm) = unit_pair(vnet, vm);
        let (vn, vmm) = (vnet.norm(), vm.norm());
        // θ from Vm scaled near 1 (exact): a tiny Vm (Rm = 1e-300 Ω) must not leave the
        // product subnormal, with its digits gone
        let p = vm * unit_scale(vm) * vnet.conj();
        let theta = atan2(p.im, p.re); // phase by which Vm leads Vnet
        let vj2 = vn * vn + vmm * vmm - 2.0 * vn * vmm * cos(theta); // A1-1
        if !(vj2 > 0.0) {
            return Err(Status::SqrtDomain);
        }
        let vj = sqrt(vj2);
        let psi = checked_asin((vn / vj) * if printed { cos(theta) } else { sin(theta) })?; // A1-3
        let zeta = FRAC_PI_2 - psi; // A1-4
        let im = vmm * self.inv_rm; // A1-5
        let it = vj * self.wct; // A1-6
        let ia2 = im * im + it * it - 2.0 * im * it * cos(if printed { theta } else { zeta }); // A1-7
        if !(ia2 > 0.0) {
            return Err(Status::ZeroCurrent);
        }
        let ia = sqrt(ia2);
        let chi = checked_asin((it / ia) * sin(zeta))?; // A1-8
        let alpha = FRAC_PI_2 - zeta - chi; // A1-9
        let vo = ia * self.a1_mag; // A1-10 (A1-11 … A1-14 give a1_rho, a constant)
        if self.a1_rho.is_nan() {
            return Err(Status::AsinDomain);
        }
        let eta = self.a1_rho - alpha; // A1-15
        let va2 = vj * vj + vo * vo - 2.0 * vj * vo * cos(eta); // A1-16
        if !(va2 > 0.0) {
            return Err(Status::SqrtDomain);
        }
        let va = sqrt(va2);
        let beta = alpha - checked_asin((vo / va) * sin(eta))?; // A1-17
                                                                // A1-18; sin β (1/tan²β + 1) is written as printed, with its β → 0 limit.
        let k = if beta == 0.0 {
            f64::INFINITY
        } else {
            let t = tan(beta);
            (va / ia) * sin(beta) * (1.0 / (t * t) + 1.0)
        };
        let rad = k * k - 4.0 * self.rs * self.rs;
        if !(rad >= 0.0) {
            return Err(Status::SqrtDomain);
        }
        let zca = k / 2.0 + sqrt(rad) / 2.0;
        let ca = 1.0 / (self.omega * zca); // A1-19: 1/(2π f Zca)
        if ca > 0.0 && ca.is_finite() {
            Ok(ca)
        } else {
            Err(Status::NotCapacitive)
        }
    }

    /// The exact A1 chain in real arithmetic: Ca and Rs (the plain kernel, rerun by the
    /// scaled one where its squares left their range; see [`Solver::a1_exact_k`]).
    #[inline(always)]
    pub(crate) fn a1_exact(&self, vnet: Complex64, vm: Complex64) -> Solution {
        match self.a1_exact_k::<false>(vnet, vm) {
            (s, true) => s,
            _ => self.a1_exact_k::<true>(vnet, vm).0,
        }
    }

    /// The exact A1 chain by the plain kernel or (`SCALED`) with the measurement scaled
    /// near 1 and `|Vm|` and its direction taken from Vm scaled near 1 (all exact powers of
    /// two), and whether the plain kernel's squares (`|Vm|²`, `Vj²`, `Ia²`) and `Va sin β`
    /// stayed in range (always `true` for the scaled one).
    #[inline(always)]
    pub(crate) fn a1_exact_k<const SCALED: bool>(
        &self,
        vnet: Complex64,
        vm: Complex64,
    ) -> (Solution, bool) {
        // Branch-free like the phasor kernel: a failed screen's values are discarded.
        let st = screen(vnet, vm);
        let (vnet, vm) = if SCALED {
            unit_pair(vnet, vm)
        } else {
            (vnet, vm)
        };
        // The chain's inputs |Vnet|, |Vm|, θ enter only as Vnet·sin θ and Vnet·cos θ (the
        // projections of Vnet on Vm's normal and on Vm): Im, Re of Vm·conj(Vnet) / |Vm|.
        // Scaled: |Vm|² of a tiny Vm (Rm = 1e-300 Ω) underflowed to 0 in the plain kernel.
        let k = if SCALED { unit_scale(vm) } else { 1.0 };
        let u = vm * k;
        let u2 = u.norm_sqr();
        let umm = sqrt(u2);
        let inv = 1.0 / umm;
        let (vn_s, vn_c) = (
            (u.im * vnet.re - u.re * vnet.im) * inv,
            (u.re * vnet.re + u.im * vnet.im) * inv,
        );
        let (sol, ok) =
            self.a1_exact_checked::<SCALED>(vn_s, vn_c, if SCALED { umm / k } else { umm });
        let ok = SCALED || (ok & in_range(u2));
        if st == Status::Ok {
            (sol, ok)
        } else {
            (Solution::failed(st), true)
        }
    }

    /// The exact A1 chain from magnitudes `vn = |Vnet|`, `vm = |Vm|` (V) and
    /// `(cos θ, sin θ)` of the phase θ by which Vm leads Vnet (what a microcontroller's DFT
    /// gives). The input is assumed screened (finite, `0 < vm < vn`).
    #[inline]
    pub fn a1_exact_polar(&self, vn: f64, vm: f64, c_th: f64, s_th: f64) -> Solution {
        self.a1_exact_chain(vn * s_th, vn * c_th, vm)
    }

    #[inline(always)]
    fn a1_exact_chain(&self, vn_s: f64, vn_c: f64, vm: f64) -> Solution {
        self.a1_exact_checked::<false>(vn_s, vn_c, vm).0
    }

    /// [`Solver::a1_exact_chain`] and whether its squares `Vj²`, `Ia²` and `ω Va sin β`
    /// stayed in range; `SCALED` divides by ω last (`ω Va sin β` may be subnormal where
    /// Ca is not).
    #[inline(always)]
    fn a1_exact_checked<const SCALED: bool>(
        &self,
        vn_s: f64,
        vn_c: f64,
        vm: f64,
    ) -> (Solution, bool) {
        // A1-1, A1-3, A1-4: the triangle Vnet = Vm + Vj projected on Vm and its normal:
        // Vj sin Ψ = Vnet sin θ, Vj cos Ψ = Vnet cos θ − Vm (law of sines and of cosines).
        let (x, y) = (vn_s, vn_c - vm);
        let vj2 = x * x + y * y;
        let vj = sqrt(vj2);
        let inv_vj = 1.0 / vj;
        let (c_ze, s_ze) = (x * inv_vj, y * inv_vj); // ζ = π/2 − Ψ
        let im = vm * self.inv_rm; // A1-5
        let it = vj * self.wct; // A1-6
                                // A1-7, A1-8: the triangle Im = It + Ia.
        let (pp, qq) = (im - it * c_ze, it * s_ze);
        let ia2 = pp * pp + qq * qq;
        let ia = sqrt(ia2);
        let inv_ia = 1.0 / ia;
        let (c_chi, s_chi) = (pp * inv_ia, qq * inv_ia);
        // A1-9: α = π/2 − (ζ + χ).
        let c_al = s_ze * c_chi + c_ze * s_chi;
        let s_al = c_ze * c_chi - s_ze * s_chi;
        // A1-10 … A1-14, exact: Vo = Ia·|Zsup|, Ia leads Vo by ρ = −arg Zsup.
        let vo = ia * self.zsup_mag;
        // A1-15: η = ρ − α.
        let c_et = self.cos_rho * c_al + self.sin_rho * s_al;
        let s_et = self.sin_rho * c_al - self.cos_rho * s_al;
        // A1-16, A1-17: the triangle Vj = Vo + Va projected on Vj (|Va| = hypot(r, s)),
        // β = α − arg Va: Va sin β = sin α·r − cos α·s, Va cos β = cos α·r + sin α·s.
        let (r, s) = (vj - vo * c_et, vo * s_et);
        let va_sin_beta = s_al * r - c_al * s;
        let w_vsb = self.omega * va_sin_beta;
        // A1-18 replaced, A1-19: 1/(ω (Va/Ia) sin β)
        let ca = if SCALED {
            (ia / va_sin_beta) / self.omega
        } else {
            ia / w_vsb
        };
        let rs = (c_al * r + s_al * s) * inv_ia; // Rs = (Va/Ia) cos β
        let st = if ia == 0.0 {
            Status::ZeroCurrent
        } else if !(ca > 0.0 && ca.is_finite() && rs.is_finite()) {
            Status::NotCapacitive
        } else {
            Status::Ok
        };
        let ok = in_range(vj2) & in_range(ia2) & in_range(fabs(w_vsb));
        (Solution::checked(st, ca, rs, f64::INFINITY, 0.0), ok)
    }
}
