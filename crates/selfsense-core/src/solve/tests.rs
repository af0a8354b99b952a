use super::*;
use crate::circuit::{Circuit, Supply};

const INF: f64 = f64::INFINITY;

fn c(re: f64, im: f64) -> Complex64 {
    Complex64::new(re, im)
}

/// (circuit, supply, f, Ca) cases: the notes' −35 % example, the authors' values, Rs > Xca.
fn cases() -> [(Circuit, Supply, f64, f64); 4] {
    [
        (
            Circuit::new(100e3, 220e-12, 10e3, INF).unwrap(),
            Supply::new(1e3, 1e9, 10e-9).unwrap(),
            1e3,
            1e-9,
        ),
        (
            Circuit::new(31.1e3, 220e-12, 1.0, INF).unwrap(),
            Supply::new(70.7, 6.4e9, 3000e-12).unwrap(),
            1e3,
            500e-12,
        ),
        (
            Circuit::new(31.1e3, 220e-12, 10e3, INF).unwrap(),
            Supply::new(70.7, 6.4e9, 1e-6).unwrap(),
            1e3,
            100e-9,
        ),
        (
            Circuit::new(1e6, 1e-9, 0.0, INF).unwrap(),
            Supply::new(0.0, 1e6, 1e-7).unwrap(),
            10e3,
            50e-12,
        ),
    ]
}

fn measure(ci: &Circuit, s: &Supply, f: f64, ca: f64) -> (Complex64, Complex64) {
    let vnet = c(12.0, 0.0);
    let p = Network::new(ci, s, f, vnet).unwrap().phasors(ca);
    (vnet, p.vm)
}

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

#[test]
fn exact_methods_round_trip() {
    for (ci, s, f, ca) in cases() {
        let (vnet, vm) = measure(&ci, &s, f, ca);
        for m in [Method::Phasor(Unknown::Rs), Method::A1Exact] {
            let sol = Solver::new(&ci, &s, f, m).unwrap().solve_one(vnet, vm);
            assert_eq!(sol.status, Status::Ok, "{m:?}");
            assert!(rel(sol.ca, ca) < 1e-11, "{m:?}: {} vs {ca}", sol.ca);
            assert!(
                (sol.rs - ci.rs).abs() < 1e-6 * (ci.rs + 1.0),
                "{m:?}: rs {}",
                sol.rs
            );
        }
    }
}

#[test]
fn phasor_recovers_rp_and_tan_delta_when_rs_is_known() {
    let ci = Circuit::new(31.1e3, 220e-12, 50.0, 20e6).unwrap();
    let s = Supply::new(70.7, 6.4e9, 3000e-12).unwrap();
    let (vnet, vm) = measure(&ci, &s, 1e3, 400e-12);
    let sol = Solver::new(&ci, &s, 1e3, Method::Phasor(Unknown::Rp))
        .unwrap()
        .solve_one(vnet, vm);
    assert_eq!(sol.status, Status::Ok);
    assert!(rel(sol.ca, 400e-12) < 1e-10);
    assert!(rel(sol.rp, 20e6) < 1e-9);
    let w = core::f64::consts::TAU * 1e3;
    assert!(rel(sol.tan_delta, 1.0 / (w * 400e-12 * 20e6)) < 1e-9);
}

#[test]
fn printed_a1_reproduces_the_notes_minus_35_percent() {
    let (ci, s, f, ca) = cases()[0];
    let (vnet, vm) = measure(&ci, &s, f, ca);
    let printed = Solver::new(&ci, &s, f, Method::A1Printed)
        .unwrap()
        .solve_one(vnet, vm);
    assert_eq!(printed.status, Status::Ok);
    let e = printed.ca / ca - 1.0;
    assert!((e + 0.3507).abs() < 5e-4, "printed error {e}");
    // Corrected A1-3/A1-7: only the A1-10/14 approximation is left (Rpp >> |Zs| here).
    let a1 = Solver::new(&ci, &s, f, Method::A1)
        .unwrap()
        .solve_one(vnet, vm);
    let e = a1.ca / ca - 1.0;
    assert!(e.abs() < 1e-5 && e.abs() > 1e-8, "a1 error {e}");
}

