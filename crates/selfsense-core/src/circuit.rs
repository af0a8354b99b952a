//! The sensing network's parameters and impedances (design notes §1, seed Fig. S1).
//!
//! ```text
//!  sine gen ──Rm──●(j)──── transducer: Rs ── (Ca ∥ Rp) ────●(o)── HV supply output
//!    Vnet     Vm  │                                          │
//!                 Ct                                         ├── Rpp ── gnd
//!                 │                                          └── Rps ── Cf ── (HV source)
//!                gnd
//! ```
//! [`Circuit`] holds the board and transducer resistances and capacitances, [`Supply`] the
//! HV supply's small-signal model. Both are validated once, at construction; every solver
//! and the forward model take them validated. SI units: ohms, farads, hertz.
use crate::error::{CoreError, Result};
use crate::solve::xrange::XComplex;
use num_complex::Complex64;

/// The measuring board and the transducer's electrical model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circuit {
    /// Measuring resistor Rm, Ω (`0 < rm < ∞`).
    pub rm: f64,
    /// Transient-suppression capacitor Ct from the junction to ground, F (`0 < ct < ∞`).
    pub ct: f64,
    /// Transducer electrode (series) resistance Rs, Ω (`0 <= rs < ∞`).
    pub rs: f64,
    /// Dielectric parallel resistance Rp, Ω (`0 < rp <= ∞`; `f64::INFINITY` is a lossless
    /// dielectric).
    pub rp: f64,
}

/// The HV supply as the sensing signal sees it: `Rpp ∥ Rsrc ∥ (Rps + 1/(jωCf))` to ground
/// (the HV source itself is a short at the sensing frequency; `Rsrc`, the source's output
/// resistance, is infinite for a supply whose output stage has none worth modelling).
///
/// The authors' constants for it differ by orders of magnitude across their scripts and
/// firmware versions (their `Rvs`, `Rvp`, `C` are our `rps`, `rpp`, `cf`); each preset says
/// which source it follows. Treat them as parameters to fit, not physics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Supply {
    /// Series resistance Rps in front of the output filter capacitor, Ω (`0 <= rps < ∞`).
    pub rps: f64,
    /// Parallel (bleeder / feedback divider) resistance Rpp, Ω (`0 < rpp <= ∞`).
    pub rpp: f64,
    /// Output ripple-filter capacitor Cf, F (`0 < cf < ∞`).
    pub cf: f64,
    /// Output resistance of the HV source, Ω (`0 < r_source <= ∞`; `∞`: no small-signal
    /// path through the source). In parallel with Rpp at the sensing frequency.
    pub r_source: f64,
}

fn positive_finite(name: &'static str, rule: &'static str, v: f64) -> Result<()> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(CoreError::range(name, v, rule, 0.0, f64::INFINITY))
    }
}

fn non_negative_finite(name: &'static str, rule: &'static str, v: f64) -> Result<()> {
    if v >= 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(CoreError::range(name, v, rule, 0.0, f64::INFINITY))
    }
}

fn positive_or_infinite(name: &'static str, rule: &'static str, v: f64) -> Result<()> {
    if v > 0.0 {
        // NaN fails the comparison; +inf passes (an open circuit).
        Ok(())
    } else {
        Err(CoreError::range(name, v, rule, 0.0, f64::INFINITY))
    }
}

/// `2π f` after checking `0 < f <= f64::MAX / (2π)` (so that `2π f` is finite).
pub fn angular_frequency(f: f64) -> Result<f64> {
    let omega = core::f64::consts::TAU * f;
    if f > 0.0 && omega.is_finite() {
        Ok(omega)
    } else {
        Err(CoreError::range(
            "f",
            f,
            "0 < f <= f64::MAX / (2*pi)",
            0.0,
            f64::MAX / core::f64::consts::TAU,
        ))
    }
}

impl Circuit {
    /// The seed board (Rm 31.1 kΩ, Ct 220 pF: the authors' `Cf`) with a lossless
    /// 1 Ω-electrode transducer (the authors' scripts and firmware use Rs = 1 Ω).
    pub const SEED: Circuit = Circuit {
        rm: 31.1e3,
        ct: 220e-12,
        rs: 1.0,
        rp: f64::INFINITY,
    };

