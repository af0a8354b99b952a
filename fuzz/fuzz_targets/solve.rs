//! The capacitance solvers and the forward model on arbitrary circuits and phasors.
//!
//! Contract checked:
//! * `Solver::new` / `Network::new` succeed or name the bad parameter;
//! * every element is either `Ok` with a positive finite `Ca` (finite `Rs`, non-NaN `Rp`
//!   and tan δ) or a failing status with NaN outputs (never NaN under `Ok`);
//! * `solve_one`, `solve_ca` (vectorised, AVX2-dispatched), `solve_full` and
//!   `solve_scalar` agree element by element, bit for bit, broadcasting included;
//! * bad lengths are rejected with a `Shape` error, outputs untouched;
//! * the forward model on every accepted network (fields drawn over 1e-300..1e300 a
//!   quarter of the time) gives finite phasors, voltages at most |vnet| and currents at
//!   most |vnet|/Rm; on a physical circuit they obey Kirchhoff's laws; measurements are
//!   scaled by 2^-900 … 2^900;
//! * the low-signal gate: a dead Vm channel (noise 2^-1000 … 2^-10 of |vnet| in any
//!   direction) is among the draws, and the A1 chains refuse every measurement the exact
//!   phasor inversion refuses, with its status.
#![no_main]
use libfuzzer_sys::fuzz_target;
use num_complex::Complex64;
use selfsense_core::solve::{FullOutput, Method, Network, Solver, Status, Unknown};
use selfsense_fuzz::{any_complex, assert_named, check_solution, int_in, same};