#[test]
fn a1_eq18_takes_the_wrong_root_when_rs_exceeds_xca() {
    let (ci, s, f, ca) = cases()[2]; // Xca = 1.6 kOhm < Rs = 10 kOhm
    let (vnet, vm) = measure(&ci, &s, f, ca);
    let a1 = Solver::new(&ci, &s, f, Method::A1)
        .unwrap()
        .solve_one(vnet, vm);
    let xca = 1.0 / (core::f64::consts::TAU * f * ca);
    // The '+' root of X² − A·X + Rs² = 0 is Rs²/Xca instead of Xca.
    assert!(
        rel(a1.ca, ca * xca * xca / (ci.rs * ci.rs)) < 1e-3,
        "{}",
        a1.ca
    );
}

#[test]
fn bad_measurements_give_nan_and_a_status() {
    let (ci, s, f, ca) = cases()[1];
    let (vnet, vm) = measure(&ci, &s, f, ca);
    let inputs = [
        (c(f64::NAN, 0.0), vm, Status::NotFinite),
        (vnet, c(0.0, INF), Status::NotFinite),
        (c(0.0, 0.0), vm, Status::NoSignal),
        (vnet, vnet, Status::VmNotBelowVnet),
        (vnet, c(0.0, 13.0), Status::VmNotBelowVnet),
        (vnet, c(0.0, 0.0), Status::ZeroCurrent),
        (vnet, vm.conj(), Status::NotCapacitive),
    ];
    for m in [
        Method::Phasor(Unknown::Rs),
        Method::Phasor(Unknown::Rp),
        Method::A1Exact,
        Method::A1,
        Method::A1Printed,
    ] {
        let solver = Solver::new(&ci, &s, f, m).unwrap();
        for (a, b, want) in inputs {
            let sol = solver.solve_one(a, b);
            if want == Status::NotCapacitive && matches!(m, Method::A1 | Method::A1Printed) {
                // The asin chain stops earlier on an inductive reading.
                assert_ne!(sol.status, Status::Ok, "{m:?}");
            } else {
                assert_eq!(sol.status, want, "{m:?} {a} {b}");
            }
            assert!(
                sol.ca.is_nan() && sol.rs.is_nan() && sol.rp.is_nan() && sol.tan_delta.is_nan()
            );
        }
    }
}

#[test]
fn scalar_mode_names_the_parameter() {
    let (ci, s, f, ca) = cases()[1];
    let (vnet, vm) = measure(&ci, &s, f, ca);
    let solver = Solver::new(&ci, &s, f, Method::Phasor(Unknown::Rs)).unwrap();
    assert_eq!(
        solver
            .solve_scalar(c(f64::NAN, 0.0), vm)
            .unwrap_err()
            .parameter(),
        "vnet"
    );
    assert_eq!(
        solver
            .solve_scalar(vnet, c(f64::NAN, 0.0))
            .unwrap_err()
            .parameter(),
        "vm"
    );
    assert_eq!(
        solver
            .solve_scalar(c(0.0, 0.0), vm)
            .unwrap_err()
            .parameter(),
        "vnet"
    );
    let e = solver.solve_scalar(vnet, vnet).unwrap_err();
    assert!(
        matches!(e, CoreError::NonPhysical { name: "vm", .. }),
        "{e}"
    );
    assert!(rel(solver.solve_scalar(vnet, vm).unwrap().ca, ca) < 1e-12);
    assert_eq!(
        Solver::new(&ci, &s, f64::NAN, Method::A1)
            .unwrap_err()
            .parameter(),
        "f"
    );
}

