//! The measurement chain: validation, response, de-embedding, ADC conversions (conversions only).
use crate::error::shape_err;
use crate::error::IntoPyResult;
use numpy::{Complex64, PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use selfsense_core::chain::{Adc, Chain};

/// The chain fields in the order the Python dataclass passes them.
/// `bits` is taken as any integer and range-checked by the core (an `u32` here would turn
/// a negative or huge value into an `OverflowError` that names nothing).
pub(crate) type ChainArgs = (f64, f64, f64, f64, f64, i64, f64, f64);

pub(crate) fn chain(a: ChainArgs) -> PyResult<Chain> {
    let (gain, attenuation, cutoff, q, offset, bits, v_min, v_max) = a;
    let bits = u32::try_from(bits).map_err(|_| {
        crate::error::to_py(selfsense_core::CoreError::OutOfRange {
            name: "bits",
            value: bits as f64,
            rule: "1 <= bits <= 32",
            lo: 1.0,
            hi: 32.0,
        })
    })?;
    let c = Chain {
        gain,
        attenuation,
        cutoff,
        q,
        offset,
        adc: Adc { bits, v_min, v_max },
    };
    c.validate().py()?;
    Ok(c)
}

fn slice<'a, T: numpy::Element>(name: &str, a: &'a PyReadonlyArray1<'_, T>) -> PyResult<&'a [T]> {
    a.as_slice()
        .map_err(|e| shape_err(name, format!("{name}: {e} (pass a contiguous 1-D array)")))
}

fn check_f(f: f64) -> PyResult<()> {
    if f > 0.0 && f.is_finite() {
        Ok(())
    } else {
        Err(crate::error::to_py(selfsense_core::CoreError::OutOfRange {
            name: "f",
            value: f,
            rule: "0 < f < inf",
            lo: 0.0,
            hi: f64::INFINITY,
        }))
    }
}

/// Validate the chain fields; raise ``SelfsenseError`` naming the first bad one.
#[pyfunction]
fn validate_chain(c: ChainArgs) -> PyResult<()> {
    chain(c).map(|_| ())
}

/// Chain response (chain input to ADC pin, V/V) at each frequency of ``f`` (Hz).
#[pyfunction]
fn chain_response<'py>(
    py: Python<'py>,
    c: ChainArgs,
    f: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<Complex64>>> {
    let c = chain(c)?;
    let f = slice("f", &f)?;
    for &x in f {
        check_f(x)?;
    }
    Ok(PyArray1::from_iter(py, f.iter().map(|&x| c.response(x))))
}

/// Chain-input phasors (V) behind phasors measured in ADC codes at ``f`` (Hz).
#[pyfunction]
fn chain_deembed<'py>(
    py: Python<'py>,
    c: ChainArgs,
    codes: &Bound<'py, PyAny>,
    f: f64,
) -> PyResult<Bound<'py, PyArray1<Complex64>>> {
    let c = chain(c)?;
    check_f(f)?;
    let codes = crate::arrays::vector::<Complex64>("phasor_codes", codes)?;
    let codes = slice("phasor_codes", &codes)?;
    let out: Vec<Complex64> = codes.iter().map(|&z| c.input_phasor(z, f)).collect();
    // a finite phasor whose chain input is beyond the float64 range has no answer
    let finite = |z: &Complex64| z.re.is_finite() && z.im.is_finite();
    if let Some(index) = codes
        .iter()
        .zip(&out)
        .position(|(z, v)| finite(z) && !finite(v))
    {
        return Err(selfsense_core::CoreError::Overflow {
            name: "phasor_codes",
            index,
        })
        .py();
    }
    Ok(PyArray1::from_vec(py, out))
}

/// ADC-pin volts of each code.
#[pyfunction]
fn adc_volts<'py>(
    py: Python<'py>,
    c: ChainArgs,
    codes: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let c = chain(c)?;
    let codes = slice("codes", &codes)?;
    Ok(PyArray1::from_iter(
        py,
        codes.iter().map(|&x| c.adc.volts(x)),
    ))
}

/// Ideal ADC codes (rounded, clipped) of ADC-pin voltages.
#[pyfunction]
fn adc_quantize<'py>(
    py: Python<'py>,
    c: ChainArgs,
    v: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let c = chain(c)?;
    let v = slice("v", &v)?;
    Ok(PyArray1::from_iter(
        py,
        v.iter().map(|&x| c.adc.quantize(x)),
    ))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(validate_chain, m)?)?;
    m.add_function(wrap_pyfunction!(chain_response, m)?)?;
    m.add_function(wrap_pyfunction!(chain_deembed, m)?)?;
    m.add_function(wrap_pyfunction!(adc_volts, m)?)?;
    m.add_function(wrap_pyfunction!(adc_quantize, m)?)?;
    Ok(())
}