fuzz_target!(|data: &[u8]| {
    let mut u = arbitrary::Unstructured::new(data);
    // fields drawn over 1e-300..1e300 a quarter of the time (issue 9 item 1)
    let circuit = selfsense_fuzz::wide_circuit(&mut u);
    let supply = selfsense_fuzz::wide_supply(&mut u);
    let f = selfsense_fuzz::wide(&mut u, 1.0, 1e8);
    let method = selfsense_fuzz::method(&mut u);
    let solver = match Solver::new(&circuit, &supply, f, method) {
        Ok(s) => s,
        Err(e) => {
            assert_named(&e);
            return;
        }
    };
    if std::env::var_os("FUZZ_DEBUG").is_some() {
        eprintln!("{circuit:?} {supply:?} f {f} {method:?}");
    }
    let n = int_in(&mut u, 0, 64);
    // Phasors: arbitrary bits, or near a physical measurement (forward model + noise).
    let net = Network::new(&circuit, &supply, f, Complex64::new(12.0, 0.0));
    let mut vnet = Vec::with_capacity(n);
    let mut vm = Vec::with_capacity(n);
    for _ in 0..n {
        if let (Ok(net), true) = (&net, u.ratio(1, 2).unwrap_or(false)) {
            let ca = selfsense_fuzz::wide(&mut u, 1e-15, 1e-3);
            let ca = if ca > 0.0 && ca.is_finite() { ca } else { 1e-9 };
            let p = net.phasors(ca);
            let eps = selfsense_fuzz::finite_f64(&mut u, 1e-3);
            // any magnitude of measurement: every solve depends on vm/vnet only
            let g = pow2(int_in(&mut u, 0, 1800) as i32 - 900);
            vnet.push(Complex64::new(12.0, 0.0) * g);
            vm.push(p.vm * (1.0 + eps) * g);
            check_bounds(&p, ca, circuit.rm);
            if physical_network(&circuit, &supply, f) {
                check_forward(&p, ca);
            }
        } else if u.ratio(1, 4).unwrap_or(false) {
            // a dead Vm channel: a few codes of noise, or a Vm tending to zero
            let g = pow2(-(int_in(&mut u, 10, 1000) as i32));
            let d = Complex64::new(
                selfsense_fuzz::finite_f64(&mut u, 1.0),
                selfsense_fuzz::finite_f64(&mut u, 1.0),
            );
            vnet.push(Complex64::new(12.0, 0.0));
            vm.push(d * 12.0 * g);
        } else {
            vnet.push(any_complex(&mut u));
            vm.push(any_complex(&mut u));
        }
    }
    let gate = match method {
        Method::A1 | Method::A1Printed => {
            Solver::new(&circuit, &supply, f, Method::Phasor(Unknown::Rs)).ok()
        }
        _ => None,
    };
    // Broadcasting: sometimes one of the inputs is a single element.
    let (bn, bm) = match u.arbitrary::<u8>().unwrap_or(0) % 4 {
        1 if n > 0 => (&vnet[..1], &vm[..]),
        2 if n > 0 => (&vnet[..], &vm[..1]),
        _ => (&vnet[..], &vm[..]),
    };
    let pick = |v: &[Complex64], i: usize| if v.len() == 1 { v[0] } else { v[i] };

    let mut ca = vec![-7.0; n];
    solver.solve_ca(bn, bm, &mut ca).expect("lengths broadcast");
    let (mut ca2, mut rs, mut rp, mut td) =
        (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut st = vec![255u8; n];
    solver
        .solve_full(
            bn,
            bm,
            FullOutput {
                ca: &mut ca2,
                rs: &mut rs,
                rp: &mut rp,
                tan_delta: &mut td,
                status: &mut st,
            },
        )
        .expect("lengths broadcast");
    for i in 0..n {
        let (a, b) = (pick(bn, i), pick(bm, i));
        let s = solver.solve_one(a, b);
        check_solution(&s);
        if let Some(g) = &gate {
            let gs = g.solve_one(a, b).status;
            if gs != Status::Ok {
                assert_eq!(s.status, gs, "the A1 chain passed what the gate refuses");
            }
        }
        assert!(
            same(s.ca, ca[i]),
            "solve_ca {} vs solve_one {}",
            ca[i],
            s.ca
        );
        assert!(
            same(s.ca, ca2[i])
                && same(s.rs, rs[i])
                && same(s.rp, rp[i])
                && same(s.tan_delta, td[i])
        );
        assert_eq!(st[i], s.status as u8);
        match solver.solve_scalar(a, b) {
            Ok(t) => {
                assert_eq!(s.status, Status::Ok);
                assert!(same(t.ca, s.ca));
            }
            Err(e) => {
                assert_ne!(s.status, Status::Ok, "scalar error {e} on an Ok element");
                assert!(matches!(e.parameter(), "vnet" | "vm"), "{e}");
            }
        }
    }
    // Wrong lengths are refused before anything is written.
    if n >= 2 {
        let mut short = vec![-7.0; n - 1];
        let e = solver
            .solve_ca(&vnet, &vm, &mut short)
            .expect_err("length mismatch accepted");
        assert_named(&e);
        assert!(
            short.iter().all(|&v| v == -7.0),
            "rejected call wrote output"
        );
        let mut st1 = vec![0u8; n - 1];
        let e = solver
            .solve_full(
                &vnet,
                &vm,
                FullOutput {
                    ca: &mut ca2,
                    rs: &mut rs,
                    rp: &mut rp,
                    tan_delta: &mut td,
                    status: &mut st1,
                },
            )
            .expect_err("status length mismatch accepted");
        assert_eq!(e.parameter(), "status");
    }
});

/// Inside the generators' physical ranges (validation accepts far more, e.g. 5e-324 Ω,
/// where the forward model's products may under- or overflow).
fn physical_network(
    c: &selfsense_core::circuit::Circuit,
    s: &selfsense_core::circuit::Supply,
    f: f64,
) -> bool {
    let inr = |v: f64, lo: f64, hi: f64| v >= lo && v <= hi;
    inr(c.rm, 1.0, 1e9)
        && inr(c.ct, 1e-15, 1e-6)
        && (c.rs == 0.0 || inr(c.rs, 1e-3, 1e7))
        && (c.rp == f64::INFINITY || inr(c.rp, 1e3, 1e15))
        && (s.rps == 0.0 || inr(s.rps, 1e-3, 1e6))
        && (s.rpp == f64::INFINITY || inr(s.rpp, 1e3, 1e13))
        && inr(s.cf, 1e-12, 1e-5)
        && inr(f, 1.0, 1e8)
}

/// `2^k` for `|k| <= 1000` (exact).
fn pow2(k: i32) -> f64 {
    let (mut v, mut k) = (1.0f64, k);
    while k > 0 {
        v *= 2.0;
        k -= 1;
    }
    while k < 0 {
        v *= 0.5;
        k += 1;
    }
    v
}

/// For every accepted network (any magnitudes) the forward model is finite: voltages at
/// most |vnet| = 12 V and currents at most |vnet|/Rm (a passive RC network).
fn check_bounds(p: &selfsense_core::solve::Phasors, ca: f64, rm: f64) {
    for z in [p.vm, p.vj, p.va, p.vo] {
        assert!(
            z.re.is_finite() && z.im.is_finite() && z.norm() <= 12.0 * (1.0 + 1e-12),
            "forward({ca:e}) voltage {z} in {p:?}"
        );
    }
    for z in [p.im, p.it, p.ia] {
        assert!(
            z.re.is_finite() && z.im.is_finite() && z.norm() <= 12.0 / rm * (1.0 + 1e-12),
            "forward({ca:e}) current {z} in {p:?}"
        );
    }
}

/// Kirchhoff's laws on the forward model's phasors (finite for a physical circuit).
fn check_forward(p: &selfsense_core::solve::Phasors, ca: f64) {
    for z in [p.vm, p.vj, p.im, p.it, p.ia, p.va, p.vo] {
        assert!(
            z.re.is_finite() && z.im.is_finite(),
            "forward({ca:e}) gave {p:?}"
        );
    }
    let vnet = Complex64::new(12.0, 0.0);
    assert!((p.vm + p.vj - vnet).norm() <= 1e-9 * 12.0, "KVL: {p:?}");
    let scale = p.im.norm() + p.it.norm() + p.ia.norm() + 1e-300;
    assert!((p.im - p.it - p.ia).norm() <= 1e-9 * scale, "KCL: {p:?}");
}