#[test]
fn arrays_broadcast_and_check_lengths() {
    let (ci, s, f, _) = cases()[1];
    let caps = [100e-12, 300e-12, 1e-9];
    let net = Network::new(&ci, &s, f, c(12.0, 0.0)).unwrap();
    let vm: [Complex64; 3] = core::array::from_fn(|i| net.phasors(caps[i]).vm);
    let solver = Solver::new(&ci, &s, f, Method::A1Exact).unwrap();
    let mut ca = [0.0; 3];
    solver.solve_ca(&[c(12.0, 0.0)], &vm, &mut ca).unwrap();
    for (a, b) in ca.iter().zip(caps) {
        assert!(rel(*a, b) < 1e-12);
    }
    let (mut rs, mut rp, mut td, mut st) = ([0.0; 3], [0.0; 3], [0.0; 3], [9u8; 3]);
    let vm_bad = [vm[0], c(f64::NAN, 0.0), vm[2]];
    solver
        .solve_full(
            &[c(12.0, 0.0)],
            &vm_bad,
            FullOutput {
                ca: &mut ca,
                rs: &mut rs,
                rp: &mut rp,
                tan_delta: &mut td,
                status: &mut st,
            },
        )
        .unwrap();
    assert_eq!(st, [0, Status::NotFinite as u8, 0]);
    assert!(ca[1].is_nan() && rel(ca[2], caps[2]) < 1e-12);
    let e = solver
        .solve_ca(&[c(12.0, 0.0); 2], &vm, &mut ca)
        .unwrap_err();
    assert_eq!(e.parameter(), "vnet");
}

#[test]
fn a1_exact_equals_phasor_over_a_pseudo_random_grid() {
    // Deterministic LCG over the whole parameter ranges; well-conditioned draws only (see
    // docs/a1-derivation.md §6 for the condition number; here: Ca's branch carries a
    // non-negligible share of Im and the transducer dominates the branch voltage).
    let mut state: u64 = 0x2545_F491_4F6C_DD1D;
    let mut u = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let log =
        |u: f64, lo: f64, hi: f64| libm::exp(libm::log(lo) + u * (libm::log(hi) - libm::log(lo)));
    let mut checked = 0;
    for _ in 0..20000 {
        let ci = Circuit::new(log(u(), 1e3, 1e7), 220e-12, u() * 1e5, INF).unwrap();
        let s = Supply::new(u() * 1e3, log(u(), 1e6, 1e11), log(u(), 1e-10, 1e-6)).unwrap();
        let f = log(u(), 100.0, 1e5);
        let ca = log(u(), 10e-12, 100e-9);
        let p = Network::new(&ci, &s, f, c(1.0, 0.0)).unwrap().phasors(ca);
        let kappa = (1.0 / p.vj.norm())
            * (p.im.norm() / p.ia.norm())
            * (p.vj.norm() / p.va.norm())
            * (p.va.norm() / (p.va / p.ia).im.abs() / p.ia.norm());
        if kappa > 1e5 {
            continue;
        }
        checked += 1;
        let a = Solver::new(&ci, &s, f, Method::A1Exact)
            .unwrap()
            .solve_one(c(1.0, 0.0), p.vm);
        let b = Solver::new(&ci, &s, f, Method::Phasor(Unknown::Rs))
            .unwrap()
            .solve_one(c(1.0, 0.0), p.vm);
        assert!(
            rel(a.ca, ca) < 1e-9 && rel(b.ca, ca) < 1e-9,
            "{ci:?} {s:?} f={f} ca={ca}: {} {}",
            a.ca,
            b.ca
        );
    }
    assert!(checked > 5000, "only {checked} well-conditioned draws");
}

#[test]
fn screening_is_scale_free() {
    // |vm| < |vnet| decided correctly from 1e-320 to 1e308 (no under/overflow of squares).
    for k in [1e-320, 1e-300, 1e-160, 1.0, 1e160, 1e300, 1.5e308] {
        let vnet = c(k, 0.0);
        assert_ne!(screen(vnet, c(0.0, 0.9 * k)), Status::VmNotBelowVnet, "{k}");
        assert_eq!(screen(vnet, c(0.0, 1.1 * k)), Status::VmNotBelowVnet, "{k}");
        if k > 1e-300 {
            // (0.6k, 0.8k) has the modulus of k up to rounding, which goes upwards here.
            assert_eq!(
                screen(c(0.0, k), c(0.6 * k, 0.8 * k)),
                Status::VmNotBelowVnet,
                "{k} equal moduli"
            );
        }
    }
    assert_eq!(
        screen(c(f64::MAX, 0.0), c(f64::INFINITY, 0.0)),
        Status::NotFinite
    );
}

