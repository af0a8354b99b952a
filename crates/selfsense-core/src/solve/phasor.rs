//! The complex inversion of the network (design notes §2, `docs/a1-derivation.md` §2).
//!
//! ```text
//! Im = Vm/Rm,  Vj = Vnet − Vm,  It = jωCt·Vj,  Ia = Im − It,
//! Va = Vj − Ia·Zsup,  Zt = Va/Ia
//! lossless dielectric:  Rs = Re Zt,  Ca = −1/(ω Im Zt)
//! Rs known:             1/(Zt − Rs) = jωCa + 1/Rp,  tan δ = Re/Im of that admittance
//! ```
#![allow(clippy::neg_cmp_op_on_partial_ord)] // NaN must fail these checks: `!(x > 0.0)` is meant
use super::{screen, Solution, Solver, Status};
use num_complex::Complex64;

impl Solver {
    /// `Zt·|Ia|²` as `Va·conj(Ia)` and `|Ia|²`, or the status that stops the solve.
    #[inline(always)]
    fn transducer(&self, vnet: Complex64, vm: Complex64) -> Result<(Complex64, f64), Status> {
        match screen(vnet, vm) {
            Status::Ok => {}
            s => return Err(s),
        }
        let im = vm * self.inv_rm;
        let vj = vnet - vm;
        let it = Complex64::new(-self.wct * vj.im, self.wct * vj.re);
        let ia = im - it;
        let d = ia.norm_sqr();
        if d == 0.0 {
            return Err(Status::ZeroCurrent);
        }
        let va = vj - ia * self.zsup;
        Ok((va * ia.conj(), d))
    }

    /// Lossless dielectric: Ca and Rs.
    #[inline(always)]
    pub(crate) fn phasor_rs(&self, vnet: Complex64, vm: Complex64) -> Solution {
        let (p, d) = match self.transducer(vnet, vm) {
            Ok(v) => v,
            Err(s) => return Solution::failed(s),
        };
        // Zt = p/d; Ca = −1/(ω Im Zt) = d / (−ω Im p).
        let ca = d / (-self.omega * p.im);
        if !(ca > 0.0 && ca.is_finite()) {
            return Solution::failed(Status::NotCapacitive);
        }
        Solution { ca, rs: p.re / d, rp: f64::INFINITY, tan_delta: 0.0, status: Status::Ok }
    }

    /// Rs known: Ca, Rp and tan δ.
    #[inline(always)]
    pub(crate) fn phasor_rp(&self, vnet: Complex64, vm: Complex64) -> Solution {
        let (p, d) = match self.transducer(vnet, vm) {
            Ok(v) => v,
            Err(s) => return Solution::failed(s),
        };
        let zd = p / d - self.rs; // impedance of Ca ∥ Rp
        if zd.norm_sqr() == 0.0 {
            return Solution::failed(Status::NotCapacitive);
        }
        let y = zd.inv(); // jωCa + 1/Rp
        let ca = y.im / self.omega;
        if !(ca > 0.0 && ca.is_finite()) {
            return Solution::failed(Status::NotCapacitive);
        }
        let rp = if y.re == 0.0 { f64::INFINITY } else { 1.0 / y.re };
        Solution { ca, rs: self.rs, rp, tan_delta: y.re / y.im, status: Status::Ok }
    }
}
