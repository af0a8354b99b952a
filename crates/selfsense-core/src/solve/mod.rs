//! Capacitance solves: from the measured phasors `Vnet` (sine generator) and `Vm` (across
//! Rm) to the transducer's `Ca` (and `Rs`, `Rp`, tan δ where the method yields them).
//!
//! * [`Method::Phasor`] ([`phasor`]): the complex inversion of the network; exact.
//! * [`Method::A1Exact`] ([`a1`]): the paper's Appendix-A1 chain of triangles, corrected
//!   and exact, in real arithmetic (no complex numbers, no trigonometric calls).
//! * [`Method::A1`]: the chain with A1-3 and A1-7 corrected, A1-10/14 and A1-18 as printed
//!   (what the authors ran).
//! * [`Method::A1Printed`]: eqs. A1-1 … A1-19 exactly as printed.
//!
//! Array solves never fail mid-array: a measurement without a solution yields NaN and a
//! [`Status`]. Nothing here allocates; the loops run over borrowed slices.
pub mod a1;
pub mod forward;
pub mod phasor;
mod status;
pub(crate) mod xrange;

pub use forward::{ForwardOutput, Network, Phasors};
pub use status::Status;

use crate::circuit::{angular_frequency, Circuit, Supply};
use crate::error::{CoreError, Result};
use num_complex::Complex64;

/// Which unknown the phasor solve returns besides `Ca` (one frequency gives two real
/// equations, so two real unknowns).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unknown {
    /// Lossless dielectric (`Rp = ∞`): return `Rs = Re Zt`.
    Rs,
    /// `Rs` known (the circuit's `rs`): return `Rp` and tan δ from `1/(Zt − Rs)`.
    Rp,
}

/// The solver to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Eqs. A1-1 … A1-19 exactly as printed.
    A1Printed,
    /// A1-3 and A1-7 corrected; A1-10/14 and A1-18 as printed.
    A1,
    /// The corrected A1 chain with the exact supply impedance, in real arithmetic.
    A1Exact,
    /// Complex inversion of the network.
    Phasor(Unknown),
}

/// One solved element. Every field is NaN unless `status` is [`Status::Ok`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solution {
    /// Transducer capacitance, F.
    pub ca: f64,
    /// Electrode resistance, Ω: estimated by `Phasor(Rs)` and `A1Exact`, the circuit's
    /// `rs` otherwise. May come out slightly negative from noisy data when Rs ≈ 0.
    pub rs: f64,
    /// Dielectric parallel resistance, Ω: estimated by `Phasor(Rp)` (negative values mean
    /// noise around a lossless dielectric), `∞` otherwise.
    pub rp: f64,
    /// Loss tangent `1/(ω Ca Rp)`, 1 (0 for the lossless methods).
    pub tan_delta: f64,
    /// Outcome.
    pub status: Status,
}

impl Solution {
    #[inline(always)]
    pub(crate) const fn failed(status: Status) -> Self {
        Solution {
            ca: f64::NAN,
            rs: f64::NAN,
            rp: f64::NAN,
            tan_delta: f64::NAN,
            status,
        }
    }

    /// The solution if `status` is OK, NaN everywhere otherwise; written with selects so
    /// that the loops over it vectorise.
    #[inline(always)]
    pub(crate) fn checked(status: Status, ca: f64, rs: f64, rp: f64, tan_delta: f64) -> Self {
        let ok = status == Status::Ok;
        let pick = |v: f64| if ok { v } else { f64::NAN };
        Solution {
            ca: pick(ca),
            rs: pick(rs),
            rp: pick(rp),
            tan_delta: pick(tan_delta),
            status,
        }
    }
}

/// Output slices of [`Solver::solve_full`], each as long as the broadcast input.
pub struct FullOutput<'a> {
    /// Ca, F.
    pub ca: &'a mut [f64],
    /// Rs, Ω.
    pub rs: &'a mut [f64],
    /// Rp, Ω.
    pub rp: &'a mut [f64],
    /// tan δ, 1.
    pub tan_delta: &'a mut [f64],
    /// [`Status`] codes.
    pub status: &'a mut [u8],
}