/// Fuzz finding (solve target, 300 s run): with `rps = f64::MAX` the exact A1 chain and
/// the phasor solve returned `Ok` with `rs = -inf`; an overflowed Rs is now
/// `NotCapacitive`, like an overflowed Ca.
#[test]
fn overflowed_rs_is_not_ok() {
    let ci = Circuit::new(
        2.0,
        1.779881399417088e-13,
        0.0010000000000000002,
        f64::INFINITY,
    )
    .unwrap();
    let s = Supply::new(f64::MAX, f64::INFINITY, 2.3561147386846487e-12).unwrap();
    let f = 18985908.020413388;
    for method in [Method::A1Exact, Method::Phasor(Unknown::Rs)] {
        let solver = Solver::new(&ci, &s, f, method).unwrap();
        for k in 0..64 {
            let vm = Complex64::from_polar(12.0 * (k as f64 + 0.5) / 64.0, 0.1 * k as f64 - 3.0);
            let sol = solver.solve_one(c(12.0, 0.0), vm);
            if sol.status == Status::Ok {
                assert!(
                    sol.rs.is_finite() && sol.ca.is_finite(),
                    "{method:?} {vm}: {sol:?}"
                );
            } else {
                assert!(sol.rs.is_nan() && sol.ca.is_nan());
            }
        }
    }
}

/// Configurations that validate must not compute garbage: with one field of
/// the seed network at an absurd but valid magnitude (Rps = 1e200 Ω, Rpp = 1e-300 Ω,
/// Cf = 1e-300 F, Ct = 1e300 F, f = 1e-300 Hz, Ca = 1e-300 F, ...) the forward model gave
/// NaN or infinite phasors without an error. Evaluated in extended range now: every phasor
/// is finite, voltages are at most |vnet| and currents at most |vnet|/Rm (a passive RC
/// network), and Kirchhoff's laws hold.
#[test]
fn forward_is_finite_for_networks_of_any_magnitude() {
    let vnet = c(12.0, 0.0);
    let (ci0, s0, f0, ca0) = (Circuit::SEED, Supply::SEED, 1e3, 470e-12);
    for e in [-300.0, -200.0, -100.0, 100.0, 200.0, 300.0] {
        let x = 10f64.powf(e);
        let mut cases = vec![];
        for k in 0..8 {
            let (mut ci, mut s, mut f, mut ca) = (ci0, s0, f0, ca0);
            match k {
                0 => ci.rm = x,
                1 => ci.ct = x,
                2 => ci.rs = x,
                3 => ci.rp = x,
                4 => s.rps = x,
                5 => s.rpp = x,
                6 => s.cf = x,
                _ => f = x,
            }
            cases.push((ci, s, f, ca));
            ca = x;
            cases.push((ci0, s0, f0, ca));
        }
        for (ci, s, f, ca) in cases {
            let net = match Network::new(&ci, &s, f, vnet) {
                Ok(n) => n,
                Err(err) => {
                    // only |vnet|/rm or 2πf beyond f64::MAX are refused
                    assert!(matches!(err.parameter(), "vnet" | "f"), "{err}");
                    assert!(ci.rm < 1e-290 || f > 1e290, "{ci:?} {f}: {err}");
                    continue;
                }
            };
            let p = net.phasors(ca);
            let what = format!("{ci:?} {s:?} f {f:e} ca {ca:e}: {p:?}");
            for v in [p.vm, p.vj, p.va, p.vo] {
                assert!(v.re.is_finite() && v.im.is_finite(), "{what}");
                assert!(v.norm() <= 12.0 * (1.0 + 1e-12), "{what}");
            }
            for i in [p.im, p.it, p.ia] {
                assert!(i.re.is_finite() && i.im.is_finite(), "{what}");
                assert!(i.norm() <= 12.0 / ci.rm * (1.0 + 1e-12), "{what}");
            }
            assert!((p.vm + p.vj - vnet).norm() <= 1e-12 * 12.0, "KVL {what}");
            let scale = p.im.norm();
            assert!((p.im - p.it - p.ia).norm() <= 1e-12 * scale, "KCL {what}");
        }
    }
}