    /// A validated circuit; `rp = f64::INFINITY` for a lossless dielectric.
    ///
    /// # Errors
    /// [`CoreError::OutOfRange`] naming the first field that is NaN, infinite where it
    /// must be finite, or non-positive (negative for `rs`).
    pub fn new(rm: f64, ct: f64, rs: f64, rp: f64) -> Result<Self> {
        let c = Circuit { rm, ct, rs, rp };
        c.validate()?;
        Ok(c)
    }

    /// Check every field (see [`Circuit::new`]).
    pub fn validate(&self) -> Result<()> {
        positive_finite("rm", "0 < rm < inf", self.rm)?;
        positive_finite("ct", "0 < ct < inf", self.ct)?;
        non_negative_finite("rs", "0 <= rs < inf", self.rs)?;
        positive_or_infinite("rp", "0 < rp <= inf", self.rp)
    }

    /// Admittance of Ct, `jωCt`, S.
    #[inline]
    pub fn y_ct(&self, omega: f64) -> Complex64 {
        Complex64::new(0.0, omega * self.ct)
    }

    /// Transducer impedance `Rs + 1/(jωCa + 1/Rp)`, Ω.
    #[inline]
    pub fn z_transducer(&self, ca: f64, omega: f64) -> Complex64 {
        let y = Complex64::new(1.0 / self.rp, omega * ca);
        Complex64::new(self.rs, 0.0) + y.inv()
    }
}

impl Supply {
    /// The authors' MATLAB HV script (`Rvs` 70.742 Ω, `Rvp` 6.435 GΩ, `C` 3000 pF): the
    /// seed board's default.
    pub const AUTHORS_MATLAB: Supply = Supply {
        rps: 70.742,
        rpp: 6.435e9,
        cf: 3000e-12,
        r_source: f64::INFINITY,
    };

    /// The authors' firmware `Teensy_Pure_DFT_V4_cap_Phase_collect` (`Rvs` 70 000.742 Ω,
    /// `Rvp` 6.435 GΩ, `C` 4022 pF).
    pub const FIRMWARE_V4_COLLECT: Supply = Supply {
        rps: 70_000.742,
        rpp: 6.435e9,
        cf: 4022e-12,
        r_source: f64::INFINITY,
    };

    /// The authors' firmware V4 (`Rvs` 2680 Ω, `Rvp` 956.6 kΩ, `C` 3135 pF).
    pub const FIRMWARE_V4: Supply = Supply {
        rps: 2680.0,
        rpp: 956.6e3,
        cf: 3135e-12,
        r_source: f64::INFINITY,
    };

    /// The authors' firmware `V5_Closed_loop` (`Rvs` 2650 Ω, `Rvp` 987.6 kΩ, `C` 3113 pF).
    pub const FIRMWARE_V5: Supply = Supply {
        rps: 2650.0,
        rpp: 987.6e3,
        cf: 3113e-12,
        r_source: f64::INFINITY,
    };

    /// ESTIMATE for the Trek 50/12 amplifier (Rps 1 kΩ, Rpp 1 GΩ, Cf 10 nF): not published
    /// by the manufacturer, an order-of-magnitude guess for a 50 kV laboratory amplifier's
    /// output stage, to be replaced by a fitted value.
    pub const TREK_50_12_ESTIMATE: Supply = Supply {
        rps: 1e3,
        rpp: 1e9,
        cf: 10e-9,
        r_source: f64::INFINITY,
    };

    /// ESTIMATE for the EMCO C80 DC-DC converter: the authors ran it with their MATLAB
    /// script's constants ([`Supply::AUTHORS_MATLAB`]); its real output network is not
    /// published. Fit before trusting.
    pub const EMCO_C80_ESTIMATE: Supply = Supply::AUTHORS_MATLAB;