/// A solver for one circuit, supply, frequency and method, with its constants computed once.
#[derive(Debug, Clone, Copy)]
pub struct Solver {
    method: Method,
    pub(crate) omega: f64,
    pub(crate) inv_rm: f64,
    /// ω·Ct, S.
    pub(crate) wct: f64,
    /// The circuit's Rs, Ω.
    pub(crate) rs: f64,
    /// Exact supply impedance, Ω.
    pub(crate) zsup: Complex64,
    /// |Zsup| and (cos ρ, sin ρ) with ρ = −arg Zsup (A1Exact).
    pub(crate) zsup_mag: f64,
    pub(crate) cos_rho: f64,
    pub(crate) sin_rho: f64,
    /// |Zsup| by A1-10 and ρ by A1-14 (A1, A1Printed).
    pub(crate) a1_mag: f64,
    pub(crate) a1_rho: f64,
}

/// A power of two near `1 / max(|z.re|, |z.im|)`: `z · scale` has its larger component in
/// `[0.5, 1)` (in `(0, 1)` for a subnormal `z`). Always a normal number (the biased
/// exponent is clamped), and scaling by it is exact, so it changes no rounding.
#[inline(always)]
pub(crate) fn unit_scale(z: Complex64) -> f64 {
    let big = libm::fmax(libm::fabs(z.re), libm::fabs(z.im));
    // scale = 2^(1022 − e) for big = 1.m × 2^(e − 1023) (biased exponent e), so that
    // big × scale ∈ [0.5, 1); e is clamped to 2044 so the scale stays a normal number.
    let e = (big.to_bits() >> 52) & 0x7ff;
    let e = if e > 2044 { 2044 } else { e };
    f64::from_bits((2045 - e) << 52)
}

/// `(vnet, vm)` scaled by the same power of two so that `vnet` is near 1. Every solve is
/// homogeneous of degree 0 in the pair (Ca, Rs, Rp and tan δ depend on `vm / vnet`), so
/// the scaling changes no result in the normal range and keeps the kernels' squares and
/// products from under- or overflowing for measurements of any magnitude.
#[inline(always)]
pub(crate) fn unit_pair(vnet: Complex64, vm: Complex64) -> (Complex64, Complex64) {
    let s = unit_scale(vnet);
    (vnet * s, vm * s)
}

/// Magnitudes of the plain kernels' squares and products inside which no operand or
/// result under- or overflows (2^-960 … 2^960): there the plain kernel is exact to
/// rounding, outside it the element is rerun by the scaled kernel.
pub(crate) const IN_RANGE_LO: f64 = 1.0261e-289; // > 2^-960
pub(crate) const IN_RANGE_HI: f64 = 9.745e288; // < 2^960

/// `IN_RANGE_LO <= v <= IN_RANGE_HI` (false for NaN), branch-free.
#[inline(always)]
#[allow(clippy::manual_range_contains)] // `&` instead of `contains`'s `&&`: no branch in the vector kernels
pub(crate) fn in_range(v: f64) -> bool {
    (v >= IN_RANGE_LO) & (v <= IN_RANGE_HI)
}

/// `1/z` without the overflow or underflow of `|z|²` (the moduli are formed after scaling
/// `z` near 1); NaN for `z = 0`.
#[inline(always)]
pub(crate) fn recip(z: Complex64) -> Complex64 {
    let s = unit_scale(z);
    let u = z * s;
    u.conj() * (s / u.norm_sqr())
}

/// Screen a measurement before any method runs.
///
/// Branch-free (every test is evaluated and combined with selects) so that the array loops
/// vectorise. |vm| < |vnet| is decided on the squared moduli after scaling both phasors by
/// a power of two near 1/max(|vnet.re|, |vnet.im|), so nothing under- or overflows.
#[inline(always)]
pub(crate) fn screen(vnet: Complex64, vm: Complex64) -> Status {
    let finite = vnet.re.is_finite() & vnet.im.is_finite() & vm.re.is_finite() & vm.im.is_finite();
    let vnet_zero = (vnet.re == 0.0) & (vnet.im == 0.0);
    let vm_zero = (vm.re == 0.0) & (vm.im == 0.0);
    let (n, m) = unit_pair(vnet, vm);
    let below = m.norm_sqr() < n.norm_sqr();
    if !finite {
        Status::NotFinite
    } else if vnet_zero {
        Status::NoSignal
    } else if !below {
        Status::VmNotBelowVnet
    } else if vm_zero {
        Status::ZeroCurrent
    } else {
        Status::Ok
    }
}