/// The currents of a network are bounded by |vnet|/rm only: beyond f64::MAX there is no
/// finite answer, and `Network::new` names `vnet` with the allowed range.
#[test]
fn network_refuses_currents_beyond_the_float_range() {
    let ci = Circuit::new(1e-300, 220e-12, 1.0, INF).unwrap();
    let e = Network::new(&ci, &Supply::SEED, 1e3, c(1e10, 0.0)).unwrap_err();
    assert_eq!(e.parameter(), "vnet");
    assert!(format!("{e}").contains("|vnet| / rm"), "{e}");
    assert!(Network::new(&ci, &Supply::SEED, 1e3, c(1e-10, 0.0)).is_ok());
}

/// Constants that no measurement can survive (1/Rm, 2πf·Ct, |Zsup| or 2πf beyond the
/// float range) made every element fail with a misleading status (`NotCapacitive`); they
/// are the configuration's error, named with the range the other fields allow.
#[test]
fn solver_refuses_constants_beyond_the_float_range() {
    let seed = (Circuit::SEED, Supply::SEED);
    let m = Method::Phasor(Unknown::Rs);
    let err = |ci: Circuit, s: Supply, f: f64, m: Method| Solver::new(&ci, &s, f, m).unwrap_err();
    let e = err(
        Circuit {
            rm: 1e-310,
            ..seed.0
        },
        seed.1,
        1e3,
        m,
    );
    assert!(
        matches!(e, CoreError::OutOfRange { name: "rm", lo, .. } if lo == 1.0 / f64::MAX),
        "{e}"
    );
    let e = err(
        Circuit {
            ct: 1e300,
            ..seed.0
        },
        seed.1,
        1e10,
        m,
    );
    assert!(
        matches!(e, CoreError::OutOfRange { name: "ct", hi, .. } if (hi / (f64::MAX / (core::f64::consts::TAU * 1e10)) - 1.0).abs() < 1e-15),
        "{e}"
    );
    let open = Supply { rpp: INF, ..seed.1 };
    let e = err(
        seed.0,
        Supply { cf: 1e-300, ..open },
        1e-10,
        Method::A1Exact,
    );
    assert_eq!(e.parameter(), "cf", "{e}");
    let e = err(seed.0, seed.1, 1e308, m);
    assert!(
        matches!(e, CoreError::OutOfRange { name: "f", hi, .. } if hi == f64::MAX / core::f64::consts::TAU),
        "{e}"
    );
    // the same fields one step inside their range are solved
    assert!(Solver::new(
        &Circuit {
            rm: 1e-300,
            ..seed.0
        },
        &seed.1,
        1e3,
        m
    )
    .is_ok());
    assert!(Solver::new(
        &seed.0,
        &Supply {
            cf: 1e-300,
            ..seed.1
        },
        1e-10,
        m
    )
    .is_ok());
}

