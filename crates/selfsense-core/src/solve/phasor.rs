//! The complex inversion of the network (design notes §2, `docs/a1-derivation.md` §2).
//!
//! ```text
//! Im = Vm/Rm,  Vj = Vnet − Vm,  It = jωCt·Vj,  Ia = Im − It,
//! Va = Vj − Ia·Zsup,  Zt = Va/Ia
//! lossless dielectric:  Rs = Re Zt,  Ca = −1/(ω Im Zt)
//! Rs known:             1/(Zt − Rs) = jωCa + 1/Rp,  tan δ = Re/Im of that admittance
//! ```
#![allow(clippy::neg_cmp_op_on_partial_ord)] // NaN must fail these checks: `!(x > 0.0)` is meant
use super::{recip, screen, unit_pair, unit_scale, Solution, Solver, Status};
use num_complex::Complex64;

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
    /// `Va·conj(Ia)` (= `Zt·|Ia|²`), `|Ia|²` and the status so far. Branch-free: a failed
    /// screen still computes (NaN or garbage) values, which the caller discards.
    ///
    /// `Zt = Va/Ia` is all that is kept, so the pair is scaled twice by powers of two (the
    /// measurement near 1 on the way in, `Ia` near 1 before the products): measurements
    /// and boards of any magnitude keep every digit, and `|Ia|²` cannot under- or overflow.
    #[inline(always)]
    fn transducer(&self, vnet: Complex64, vm: Complex64) -> (Complex64, f64, Status) {
        let st = screen(vnet, vm);
        let (vnet, vm) = unit_pair(vnet, vm);
        let (va, ia) = transducer_va_ia(vnet, vm, self.inv_rm, self.wct, self.zsup);
        let k = unit_scale(ia);
        let (va, ia) = (va * k, ia * k);
        let d = ia.norm_sqr();
        let st = if st == Status::Ok && d == 0.0 {
            Status::ZeroCurrent
        } else {
            st
        };
        (va * ia.conj(), d, st)
    }

    /// Lossless dielectric: Ca and Rs.
    #[inline(always)]
    pub(crate) fn phasor_rs(&self, vnet: Complex64, vm: Complex64) -> Solution {
        let (p, d, st) = self.transducer(vnet, vm);
        // Zt = p/d; Ca = −1/(ω Im Zt) = d / (−ω Im p).
        let ca = d / (-self.omega * p.im);
        let rs = p.re / d;
        // an Rs that overflowed is no estimate either (fuzz finding: Ok with rs = -inf)
        let st = if st == Status::Ok && !(ca > 0.0 && ca.is_finite() && rs.is_finite()) {
            Status::NotCapacitive
        } else {
            st
        };
        Solution::checked(st, ca, rs, f64::INFINITY, 0.0)
    }

    /// Rs known: Ca, Rp and tan δ.
    #[inline(always)]
    pub(crate) fn phasor_rp(&self, vnet: Complex64, vm: Complex64) -> Solution {
        let (p, d, st) = self.transducer(vnet, vm);
        let zd = p / d - self.rs; // impedance of Ca ∥ Rp
        let y = recip(zd); // jωCa + 1/Rp (NaN if zd = 0, flagged below)
        let ca = y.im / self.omega;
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
        Solution::checked(st, ca, self.rs, rp, y.re / y.im)
    }
}
