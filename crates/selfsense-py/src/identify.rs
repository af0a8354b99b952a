//! `identify_impedance`: the multi-tone fit of `Rs`, `Ca`, `G` (conversions only).
use crate::error::shape_err;
use crate::error::IntoPyResult;
use numpy::{
    Complex64, PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use selfsense_core::identify::{FitOptions, FitOutput, FitStatus, Identifier, ParamStatus};

/// Fit ``Zt = Rs + 1/(G + j*2*pi*f*Ca)`` to the impedances of every window.
///
/// Low-level entry of :func:`selfsense.identify.identify_impedance` (which validates and
/// converts its arguments): ``f`` (K,) float64 Hz, ``zt`` (n, K) complex128 C-contiguous
/// ohms, ``sigma`` None, (K,) or (n, K) float64 ohms. Returns a dict of arrays ``rs``,
/// ``ca``, ``g`` (n,), ``cov`` (n, 3, 3), ``chi2`` (n,), ``iterations`` (n,) uint32,
/// ``held`` (n,) uint8, ``rs_status``, ``g_status`` (n,) uint8 (parameter statuses),
/// ``status`` (n,) uint8.
#[pyfunction]
#[pyo3(signature = (f, zt, sigma=None, nonnegative=true, max_iter=50, tol=1e-10, resolution=0.01))]
#[allow(clippy::too_many_arguments)] // the core's FitOptions, spelled out as keywords
fn identify_impedance<'py>(
    py: Python<'py>,
    f: PyReadonlyArray1<'py, f64>,
    zt: PyReadonlyArray2<'py, Complex64>,
    sigma: Option<PyReadonlyArray2<'py, f64>>,
    nonnegative: bool,
    max_iter: u32,
    tol: f64,
    resolution: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let omega: Vec<f64> = f
        .as_slice()?
        .iter()
        .map(|&x| x * core::f64::consts::TAU)
        .collect();
    let opts = FitOptions {
        nonnegative,
        max_iter,
        tol,
        resolution,
    };
    let id = Identifier::new(&omega, opts).py()?;
    let shape = zt.shape();
    let (n, k) = (shape[0], shape[1]);
    if k != id.tones() {
        return Err(shape_err(
            "zt",
            format!(
                "zt must be shaped (n, K) with K = {} tones, got {:?}",
                id.tones(),
                shape
            ),
        ));
    }
    let zs = zt
        .as_slice()
        .map_err(|_| shape_err("zt", "zt must be C-contiguous"))?;
    let sig = match &sigma {
        Some(s) => Some(
            s.as_slice()
                .map_err(|_| shape_err("sigma", "sigma must be C-contiguous"))?,
        ),
        None => None,
    };
    use crate::records::filled;
    let mut rs = filled("zt", n, 0.0)?;
    let mut ca = filled("zt", n, 0.0)?;
    let mut g = filled("zt", n, 0.0)?;
    let mut cov = filled("zt", n.saturating_mul(9), 0.0)?;
    let mut chi2 = filled("zt", n, 0.0)?;
    let mut iterations = filled("zt", n, 0u32)?;
    let mut held = filled("zt", n, 0u8)?;
    let mut status = filled("zt", n, 0u8)?;
    let mut rs_status = filled("zt", n, 0u8)?;
    let mut g_status = filled("zt", n, 0u8)?;
    let out = FitOutput {
        rs: &mut rs,
        ca: &mut ca,
        g: &mut g,
        cov: &mut cov,
        chi2: &mut chi2,
        iterations: &mut iterations,
        held: &mut held,
        rs_status: &mut rs_status,
        g_status: &mut g_status,
        status: &mut status,
    };
    if n * k > 4096 {
        py.detach(|| id.fit_windows(zs, sig, out)).py()?;
    } else {
        id.fit_windows(zs, sig, out).py()?;
    }
    let d = PyDict::new(py);
    d.set_item("rs", PyArray1::from_vec(py, rs))?;
    d.set_item("ca", PyArray1::from_vec(py, ca))?;
    d.set_item("g", PyArray1::from_vec(py, g))?;
    d.set_item("cov", PyArray1::from_vec(py, cov).reshape([n, 3, 3])?)?;
    d.set_item("chi2", PyArray1::from_vec(py, chi2))?;
    d.set_item("iterations", PyArray1::from_vec(py, iterations))?;
    d.set_item("held", PyArray1::from_vec(py, held))?;
    d.set_item("rs_status", PyArray1::from_vec(py, rs_status))?;
    d.set_item("g_status", PyArray1::from_vec(py, g_status))?;
    d.set_item("status", PyArray1::from_vec(py, status))?;
    Ok(d)
}

/// Names of the fit statuses in code order.
#[pyfunction]
fn fit_status_names() -> Vec<&'static str> {
    FitStatus::ALL.iter().map(|s| s.name()).collect()
}

/// Names of the parameter statuses (``rs_status``, ``g_status``) in code order.
#[pyfunction]
fn param_status_names() -> Vec<&'static str> {
    ParamStatus::ALL.iter().map(|s| s.name()).collect()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(identify_impedance, m)?)?;
    m.add_function(wrap_pyfunction!(fit_status_names, m)?)?;
    m.add_function(wrap_pyfunction!(param_status_names, m)?)?;
    Ok(())
}