/// Every solve depends on vm/vnet only, but measurements near 1e±160 V failed
/// (`ZeroCurrent`, `NotCapacitive`) where the squares under- or overflowed. The scaled
/// kernel that reruns them gives the plain kernel's result of the unscaled measurement to
/// an ulp or two (the same arithmetic up to exact powers of two, but for the `Phasor(Rp)`
/// inversion's order of operations).
#[test]
fn measurements_of_any_magnitude_solve_alike() {
    let (ci, s, f, ca) = cases()[1];
    let (vnet, vm) = measure(&ci, &s, f, ca);
    for m in [
        Method::Phasor(Unknown::Rs),
        Method::Phasor(Unknown::Rp),
        Method::A1Exact,
        Method::A1,
    ] {
        let solver = Solver::new(&ci, &s, f, m).unwrap();
        let want = solver.solve_one(vnet, vm);
        assert_eq!(want.status, Status::Ok, "{m:?}");
        for k in [-1000, -900, -600, -300, 300, 600, 1000] {
            let g = libm::scalbn(1.0, k);
            let got = solver.solve_one(vnet * g, vm * g);
            assert_eq!(got.status, Status::Ok, "{m:?} 2^{k}");
            assert!(
                rel(got.ca, want.ca) <= 4.0 * f64::EPSILON,
                "{m:?} 2^{k}: {} vs {}",
                got.ca,
                want.ca
            );
            assert!(
                rel(got.rs, want.rs) <= 4.0 * f64::EPSILON,
                "{m:?} 2^{k}: {} vs {}",
                got.rs,
                want.rs
            );
        }
    }
}

/// With Rm = 1e-300 Ω the measured Vm is ~1e-305 V: `A1Exact` squared it to 0 (every
/// element `NotCapacitive`) and the A1 chain took θ from a subnormal product. Vm is scaled
/// near 1 for both now; `A1Exact` recovers Ca as the phasor solve does.
#[test]
fn a_tiny_vm_keeps_its_digits_in_the_a1_chains() {
    let ci = Circuit {
        rm: 1e-300,
        ..Circuit::SEED
    };
    let s = Supply::SEED;
    let (vnet, vm) = measure(&ci, &s, 1e3, 470e-12);
    assert!(vm.norm() < 1e-290, "{vm}");
    for m in [Method::A1Exact, Method::Phasor(Unknown::Rs)] {
        let sol = Solver::new(&ci, &s, 1e3, m).unwrap().solve_one(vnet, vm);
        assert_eq!(sol.status, Status::Ok, "{m:?}");
        assert!(rel(sol.ca, 470e-12) < 1e-9, "{m:?}: {}", sol.ca);
    }
    // the A1 chain (printed supply terms, biased) agrees with itself at an ordinary Rm
    let a1 = |rm: f64| {
        let ci = Circuit {
            rm,
            ..Circuit::SEED
        };
        let (vnet, vm) = measure(&ci, &s, 1e3, 470e-12);
        Solver::new(&ci, &s, 1e3, Method::A1)
            .unwrap()
            .solve_one(vnet, vm)
    };
    let (tiny, small) = (a1(1e-300), a1(1e-3));
    assert_eq!(tiny.status, Status::Ok);
    assert!(rel(tiny.ca, small.ca) < 1e-9, "{} vs {}", tiny.ca, small.ca);
}

/// `solve_ca` runs the plain kernel over the array and reruns by `solve_one` the elements
/// it could not keep in range: a mixed array gives each element what `solve_one` gives,
/// bit for bit, and the ordinary elements what the plain kernel gives.
#[test]
fn solve_ca_reruns_out_of_range_elements_like_solve_one() {
    let (ci, s, f, ca) = cases()[1];
    let (vnet, vm) = measure(&ci, &s, f, ca);
    let g = libm::scalbn(1.0, -1000);
    let vn = [vnet, vnet * g, vnet, c(f64::NAN, 0.0), vnet * (1.0 / g)];
    let vms = [vm, vm * g, vm * 1.01, vm, vm * (1.0 / g)];
    for m in [
        Method::Phasor(Unknown::Rs),
        Method::Phasor(Unknown::Rp),
        Method::A1Exact,
    ] {
        let solver = Solver::new(&ci, &s, f, m).unwrap();
        let mut out = [0.0; 5];
        solver.solve_ca(&vn, &vms, &mut out).unwrap();
        for i in 0..5 {
            let one = solver.solve_one(vn[i], vms[i]);
            assert_eq!(out[i].to_bits(), one.ca.to_bits(), "{m:?} element {i}");
        }
        assert!(out[3].is_nan());
        assert!(
            rel(out[1], out[0]) <= 4.0 * f64::EPSILON && rel(out[4], out[0]) <= 4.0 * f64::EPSILON,
            "{m:?} {out:?}"
        );
    }
}