impl Solver {
    /// A solver for `method` on `circuit` and `supply` at the sensing frequency `f` (Hz).
    ///
    /// The circuit's `rp` is not used by the solves (it is what `Phasor(Rp)` estimates);
    /// its `rs` is used by `A1`, `A1Printed` (eq. A1-18) and `Phasor(Rp)`.
    ///
    /// # Errors
    /// Invalid circuit or supply fields, or `f` not in `(0, ∞)`, naming the parameter.
    pub fn new(circuit: &Circuit, supply: &Supply, f: f64, method: Method) -> Result<Self> {
        circuit.validate()?;
        supply.validate()?;
        let omega = angular_frequency(f)?;
        let zsup = supply.z(omega);
        let zsup_mag = zsup.norm();
        let (a1_mag, a1_rho) = supply.a1_magnitude_angle(omega);
        let s = Solver {
            method,
            omega,
            inv_rm: 1.0 / circuit.rm,
            wct: omega * circuit.ct,
            rs: circuit.rs,
            zsup,
            zsup_mag,
            // a supply impedance that rounds to 0 (Rpp ~ 1e-320 Ω) is resistive in the limit
            cos_rho: if zsup_mag > 0.0 {
                zsup.re / zsup_mag
            } else {
                1.0
            },
            sin_rho: if zsup_mag > 0.0 {
                -zsup.im / zsup_mag
            } else {
                0.0
            },
            a1_mag,
            a1_rho,
        };
        s.check_constants(circuit, supply, f)?;
        Ok(s)
    }

    /// Refuse a configuration whose constants are not finite: then no measurement has a
    /// finite solution (every element would fail), so it is the configuration's error,
    /// named with the range that its own values allow.
    fn check_constants(&self, circuit: &Circuit, supply: &Supply, f: f64) -> Result<()> {
        let tau_f = core::f64::consts::TAU * f;
        if !self.inv_rm.is_finite() {
            return Err(CoreError::range(
                "rm",
                circuit.rm,
                "1/f64::MAX <= rm < inf (1/rm must be finite)",
                1.0 / f64::MAX,
                f64::INFINITY,
            ));
        }
        if !self.wct.is_finite() {
            return Err(CoreError::range(
                "ct",
                circuit.ct,
                "0 < ct <= f64::MAX / (2*pi*f) (the admittance 2*pi*f*ct must be finite)",
                0.0,
                f64::MAX / tau_f,
            ));
        }
        let a1 = matches!(self.method, Method::A1 | Method::A1Printed);
        if !self.zsup_mag.is_finite() || (a1 && !self.a1_mag.is_finite()) {
            // |Zsup| <= |Rps + 1/(jωCf)|: it overflows through Cf's reactance or Rps
            return Err(if 1.0 / (tau_f * supply.cf) >= supply.rps {
                CoreError::range(
                    "cf",
                    supply.cf,
                    "1/(2*pi*f*f64::MAX) <= cf < inf (the supply impedance must be finite)",
                    1.0 / (tau_f * f64::MAX),
                    f64::INFINITY,
                )
            } else {
                CoreError::range(
                    "rps",
                    supply.rps,
                    "0 <= rps with |rps - j/(2*pi*f*cf)| <= f64::MAX (the supply impedance must be finite)",
                    0.0,
                    f64::MAX,
                )
            });
        }
        Ok(())
    }

    /// The method this solver runs.
    pub fn method(&self) -> Method {
        self.method
    }

    /// Angular sensing frequency ω = 2πf, rad/s.
    pub fn omega(&self) -> f64 {
        self.omega
    }

    /// Solve one measurement; never fails (see [`Solution::status`]).
    #[inline]
    pub fn solve_one(&self, vnet: Complex64, vm: Complex64) -> Solution {
        match self.method {
            Method::Phasor(Unknown::Rs) => self.phasor_rs(vnet, vm),
            Method::Phasor(Unknown::Rp) => self.phasor_rp(vnet, vm),
            Method::A1Exact => self.a1_exact(vnet, vm),
            Method::A1 => self.a1_chain(vnet, vm, false),
            Method::A1Printed => self.a1_chain(vnet, vm, true),
        }
    }

    /// Solve one measurement, turning a failed status into an error naming `vnet` or `vm`.
    ///
    /// # Errors
    /// [`CoreError::NotFinite`] for a NaN/infinite input, [`CoreError::NonPhysical`] for
    /// a measurement without a solution.
    pub fn solve_scalar(&self, vnet: Complex64, vm: Complex64) -> Result<Solution> {
        for (name, v) in [("vnet", vnet), ("vm", vm)] {
            if !(v.re.is_finite() && v.im.is_finite()) {
                return Err(CoreError::NotFinite { name, index: 0 });
            }
        }
        let s = self.solve_one(vnet, vm);
        s.status.check()?;
        Ok(s)
    }

