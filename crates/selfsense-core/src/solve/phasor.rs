//! The complex inversion of the network (design notes §2, `docs/a1-derivation.md` §2).
//!
//! ```text
//! Im = Vm/Rm,  Vj = Vnet − Vm,  It = jωCt·Vj,  Ia = Im − It,
//! Va = Vj − Ia·Zsup,  Zt = Va/Ia
//! lossless dielectric:  Rs = Re Zt,  Ca = −1/(ω Im Zt)
//! Rs known:             1/(Zt − Rs) = jωCa + 1/Rp,  tan δ = Re/Im of that admittance
//! ```
#![allow(clippy::neg_cmp_op_on_partial_ord)] // NaN must fail these checks: `!(x > 0.0)` is meant
use super::{in_range, recip, screen, unit_pair, unit_scale, Solution, Solver, Status};
use num_complex::Complex64;

/// Largest `|Re(Va·conj(Ia))|` the plain kernel takes (2^60): with `|Ia|²` in range it
/// keeps `Rs` finite.
const RS_SAFE_RE: f64 = 1.152_921_504_606_847e18;

/// The transducer's voltage `Va` and current `Ia` from the channel phasors (the first
/// lines of the inversion above; `inv_rm = 1/Rm`, `wct = ωCt`, `zsup` the supply's
/// impedance at ω).
#[inline(always)]
pub(crate) fn transducer_va_ia(
    vnet: Complex64,
    vm: Complex64,
    inv_rm: f64,
    wct: f64,
    zsup: Complex64,
) -> (Complex64, Complex64) {
    let im = vm * inv_rm;
    let vj = vnet - vm;
    let it = Complex64::new(-wct * vj.im, wct * vj.re);
    let ia = im - it;
    (vj - ia * zsup, ia)
}

impl Solver {
    /// `Va·conj(Ia)` (= `Zt·|Ia|²`), `|Ia|²`, the status so far, and whether the plain
    /// (`SCALED = false`) products stayed in range. Branch-free: a failed screen still
    /// computes (NaN or garbage) values, which the caller discards.
    ///
    /// `Zt = Va/Ia` is all that is kept. The plain kernel is the fast path; where its
    /// `|Ia|²` or `Im p` left `[IN_RANGE_LO, IN_RANGE_HI]` (measurements near 1e±160 V,
    /// boards of extreme magnitude) the scaled kernel reruns the element with the pair
    /// scaled twice by powers of two (the measurement near 1 on the way in, `Ia` near 1
    /// before the products), which keeps every digit.
    #[inline(always)]
    fn transducer<const SCALED: bool>(
        &self,
        vnet: Complex64,
        vm: Complex64,
    ) -> (Complex64, f64, Status, bool) {
        let st = screen(vnet, vm);
        let (vnet, vm) = if SCALED {
            unit_pair(vnet, vm)
        } else {
            (vnet, vm)
        };
        let (va, ia) = transducer_va_ia(vnet, vm, self.inv_rm, self.wct, self.zsup);
        let (va, ia) = if SCALED {
            let k = unit_scale(ia);
            (va * k, ia * k)
        } else {
            (va, ia)
        };
        let d = ia.norm_sqr();
        let p = va * ia.conj();
        let st = if st == Status::Ok && d == 0.0 {
            Status::ZeroCurrent
        } else {
            st
        };
        let in_range = SCALED || (in_range(d) & in_range(libm::fabs(p.im)));
        (p, d, st, in_range)
    }

    /// Lossless dielectric: Ca and Rs.
    #[inline(always)]
    pub(crate) fn phasor_rs(&self, vnet: Complex64, vm: Complex64) -> Solution {
        match self.phasor_rs_k::<false>(vnet, vm) {
            (s, true) => s,
            _ => self.phasor_rs_k::<true>(vnet, vm).0,
        }
    }

    /// [`Solver::phasor_rs`] by the plain or the scaled kernel, and whether the plain
    /// kernel's products stayed in range (always `true` for the scaled one).
    #[inline(always)]
    pub(crate) fn phasor_rs_k<const SCALED: bool>(
        &self,
        vnet: Complex64,
        vm: Complex64,
    ) -> (Solution, bool) {
        let (p, d, st, ok) = self.transducer::<SCALED>(vnet, vm);
        // Zt = p/d; Ca = −1/(ω Im Zt) = d / (−ω Im p). The scaled kernel divides by ω
        // last: ω·Im p may be subnormal where Ca (up to 1.8e308 F) is not.
        let w_im = -self.omega * p.im;
        let (ca, ok) = if SCALED {
            ((d / -p.im) / self.omega, ok)
        } else {
            (d / w_im, ok & in_range(libm::fabs(w_im)))
        };
        let rs = p.re / d;
        // An Rs that overflowed is no estimate either (fuzz finding: Ok with rs = -inf).
        // The plain kernel tells it without the division (so a Ca-only loop, which drops
        // Rs, stays vectorised): with |Ia|² ≥ 2^-960 (in range), |Re p| ≤ 2^60 bounds
        // |Rs| below 2^1020; a larger Re p goes to the scaled kernel.
        let (rs_ok, ok) = if SCALED {
            (rs.is_finite(), ok)
        } else {
            (true, ok & (libm::fabs(p.re) <= RS_SAFE_RE))
        };
        let st = if st == Status::Ok && !(ca > 0.0 && ca.is_finite() && rs_ok) {
            Status::NotCapacitive
        } else {
            st
        };
        (Solution::checked(st, ca, rs, f64::INFINITY, 0.0), ok)
    }

    /// Rs known: Ca, Rp and tan δ.
    #[inline(always)]
    pub(crate) fn phasor_rp(&self, vnet: Complex64, vm: Complex64) -> Solution {
        match self.phasor_rp_k::<false>(vnet, vm) {
            (s, true) => s,
            _ => self.phasor_rp_k::<true>(vnet, vm).0,
        }
    }

    /// [`Solver::phasor_rp`] by the plain or the scaled kernel (see
    /// [`Solver::phasor_rs_k`]); the scaled one also inverts `Zt − Rs` after scaling it.
    #[inline(always)]
    pub(crate) fn phasor_rp_k<const SCALED: bool>(
        &self,
        vnet: Complex64,
        vm: Complex64,
    ) -> (Solution, bool) {
        let (p, d, st, ok) = self.transducer::<SCALED>(vnet, vm);
        // zd: the impedance of Ca ∥ Rp;
        // y = jωCa + 1/Rp (NaN if zd = 0, flagged below); the scaled kernel forms
        // u = y/ω = 1/(ω·zd) instead, whose parts stay normal where y's may not, and takes
        // tan δ = Re u / Im u from it (y's parts may overflow together: inf/inf is NaN)
        let zd = p / d - self.rs;
        let (y, ca, tan_delta, ok) = if SCALED {
            let u = recip(zd * self.omega);
            (u * self.omega, u.im, u.re / u.im, ok)
        } else {
            // zd.inv() spelled out, so that its |zd|² is the one checked
            let n2 = zd.norm_sqr();
            let y = Complex64::new(zd.re / n2, 0.0 - zd.im / n2);
            (
                y,
                y.im / self.omega,
                y.re / y.im,
                ok & in_range(n2) & in_range(libm::fabs(y.im)),
            )
        };
        let st = if st == Status::Ok && !(ca > 0.0 && ca.is_finite()) {
            Status::NotCapacitive
        } else {
            st
        };
        let rp = if y.re == 0.0 {
            f64::INFINITY
        } else {
            1.0 / y.re
        };
        (Solution::checked(st, ca, self.rs, rp, tan_delta), ok)
    }
}
