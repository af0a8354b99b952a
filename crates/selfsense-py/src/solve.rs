//! Circuit validation, the forward model and the capacitance solves.
//!
//! The Python layer (`selfsense.solve`) hands the core's `Circuit` and `Supply` and 1-D
//! contiguous complex128 arrays (length 1 or n) here; this module borrows them, releases
//! the GIL for large inputs, calls the core and converts its errors.
use crate::board::{PyCircuit, PySupply};
use crate::demod::typed_arg;
use crate::error::IntoPyResult;
use crate::error::{param_err, shape_err};
use numpy::{Complex64, PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use selfsense_core::circuit::{Circuit, Supply};
use selfsense_core::solve::{ForwardOutput, FullOutput, Method, Network, Solver, Status, Unknown};

/// Inputs above this many elements are processed with the GIL released.
const RELEASE_GIL_ABOVE: usize = 4096;

fn slice<'a, T: numpy::Element>(name: &str, a: &'a PyReadonlyArray1<'_, T>) -> PyResult<&'a [T]> {
    a.as_slice()
        .map_err(|e| shape_err(name, format!("{name}: {e} (pass a contiguous 1-D array)")))
}

pub(crate) fn parse_method(method: &str, estimate: &str) -> PyResult<Method> {
    let unknown: Unknown = estimate
        .parse()
        .map_err(|e| param_err("estimate", format!("{e}, got {estimate:?}")))?;
    let m = match method.parse() {
        Ok(Method::Phasor(_)) => Method::Phasor(unknown),
        Ok(m) => m,
        Err(e) => return Err(param_err("method", format!("{e}, got {method:?}"))),
    };
    if unknown == Unknown::Rp && !matches!(m, Method::Phasor(_)) {
        return Err(param_err(
            "estimate",
            format!(
                "estimate='rp' needs method='phasor' (method {method:?} assumes a lossless dielectric)"
            ),
        ));
    }
    Ok(m)
}

/// The names of the solve status codes, indexed by code.
#[pyfunction]
fn solve_status_names() -> Vec<&'static str> {
    Status::ALL.iter().map(|s| s.name()).collect()
}

type Eight<'py> = [Bound<'py, PyArray1<Complex64>>; 8];

/// Exact forward model: ``(vm, vj, im, it, ia, va, vo, vm_hv)`` phasors (V, A, V/V) for each
/// ``ca`` (F);
/// ``vnet`` is ``(re, im)`` of the sine generator's phasor, V.
#[pyfunction]
#[pyo3(signature = (ca, circuit, supply, f, vnet))]
fn forward<'py>(
    py: Python<'py>,
    ca: PyReadonlyArray1<'py, f64>,
    circuit: &Bound<'_, PyAny>,
    supply: &Bound<'_, PyAny>,
    f: f64,
    vnet: (f64, f64),
) -> PyResult<Eight<'py>> {
    let circuit = typed_arg::<PyCircuit>(circuit, "circuit", "a selfsense.Circuit")?;
    let supply = typed_arg::<PySupply>(supply, "supply", "a selfsense.Supply")?;
    let vnet = Complex64::new(vnet.0, vnet.1);
    let net = Network::new(&circuit.0, &supply.0, f, vnet).py()?;
    let ca = slice("ca", &ca)?;
    let n = ca.len();
    let outs: Eight<'py> = core::array::from_fn(|_| PyArray1::<Complex64>::zeros(py, n, false));
    let mut rws: Vec<_> = outs.iter().map(|a| a.readwrite()).collect();
    let mut it = rws.iter_mut();
    let mut next = || -> PyResult<&mut [Complex64]> {
        it.next()
            .ok_or_else(|| shape_err("ca", "internal: output count"))?
            .as_slice_mut()
            .map_err(|e| shape_err("ca", e.to_string()))
    };
    let out = ForwardOutput {
        vm: next()?,
        vj: next()?,
        im: next()?,
        it: next()?,
        ia: next()?,
        va: next()?,
        vo: next()?,
        vm_hv: next()?,
    };
    if n > RELEASE_GIL_ABOVE {
        py.detach(|| net.forward_into(ca, out)).py()?;
    } else {
        net.forward_into(ca, out).py()?;
    }
    drop(rws);
    Ok(outs)
}

