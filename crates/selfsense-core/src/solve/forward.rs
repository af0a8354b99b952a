//! The exact forward model: steady-state phasors of the network for a given Ca.
#![allow(clippy::neg_cmp_op_on_partial_ord)] // NaN must fail these checks: `!(x > 0.0)` is meant
use crate::circuit::{angular_frequency, Circuit, Supply};
use crate::error::{CoreError, Result};
use num_complex::Complex64;

/// The phasors of every branch of the network at the sensing frequency (V and A).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Phasors {
    /// Voltage across Rm, `Vnet − Vj`.
    pub vm: Complex64,
    /// Junction voltage (across Ct).
    pub vj: Complex64,
    /// Current through Rm, `Vm / Rm`.
    pub im: Complex64,
    /// Current through Ct, `jωCt·Vj`.
    pub it: Complex64,
    /// Current through the transducer and the supply, `Im − It`.
    pub ia: Complex64,
    /// Voltage across the transducer, `Ia·(Rs + (Ca ∥ Rp))`.
    pub va: Complex64,
    /// Sensing-frequency voltage at the supply output, `Ia·Zsup`.
    pub vo: Complex64,
}

/// The network at one frequency and drive: everything the forward model needs per element.
#[derive(Debug, Clone, Copy)]
pub struct Network {
    circuit: Circuit,
    omega: f64,
    zsup: Complex64,
    vnet: Complex64,
}

/// Output slices of [`Network::forward_into`], each as long as `ca`.
pub struct ForwardOutput<'a> {
    /// See [`Phasors::vm`].
    pub vm: &'a mut [Complex64],
    /// See [`Phasors::vj`].
    pub vj: &'a mut [Complex64],
    /// See [`Phasors::im`].
    pub im: &'a mut [Complex64],
    /// See [`Phasors::it`].
    pub it: &'a mut [Complex64],
    /// See [`Phasors::ia`].
    pub ia: &'a mut [Complex64],
    /// See [`Phasors::va`].
    pub va: &'a mut [Complex64],
    /// See [`Phasors::vo`].
    pub vo: &'a mut [Complex64],
}

impl Network {
    /// The network driven by the sine-generator phasor `vnet` (V) at `f` (Hz).
    ///
    /// # Errors
    /// Invalid circuit or supply fields, `f` not in `(0, ∞)`, or `vnet` not finite.
    pub fn new(circuit: &Circuit, supply: &Supply, f: f64, vnet: Complex64) -> Result<Self> {
        circuit.validate()?;
        supply.validate()?;
        let omega = angular_frequency(f)?;
        if !(vnet.re.is_finite() && vnet.im.is_finite()) {
            return Err(CoreError::NotFinite {
                name: "vnet",
                index: 0,
            });
        }
        Ok(Network {
            circuit: *circuit,
            omega,
            zsup: supply.z(omega),
            vnet,
        })
    }

    /// Phasors for one transducer capacitance `ca` (F, any positive value).
    #[inline]
    pub fn phasors(&self, ca: f64) -> Phasors {
        let c = &self.circuit;
        let za = c.z_transducer(ca, self.omega);
        let zb = za + self.zsup; // junction → transducer → supply → ground
        let yct = c.y_ct(self.omega);
        let yj = yct + zb.inv(); // admittance from the junction to ground
        let rmy = yj * c.rm;
        let d = rmy + 1.0;
        let vj = self.vnet / d;
        let vm = self.vnet * rmy / d; // not vnet − vj: no cancellation when Rm is small
        let ia = vj / zb;
        Phasors {
            vm,
            vj,
            im: vm / c.rm,
            it: yct * vj,
            ia,
            va: ia * za,
            vo: ia * self.zsup,
        }
    }

    /// Phasors for every element of `ca` (F), written into `out`.
    ///
    /// # Errors
    /// [`CoreError::Shape`] if an output slice is not as long as `ca`;
    /// [`CoreError::NotFinite`] / [`CoreError::OutOfRange`] naming `ca` for a NaN,
    /// infinite or non-positive capacitance (nothing is written then).
    pub fn forward_into(&self, ca: &[f64], out: ForwardOutput<'_>) -> Result<()> {
        let n = ca.len();
        for (what, len) in [
            ("vm", out.vm.len()),
            ("vj", out.vj.len()),
            ("im", out.im.len()),
            ("it", out.it.len()),
            ("ia", out.ia.len()),
            ("va", out.va.len()),
            ("vo", out.vo.len()),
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
        for (i, &c) in ca.iter().enumerate() {
            if !c.is_finite() {
                return Err(CoreError::NotFinite {
                    name: "ca",
                    index: i,
                });
            }
            if !(c > 0.0) {
                return Err(CoreError::range(
                    "ca",
                    c,
                    "0 < ca < inf",
                    0.0,
                    f64::INFINITY,
                ));
            }
        }
        for (i, &c) in ca.iter().enumerate() {
            let p = self.phasors(c);
            out.vm[i] = p.vm;
            out.vj[i] = p.vj;
            out.im[i] = p.im;
            out.it[i] = p.it;
            out.ia[i] = p.ia;
            out.va[i] = p.va;
            out.vo[i] = p.vo;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kirchhoff_holds() {
        let c = Circuit::new(31.1e3, 220e-12, 1.0, 1e9).unwrap();
        let s = Supply::new(70.7, 6.4e9, 3e-9).unwrap();
        let net = Network::new(&c, &s, 1e3, Complex64::new(12.0, 0.0)).unwrap();
        for ca in [10e-12, 200e-12, 1e-9, 100e-9] {
            let p = net.phasors(ca);
            let vnet = Complex64::new(12.0, 0.0);
            assert!((p.vm + p.vj - vnet).norm() <= 1e-14 * 12.0);
            assert!((p.im - p.it - p.ia).norm() <= 1e-14 * p.im.norm());
            assert!((p.va + p.vo - p.vj).norm() <= 1e-14 * p.vj.norm());
            // Ia through Rs + (Ca || Rp): Va = Ia*Rs + Vd with Vd*(jwCa + 1/Rp) = Ia - ...
            let w = core::f64::consts::TAU * 1e3;
            let vd = p.va - p.ia * c.rs;
            let back = vd * Complex64::new(1.0 / c.rp, w * ca);
            assert!((back - p.ia).norm() <= 1e-13 * p.ia.norm());
        }
    }

    #[test]
    fn bad_ca_is_named() {
        let c = Circuit::new(31.1e3, 220e-12, 1.0, f64::INFINITY).unwrap();
        let s = Supply::new(70.7, 6.4e9, 3e-9).unwrap();
        let net = Network::new(&c, &s, 1e3, Complex64::new(12.0, 0.0)).unwrap();
        let mut b = [Complex64::new(0.0, 0.0); 7 * 2];
        let (vm, r) = b.split_at_mut(2);
        let (vj, r) = r.split_at_mut(2);
        let (im, r) = r.split_at_mut(2);
        let (it, r) = r.split_at_mut(2);
        let (ia, r) = r.split_at_mut(2);
        let (va, vo) = r.split_at_mut(2);
        let e = net
            .forward_into(
                &[1e-9, -1e-9],
                ForwardOutput {
                    vm,
                    vj,
                    im,
                    it,
                    ia,
                    va,
                    vo,
                },
            )
            .unwrap_err();
        assert_eq!(e.parameter(), "ca");
        assert!(Network::new(&c, &s, 0.0, Complex64::new(12.0, 0.0)).is_err());
    }
}