    /// The seed board's supply network: [`Supply::AUTHORS_MATLAB`].
    pub const SEED: Supply = Supply::AUTHORS_MATLAB;

    /// A validated supply without a source resistance; `rpp = f64::INFINITY` for a supply
    /// without a bleeder.
    ///
    /// # Errors
    /// [`CoreError::OutOfRange`] naming the first offending field.
    pub fn new(rps: f64, rpp: f64, cf: f64) -> Result<Self> {
        Supply::with_source(rps, rpp, cf, f64::INFINITY)
    }

    /// A validated supply whose HV source has the output resistance `r_source`, Ω.
    ///
    /// # Errors
    /// [`CoreError::OutOfRange`] naming the first offending field.
    pub fn with_source(rps: f64, rpp: f64, cf: f64, r_source: f64) -> Result<Self> {
        let s = Supply {
            rps,
            rpp,
            cf,
            r_source,
        };
        s.validate()?;
        Ok(s)
    }

    /// Check every field (see [`Supply::with_source`]).
    pub fn validate(&self) -> Result<()> {
        non_negative_finite("rps", "0 <= rps < inf", self.rps)?;
        positive_or_infinite("rpp", "0 < rpp <= inf", self.rpp)?;
        positive_finite("cf", "0 < cf < inf", self.cf)?;
        positive_or_infinite("r_source", "0 < r_source <= inf", self.r_source)
    }

    /// The resistance from the output to small-signal ground, `Rpp ∥ Rsrc`, Ω (`∞` when
    /// both are).
    #[inline]
    pub fn r_parallel(&self) -> f64 {
        if self.r_source.is_infinite() {
            self.rpp
        } else if self.rpp.is_infinite() {
            self.r_source
        } else {
            // Rpp·Rsrc/(Rpp + Rsrc) without overflowing the product or the ratio
            let (lo, hi) = if self.rpp <= self.r_source {
                (self.rpp, self.r_source)
            } else {
                (self.r_source, self.rpp)
            };
            lo / (1.0 + lo / hi)
        }
    }

    /// Reactance magnitude of Cf, `1/(ωCf)`, Ω.
    #[inline]
    pub fn zc(&self, omega: f64) -> f64 {
        1.0 / (omega * self.cf)
    }

    /// Exact supply impedance `(Rpp ∥ Rsrc) ∥ (Rps + 1/(jωCf))`, Ω (`∞` resistances are
    /// open),
    /// evaluated in extended range: finite wherever the impedance is representable (it is
    /// at most `min(Rpp, |Rps + 1/(jωCf)|)`), whatever `1/(ωCf)`, `Rps/Rpp` or their
    /// squares would do in plain `f64`.
    pub fn z(&self, omega: f64) -> Complex64 {
        self.z_extended(XComplex::real(omega)).get()
    }

    /// [`Supply::z`] at an extended-range `ω`, kept extended.
    pub(crate) fn z_extended(&self, omega: XComplex) -> XComplex {
        let zs = XComplex::real(self.rps).add(omega.mul(XComplex::imag(self.cf)).inv());
        let rpp = self.r_parallel();
        if rpp.is_finite() {
            zs.inv().add(XComplex::real(rpp).inv()).inv()
        } else {
            zs
        }
    }