    /// `Ca` (F) for every element into `ca` (NaN where there is no solution).
    ///
    /// `vnet` and `vm` each hold one element or `n = ca.len()` elements (a single one is
    /// used for every element).
    ///
    /// # Errors
    /// [`CoreError::Shape`] for lengths that do not broadcast to `ca.len()`.
    pub fn solve_ca(&self, vnet: &[Complex64], vm: &[Complex64], ca: &mut [f64]) -> Result<()> {
        check_len(vnet, vm, ca.len())?;
        dispatch::solve_ca(self, vnet, vm, ca);
        Ok(())
    }

    /// The loop of [`Solver::solve_ca`], one monomorphised copy per method: the plain
    /// kernel over every element (vectorised; NaN where it failed or left its range),
    /// then [`Solver::solve_one`] again for the NaN elements, so that every element is
    /// exactly what `solve_one` gives.
    #[inline(always)]
    fn solve_ca_loop(&self, vnet: &[Complex64], vm: &[Complex64], ca: &mut [f64]) {
        macro_rules! run {
            ($kernel:expr) => {
                map_into(vnet, vm, ca, |a, b| match $kernel(a, b) {
                    (s, true) => s.ca,
                    _ => f64::NAN,
                })
            };
            // the phasor kernels forced inline: called per element (LLVM's choice since
            // the overflow checks grew them) the loop is not vectorised, 3-4× slower. (The
            // A1 kernels are slower forced inline: their libm calls.)
            (inline $kernel:expr) => {
                map_into(
                    vnet,
                    vm,
                    ca,
                    #[inline(always)]
                    |a, b| match $kernel(a, b) {
                        (s, true) => s.ca,
                        _ => f64::NAN,
                    },
                )
            };
        }
        match self.method {
            Method::Phasor(Unknown::Rs) => run!(inline | a, b | self.phasor_rs_k::<false>(a, b)),
            Method::Phasor(Unknown::Rp) => run!(inline | a, b | self.phasor_rp_k::<false>(a, b)),
            Method::A1Exact => run!(|a, b| self.a1_exact_k::<false>(a, b)),
            Method::A1 => run!(|a, b| (self.a1_chain(a, b, false), true)),
            Method::A1Printed => run!(|a, b| (self.a1_chain(a, b, true), true)),
        }
        if matches!(self.method, Method::A1 | Method::A1Printed) {
            return; // one kernel only
        }
        let n = ca.len();
        for (i, c) in ca.iter_mut().enumerate() {
            if c.is_nan() {
                let a = vnet[if vnet.len() == n { i } else { 0 }];
                let b = vm[if vm.len() == n { i } else { 0 }];
                *c = self.solve_one(a, b).ca;
            }
        }
    }

    /// Every output ([`Solution`]'s fields) for every element into `out`.
    ///
    /// # Errors
    /// [`CoreError::Shape`] for lengths that do not broadcast to `out.ca.len()` or output
    /// slices of unequal length.
    pub fn solve_full(
        &self,
        vnet: &[Complex64],
        vm: &[Complex64],
        out: FullOutput<'_>,
    ) -> Result<()> {
        let n = out.ca.len();
        for (what, len) in [
            ("rs", out.rs.len()),
            ("rp", out.rp.len()),
            ("tan_delta", out.tan_delta.len()),
            ("status", out.status.len()),
        ] {
            if len != n {
                return Err(CoreError::Shape {
                    name: what,
                    what: "elements",
                    expected: n,
                    got: len,
                });
            }
        }
        check_len(vnet, vm, n)?;
        let FullOutput {
            ca,
            rs,
            rp,
            tan_delta,
            status,
        } = out;
        let mut put = |i: usize, s: Solution| {
            ca[i] = s.ca;
            rs[i] = s.rs;
            rp[i] = s.rp;
            tan_delta[i] = s.tan_delta;
            status[i] = s.status as u8;
        };
        macro_rules! run {
            ($kernel:expr) => {
                for_each(vnet, vm, n, |i, a, b| put(i, $kernel(a, b)))
            };
        }
        match self.method {
            Method::Phasor(Unknown::Rs) => run!(|a, b| self.phasor_rs(a, b)),
            Method::Phasor(Unknown::Rp) => run!(|a, b| self.phasor_rp(a, b)),
            Method::A1Exact => run!(|a, b| self.a1_exact(a, b)),
            Method::A1 => run!(|a, b| self.a1_chain(a, b, false)),
            Method::A1Printed => run!(|a, b| self.a1_chain(a, b, true)),
        }
        Ok(())
    }
}