/// One measurement (``vnet``, ``vm`` as ``(re, im)``, V): ``(ca, rs, rp, tan_delta)``; raises ``SelfsenseError`` naming
/// ``vnet`` or ``vm`` when it has no solution.
#[pyfunction]
#[pyo3(signature = (vnet, vm, circuit, supply, f, method, estimate))]
fn solve_scalar(
    vnet: (f64, f64),
    vm: (f64, f64),
    circuit: &Bound<'_, PyAny>,
    supply: &Bound<'_, PyAny>,
    f: f64,
    method: &str,
    estimate: &str,
) -> PyResult<(f64, f64, f64, f64)> {
    let circuit = typed_arg::<PyCircuit>(circuit, "circuit", "a selfsense.Circuit")?;
    let supply = typed_arg::<PySupply>(supply, "supply", "a selfsense.Supply")?;
    let solver = solver(&circuit.0, &supply.0, f, method, estimate)?;
    let s = solver
        .solve_scalar(Complex64::new(vnet.0, vnet.1), Complex64::new(vm.0, vm.1))
        .py()?;
    Ok((s.ca, s.rs, s.rp, s.tan_delta))
}

/// The solver for a circuit (its Rp is what the solve estimates: taken as lossless) and
/// supply.
fn solver(
    circuit: &Circuit,
    supply: &Supply,
    f: f64,
    method: &str,
    estimate: &str,
) -> PyResult<Solver> {
    let circuit = Circuit {
        rp: f64::INFINITY,
        ..*circuit
    };
    Solver::new(&circuit, supply, f, parse_method(method, estimate)?).py()
}

/// Arrays: ``ca`` (``full=False``) or ``(ca, rs, rp, tan_delta, status)`` (``full=True``),
/// each of length ``n = max(len(vnet), len(vm))``; ``vnet``/``vm`` have length 1 or n.
#[pyfunction]
#[pyo3(signature = (vnet, vm, circuit, supply, f, method, estimate, full))]
#[allow(clippy::too_many_arguments)] // the Python signature: one argument per input
fn solve_array<'py>(
    py: Python<'py>,
    vnet: PyReadonlyArray1<'py, Complex64>,
    vm: PyReadonlyArray1<'py, Complex64>,
    circuit: &Bound<'_, PyAny>,
    supply: &Bound<'_, PyAny>,
    f: f64,
    method: &str,
    estimate: &str,
    full: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let circuit = typed_arg::<PyCircuit>(circuit, "circuit", "a selfsense.Circuit")?;
    let supply = typed_arg::<PySupply>(supply, "supply", "a selfsense.Supply")?;
    let solver = solver(&circuit.0, &supply.0, f, method, estimate)?;
    let (a, b) = (slice("vnet", &vnet)?, slice("vm", &vm)?);
    let n = if a.len() == 1 { b.len() } else { a.len() };
    let detach = n > RELEASE_GIL_ABOVE;
    let ca = PyArray1::<f64>::zeros(py, n, false);
    if !full {
        {
            let mut w = ca.readwrite();
            let dst = w
                .as_slice_mut()
                .map_err(|e| shape_err("ca", e.to_string()))?;
            if detach {
                py.detach(|| solver.solve_ca(a, b, dst)).py()?;
            } else {
                solver.solve_ca(a, b, dst).py()?;
            }
        }
        return Ok(ca.into_any());
    }
    let (rs_a, rp_a, td_a) = (
        PyArray1::<f64>::zeros(py, n, false),
        PyArray1::<f64>::zeros(py, n, false),
        PyArray1::<f64>::zeros(py, n, false),
    );
    let st = PyArray1::<u8>::zeros(py, n, false);
    {
        let (mut w0, mut w1, mut w2, mut w3, mut w4) = (
            ca.readwrite(),
            rs_a.readwrite(),
            rp_a.readwrite(),
            td_a.readwrite(),
            st.readwrite(),
        );
        let e = |e: numpy::AsSliceError| shape_err("ca", e.to_string());
        let out = FullOutput {
            ca: w0.as_slice_mut().map_err(e)?,
            rs: w1.as_slice_mut().map_err(e)?,
            rp: w2.as_slice_mut().map_err(e)?,
            tan_delta: w3.as_slice_mut().map_err(e)?,
            status: w4.as_slice_mut().map_err(e)?,
        };
        if detach {
            py.detach(|| solver.solve_full(a, b, out)).py()?;
        } else {
            solver.solve_full(a, b, out).py()?;
        }
    }
    Ok((ca, rs_a, rp_a, td_a, st).into_pyobject(py)?.into_any())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(solve_status_names, m)?)?;
    m.add_function(wrap_pyfunction!(forward, m)?)?;
    m.add_function(wrap_pyfunction!(solve_scalar, m)?)?;
    m.add_function(wrap_pyfunction!(solve_array, m)?)?;
    Ok(())
}
