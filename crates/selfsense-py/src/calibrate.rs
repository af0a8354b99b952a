//! `CalibrationMap`: the core's calibration maps (polynomial, exponential, monotone cubic).
use crate::arrays::{contiguous_f64, detached_above, RELEASE_GIL_ABOVE};
use crate::error::IntoPyResult;
use crate::error::{param_err, shape_err};
use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use selfsense_core::calibrate::{
    CalibrationMap, Exponential, MonotoneCubic, Polynomial, MAX_KNOTS, MAX_ORDER,
};

/// A calibration map evaluated in the Rust core (real-time path).
///
/// Build with :meth:`polynomial`, :meth:`exponential` or :meth:`monotone`; call it on a
/// float or an array. :class:`selfsense.calibration.Calibration` fits one and wraps it.
///
/// Forms (``u = (x - centre) / scale``):
///
/// * polynomial: ``y = sum_k coeffs[k] * u**k`` (Horner), order <= ``MAX_ORDER`` (8);
/// * exponential: ``y = a + b * exp(c * u)``;
/// * monotone: piecewise cubic Hermite through up to ``MAX_KNOTS`` (32) knots, PCHIP
///   (Fritsch-Carlson) slopes unless given, linear extrapolation with the end slopes.
///
/// NaN in gives NaN out; a finite input whose value overflows float64 raises
/// ``OverflowRangeError`` (a ``SelfsenseError``) naming ``x`` and the element (``index``).
#[pyclass(name = "CalibrationMap", module = "selfsense._core", frozen)]
pub struct PyCalibrationMap {
    pub(crate) inner: CalibrationMap,
}

fn vec_of(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    let arr = contiguous_f64(name, obj, "cannot convert to a float64 array", |n, m| {
        param_err(n, m)
    })?;
    let arr = arr
        .call_method0("ravel")?
        .cast_into::<PyArrayDyn<f64>>()
        .map_err(|_| shape_err(name, format!("{name} must be a 1-D sequence of floats")))?;
    Ok(arr
        .readonly()
        .as_slice()
        .map_err(|e| shape_err(name, e.to_string()))?
        .to_vec())
}

#[pymethods]
impl PyCalibrationMap {
    /// Polynomial ``sum_k coeffs[k] * ((x - centre) / scale)**k`` (increasing powers).
    #[staticmethod]
    #[pyo3(signature = (coeffs, centre=0.0, scale=1.0))]
    fn polynomial(coeffs: &Bound<'_, PyAny>, centre: f64, scale: f64) -> PyResult<Self> {
        let c = vec_of("coeffs", coeffs)?;
        Ok(Self {
            inner: Polynomial::new(&c, centre, scale).py()?.into(),
        })
    }

    /// Exponential ``a + b * exp(c * (x - centre) / scale)``.
    #[staticmethod]
    #[pyo3(signature = (a, b, c, centre=0.0, scale=1.0))]
    fn exponential(a: f64, b: f64, c: f64, centre: f64, scale: f64) -> PyResult<Self> {
        Ok(Self {
            inner: Exponential::new(a, b, c, centre, scale).py()?.into(),
        })
    }

    /// Monotone cubic through knots ``(x, y)``; PCHIP slopes unless ``slopes`` is given.
    #[staticmethod]
    #[pyo3(signature = (x, y, slopes=None))]
    fn monotone(
        x: &Bound<'_, PyAny>,
        y: &Bound<'_, PyAny>,
        slopes: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let (x, y) = (vec_of("x", x)?, vec_of("y", y)?);
        let m = match slopes {
            Some(s) if !s.is_none() => MonotoneCubic::new(&x, &y, &vec_of("slopes", s)?),
            _ => MonotoneCubic::from_points(&x, &y),
        };
        Ok(Self {
            inner: m.py()?.into(),
        })
    }

    /// Evaluate at ``x`` (float, or array of any shape: returns a float64 array of that shape).
    fn __call__<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        if let Ok(v) = x.extract::<f64>() {
            if !x.hasattr("shape")? || x.getattr("shape")?.len()? == 0 {
                return Ok(self.inner.try_eval(v).py()?.into_pyobject(py)?.into_any());
            }
        }
        let arr = py
            .import("numpy")?
            .call_method1("array", (x, "float64"))
            .map_err(|e| param_err("x", format!("x: cannot convert to a float64 array: {e}")))?
            .cast_into::<PyArrayDyn<f64>>()
            .map_err(|_| param_err("x", "x must be a float or an array of floats"))?;
        {
            let mut rw = arr.readwrite();
            let n = rw.len();
            let s = rw
                .as_slice_mut()
                .map_err(|e| shape_err("x", e.to_string()))?;
            let inner = &self.inner;
            detached_above(py, n, RELEASE_GIL_ABOVE, || inner.eval_in_place(s)).py()?;
        }
        Ok(arr.into_any())
    }

    /// ``"polynomial"``, ``"exponential"`` or ``"monotone"``.
    #[getter]
    fn kind(&self) -> &'static str {
        match self.inner {
            CalibrationMap::Polynomial(_) => "polynomial",
            CalibrationMap::Exponential(_) => "exponential",
            CalibrationMap::Monotone(_) => "monotone",
        }
    }

    /// The parameters as a dict (the arguments of the constructor that made this map;
    /// the monotone form also gives its ``slopes``).
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        match &self.inner {
            CalibrationMap::Polynomial(p) => {
                d.set_item("coeffs", p.coeffs().to_vec())?;
                d.set_item("centre", p.centre())?;
                d.set_item("scale", p.scale())?;
            }
            CalibrationMap::Exponential(e) => {
                for (k, v) in [
                    ("a", e.a),
                    ("b", e.b),
                    ("c", e.c),
                    ("centre", e.centre),
                    ("scale", e.scale),
                ] {
                    d.set_item(k, v)?;
                }
            }
            CalibrationMap::Monotone(m) => {
                d.set_item("x", m.x().to_vec())?;
                d.set_item("y", m.y().to_vec())?;
                d.set_item("slopes", m.slopes().to_vec())?;
            }
        }
        Ok(d)
    }

    /// Pickle support: the constructor call that rebuilds this map exactly.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, pyo3::types::PyTuple>)> {
        let py = slf.py();
        let cls = slf.get_type();
        Ok(match &slf.get().inner {
            CalibrationMap::Polynomial(p) => (
                cls.getattr("polynomial")?,
                (p.coeffs().to_vec(), p.centre(), p.scale()).into_pyobject(py)?,
            ),
            CalibrationMap::Exponential(e) => (
                cls.getattr("exponential")?,
                (e.a, e.b, e.c, e.centre, e.scale).into_pyobject(py)?,
            ),
            CalibrationMap::Monotone(m) => (
                cls.getattr("monotone")?,
                (m.x().to_vec(), m.y().to_vec(), m.slopes().to_vec()).into_pyobject(py)?,
            ),
        })
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!(
            "CalibrationMap.{}(**{})",
            self.kind(),
            self.params(py)?.repr()?
        ))
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("CALIBRATION_MAX_ORDER", MAX_ORDER)?;
    m.add("CALIBRATION_MAX_KNOTS", MAX_KNOTS)?;
    m.add_class::<PyCalibrationMap>()
}