/// Runtime selection of an AVX2-compiled copy of the `solve_ca` loop (same arithmetic,
/// wider registers). Without `std` (no CPU-feature detection) the portable copy runs.
mod dispatch {
    use super::{Complex64, Solver};

    #[inline]
    pub(super) fn solve_ca(s: &Solver, vnet: &[Complex64], vm: &[Complex64], ca: &mut [f64]) {
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2, checked just above.
                unsafe { solve_ca_avx2(s, vnet, vm, ca) };
                return;
            }
        }
        s.solve_ca_loop(vnet, vm, ca)
    }

    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    #[target_feature(enable = "avx2")]
    unsafe fn solve_ca_avx2(s: &Solver, vnet: &[Complex64], vm: &[Complex64], ca: &mut [f64]) {
        s.solve_ca_loop(vnet, vm, ca)
    }
}

/// `out[i] = f(vnet_i, vm_i)`, broadcasting a length-1 input; lengths already checked.
#[inline(always)]
fn map_into(
    vnet: &[Complex64],
    vm: &[Complex64],
    out: &mut [f64],
    f: impl Fn(Complex64, Complex64) -> f64,
) {
    let n = out.len();
    if vnet.len() == n && vm.len() == n {
        for ((o, &a), &b) in out.iter_mut().zip(vnet).zip(vm) {
            *o = f(a, b);
        }
    } else if vm.len() == n {
        let a = vnet[0];
        for (o, &b) in out.iter_mut().zip(vm) {
            *o = f(a, b);
        }
    } else if vnet.len() == n {
        let b = vm[0];
        for (o, &a) in out.iter_mut().zip(vnet) {
            *o = f(a, b);
        }
    } else {
        let (a, b) = (vnet[0], vm[0]);
        for o in out.iter_mut() {
            *o = f(a, b);
        }
    }
}

fn check_len(vnet: &[Complex64], vm: &[Complex64], n: usize) -> Result<()> {
    for (name, len) in [("vnet", vnet.len()), ("vm", vm.len())] {
        if len != 1 && len != n {
            return Err(CoreError::Shape {
                name,
                what: "elements (1 or the output length)",
                expected: n,
                got: len,
            });
        }
    }
    Ok(())
}

/// Call `f(i, vnet_i, vm_i)` for `i < n`, broadcasting a length-1 input.
#[inline(always)]
fn for_each(
    vnet: &[Complex64],
    vm: &[Complex64],
    n: usize,
    mut f: impl FnMut(usize, Complex64, Complex64),
) {
    match (vnet.len() == 1 && n != 1, vm.len() == 1 && n != 1) {
        (false, false) => {
            for (i, (&a, &b)) in vnet[..n].iter().zip(&vm[..n]).enumerate() {
                f(i, a, b);
            }
        }
        (true, false) => {
            let a = vnet[0];
            for (i, &b) in vm[..n].iter().enumerate() {
                f(i, a, b);
            }
        }
        (false, true) => {
            let b = vm[0];
            for (i, &a) in vnet[..n].iter().enumerate() {
                f(i, a, b);
            }
        }
        (true, true) => {
            for i in 0..n {
                f(i, vnet[0], vm[0]);
            }
        }
    }
}

#[cfg(test)]
mod tests;

/// Parse the second unknown of the phasor solve: `"rs"` or `"rp"`.
impl core::str::FromStr for Unknown {
    type Err = crate::error::UnknownOption;

    fn from_str(s: &str) -> core::result::Result<Self, Self::Err> {
        match s {
            "rs" => Ok(Unknown::Rs),
            "rp" => Ok(Unknown::Rp),
            _ => Err(crate::error::UnknownOption {
                name: "estimate",
                allowed: "'rs' or 'rp'",
            }),
        }
    }
}

/// Parse a solver by name: `"phasor"` (estimating `Rs`: combine with an [`Unknown`] for
/// `Rp`), `"a1_exact"`, `"a1"` or `"a1_printed"`.
impl core::str::FromStr for Method {
    type Err = crate::error::UnknownOption;

    fn from_str(s: &str) -> core::result::Result<Self, Self::Err> {
        match s {
            "phasor" => Ok(Method::Phasor(Unknown::Rs)),
            "a1_exact" => Ok(Method::A1Exact),
            "a1" => Ok(Method::A1),
            "a1_printed" => Ok(Method::A1Printed),
            _ => Err(crate::error::UnknownOption {
                name: "method",
                allowed: "'phasor', 'a1_exact', 'a1' or 'a1_printed'",
            }),
        }
    }
}