    /// The supply impedance as eqs. A1-10 … A1-14 combine it: magnitude
    /// `Rpp·|Zs| / (Rpp + |Zs|)` (A1-10, magnitudes in parallel) and the angle ρ of A1-14
    /// by which the current leads the output voltage. Returns `(|Z|, ρ)` in Ω and rad;
    /// `ρ` is NaN if A1-14's arcsine argument left `[-1, 1]` (it cannot for valid input).
    pub fn a1_magnitude_angle(&self, omega: f64) -> (f64, f64) {
        let zc = self.zc(omega);
        let rpp = self.r_parallel();
        let zs = libm::hypot(self.rps, zc);
        let mag = zs / (1.0 + zs / rpp); // A1-10
        let gamma = libm::atan(self.rps / zc); // A1-11
        let om = core::f64::consts::FRAC_PI_2 - gamma; // A1-12
        let s = (mag / rpp) * libm::sin(core::f64::consts::PI - om); // A1-13, A1-14
        let rho = if libm::fabs(s) <= 1.0 {
            om - libm::asin(s)
        } else {
            f64::NAN
        };
        (mag, rho)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validation_names_the_field() {
        assert_eq!(
            Circuit::new(0.0, 1e-10, 0.0, f64::INFINITY)
                .unwrap_err()
                .parameter(),
            "rm"
        );
        assert_eq!(
            Circuit::new(1e3, f64::NAN, 0.0, f64::INFINITY)
                .unwrap_err()
                .parameter(),
            "ct"
        );
        assert_eq!(
            Circuit::new(1e3, 1e-10, -1.0, f64::INFINITY)
                .unwrap_err()
                .parameter(),
            "rs"
        );
        assert_eq!(
            Circuit::new(1e3, 1e-10, 0.0, 0.0).unwrap_err().parameter(),
            "rp"
        );
        assert_eq!(
            Supply::new(f64::INFINITY, 1e9, 1e-9)
                .unwrap_err()
                .parameter(),
            "rps"
        );
        assert_eq!(Supply::new(1.0, -1.0, 1e-9).unwrap_err().parameter(), "rpp");
        assert_eq!(
            Supply::new(1.0, 1e9, f64::INFINITY)
                .unwrap_err()
                .parameter(),
            "cf"
        );
        assert!(Circuit::new(1e3, 1e-10, 0.0, f64::INFINITY).is_ok());
        assert!(Supply::new(0.0, f64::INFINITY, 1e-9).is_ok());
        assert_eq!(angular_frequency(-1.0).unwrap_err().parameter(), "f");
    }

    #[test]
    fn supply_impedance_is_the_parallel_combination() {
        let s = Supply::new(70.7, 6.4e9, 3e-9).unwrap();
        let w = core::f64::consts::TAU * 1e3;
        let zs = Complex64::new(s.rps, -1.0 / (w * s.cf));
        let want = zs * s.rpp / (zs + s.rpp);
        let got = s.z(w);
        assert!(
            (got - want).norm() <= 1e-13 * want.norm(),
            "{got} vs {want}"
        );
        let open = Supply::new(70.7, f64::INFINITY, 3e-9).unwrap().z(w);
        assert!((open - zs).norm() <= 1e-15 * zs.norm());
        // a source resistance is one more path to small-signal ground
        let r = 2e6;
        let src = Supply::with_source(70.7, 6.4e9, 3e-9, r).unwrap().z(w);
        let want = 1.0 / (1.0 / zs + 1.0 / s.rpp + 1.0 / r);
        assert!(
            (src - want).norm() <= 1e-13 * want.norm(),
            "{src} vs {want}"
        );
        let only = Supply::with_source(70.7, f64::INFINITY, 3e-9, r)
            .unwrap()
            .z(w);
        assert!((only - 1.0 / (1.0 / zs + 1.0 / r)).norm() <= 1e-13 * only.norm());
        assert_eq!(
            Supply::with_source(1.0, 1e9, 1e-9, 0.0)
                .unwrap_err()
                .parameter(),
            "r_source"
        );
    }

    #[test]
    fn a1_supply_matches_exact_when_rpp_dominates() {
        // Rpp >> |Zs|: A1-10/14 are accurate; Rpp ~ |Zs|: they are not.
        let w = core::f64::consts::TAU * 1e3;
        let s = Supply::new(70.7, 6.4e9, 3e-9).unwrap();
        let (m, rho) = s.a1_magnitude_angle(w);
        let z = s.z(w);
        assert!(libm::fabs(m - z.norm()) <= 1e-4 * z.norm());
        assert!(libm::fabs(rho + libm::atan2(z.im, z.re)) <= 1e-4);
        let s = Supply::new(70.7, 53e3, 3e-9).unwrap();
        let (m, _) = s.a1_magnitude_angle(w);
        assert!(libm::fabs(m - s.z(w).norm()) > 0.2 * s.z(w).norm());
    }
}
