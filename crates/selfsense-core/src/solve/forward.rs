//! The exact forward model: steady-state phasors of the network for a given Ca.
#![allow(clippy::neg_cmp_op_on_partial_ord)] // NaN must fail these checks: `!(x > 0.0)` is meant
use super::xrange::XComplex;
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
    /// The HV side's transfer into the network: Vm per volt of the HV source at this
    /// frequency (V/V), the source in series with the supply's output network `Zsup` at the
    /// transducer's far end (the simulator's model). By reciprocity `−Rm·Ia/Vnet`, i.e.
    /// `−Rm / ((1 + Rm·Yj)·(Za + Zsup))`; independent of `vnet`.
    pub vm_hv: Complex64,
}

/// The network at one frequency and drive: everything the forward model needs per element.
#[derive(Debug, Clone, Copy)]
pub struct Network {
    /// `Rm`, `Rs`, `1/Rp`, `ω`, `jωCt`, `Zsup` and `Vnet` in extended range, so that no
    /// intermediate of [`Network::phasors`] overflows or underflows.
    rm: XComplex,
    rs: XComplex,
    g: XComplex,
    omega: XComplex,
    yct: XComplex,
    zsup: XComplex,
    vnet: XComplex,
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
    /// See [`Phasors::vm_hv`].
    pub vm_hv: &'a mut [Complex64],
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
        // Every voltage is at most |vnet| and every current at most |vnet|/rm (a passive
        // RC network: the branch admittances all lie in the first quadrant); the currents
        // are representable for every ca exactly when that bound is.
        if !(vnet.norm() / circuit.rm).is_finite() {
            return Err(CoreError::range(
                "vnet",
                vnet.norm(),
                "|vnet| / rm <= f64::MAX (the currents, up to |vnet|/rm, must be representable)",
                0.0,
                f64::MAX * circuit.rm,
            ));
        }
        let omega = XComplex::real(omega);
        Ok(Network {
            rm: XComplex::real(circuit.rm),
            rs: XComplex::real(circuit.rs),
            g: if circuit.rp.is_finite() {
                XComplex::real(circuit.rp).inv()
            } else {
                XComplex::ZERO
            },
            omega,
            yct: omega.mul(XComplex::imag(circuit.ct)),
            zsup: supply.z_extended(omega),
            vnet: XComplex::new(vnet),
        })
    }

    /// Phasors for one transducer capacitance `ca` (F, any positive finite value).
    ///
    /// Evaluated in extended range ([`XComplex`]): every phasor is finite (tiny ones may
    /// round to subnormals or zero) for every valid network and `ca`.
    #[inline]
    pub fn phasors(&self, ca: f64) -> Phasors {
        let one = XComplex::real(1.0);
        // Za = Rs + 1/(1/Rp + jωCa): never a division by zero for ca > 0
        let za = self
            .rs
            .add(self.g.add(self.omega.mul(XComplex::imag(ca))).inv());
        let zb = za.add(self.zsup); // junction → transducer → supply → ground
        let yj = self.yct.add(zb.inv()); // admittance from the junction to ground
        let rmy = yj.mul(self.rm);
        let d = rmy.add(one);
        let vj = self.vnet.div(d);
        let vm = self.vnet.mul(rmy).div(d); // not vnet − vj: no cancellation when Rm is small
        let ia = vj.div(zb);
        Phasors {
            vm: vm.get(),
            vj: vj.get(),
            im: vm.div(self.rm).get(),
            it: self.yct.mul(vj).get(),
            ia: ia.get(),
            va: ia.mul(za).get(),
            vo: ia.mul(self.zsup).get(),
            vm_hv: self.rm.div(d.mul(zb)).mul(XComplex::real(-1.0)).get(),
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
            ("vm_hv", out.vm_hv.len()),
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
            out.vm_hv[i] = p.vm_hv;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hv_transfer_is_the_source_behind_the_supply_network() {
        // the HV source in series with Zsup drives a current through Zsup + Za into the
        // junction, which Rm ∥ Ct carries to ground: Vm = −Vj = −I·(Rm ∥ Zct)
        let c = Circuit::new(31.1e3, 220e-12, 50.0, 1e9).unwrap();
        let s = Supply::with_source(2650.0, 987.6e3, 3113e-12, 4e6).unwrap();
        for f in [1e3, 1.5e3, 10e3] {
            let w = core::f64::consts::TAU * f;
            let net = Network::new(&c, &s, f, Complex64::new(3.0, 1.0)).unwrap();
            for ca in [100e-12, 470e-12, 2e-9] {
                let za = c.rs + 1.0 / Complex64::new(1.0 / c.rp, w * ca);
                let zct = 1.0 / Complex64::new(0.0, w * c.ct);
                let zrm = zct * c.rm / (zct + c.rm);
                let want = -zrm / (s.z(w) + za + zrm);
                let got = net.phasors(ca).vm_hv;
                assert!(
                    (got - want).norm() <= 1e-13 * want.norm(),
                    "{f} {ca}: {got} {want}"
                );
            }
        }
    }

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
        let mut b = [Complex64::new(0.0, 0.0); 8 * 2];
        let (vm, r) = b.split_at_mut(2);
        let (vj, r) = r.split_at_mut(2);
        let (im, r) = r.split_at_mut(2);
        let (it, r) = r.split_at_mut(2);
        let (ia, r) = r.split_at_mut(2);
        let (va, r) = r.split_at_mut(2);
        let (vo, vm_hv) = r.split_at_mut(2);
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
                    vm_hv,
                },
            )
            .unwrap_err();
        assert_eq!(e.parameter(), "ca");
        assert!(Network::new(&c, &s, 0.0, Complex64::new(12.0, 0.0)).is_err());
    }
}
