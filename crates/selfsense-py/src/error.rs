//! The one mapping from [`CoreError`] (and the binding's own checks) to the exception
//! hierarchy of `selfsense.errors`.
//!
//! The classes are defined in Python (`python/selfsense/errors.py`) and imported here, so
//! `selfsense._core.SelfsenseError is selfsense.errors.SelfsenseError`. Every exception is
//! built by calling its class with the message and the keyword arguments `parameter`,
//! `value` and `index`, exactly as Python code raises them.
use pyo3::import_exception;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use pyo3::PyTypeInfo;
use selfsense_core::CoreError;

import_exception!(selfsense.errors, SelfsenseError);
import_exception!(selfsense.errors, ParameterError);
import_exception!(selfsense.errors, ShapeError);
import_exception!(selfsense.errors, NonPhysicalError);
import_exception!(selfsense.errors, OverflowRangeError);
import_exception!(selfsense.errors, StateError);
import_exception!(selfsense.errors, ParameterTypeError);
import_exception!(selfsense.errors, UnknownNameError);
import_exception!(selfsense.errors, AllocationError);

/// An instance of exception class `T` with `message` and the attributes set.
fn build<T: PyTypeInfo>(
    message: String,
    parameter: Option<&str>,
    value: Option<f64>,
    index: Option<usize>,
) -> PyErr {
    Python::attach(|py| {
        let make = || -> PyResult<PyErr> {
            let kw = PyDict::new(py);
            kw.set_item("parameter", parameter)?;
            kw.set_item("value", value)?;
            kw.set_item("index", index)?;
            let e = T::type_object(py).call((message.as_str(),), Some(&kw))?;
            Ok(PyErr::from_value(e))
        };
        make().unwrap_or_else(|e| e)
    })
}

/// A `ParameterError` (a `ValueError`): `parameter`'s value is not allowed.
pub fn param_err(parameter: &str, message: impl Into<String>) -> PyErr {
    build::<ParameterError>(message.into(), Some(parameter), None, None)
}

/// A `ShapeError`: an array argument has the wrong shape, dimension or layout.
pub fn shape_err(parameter: &str, message: impl Into<String>) -> PyErr {
    build::<ShapeError>(message.into(), Some(parameter), None, None)
}

/// A `ParameterTypeError` (a `TypeError`): `parameter` has the wrong type.
pub fn type_err(parameter: &str, message: impl Into<String>) -> PyErr {
    build::<ParameterTypeError>(message.into(), Some(parameter), None, None)
}

/// An `UnknownNameError` (a `KeyError`): a key or name selfsense does not know.
pub fn unknown_name(parameter: &str, message: impl Into<String>) -> PyErr {
    build::<UnknownNameError>(message.into(), Some(parameter), None, None)
}

/// An `AllocationError` (a `MemoryError`): an output sized by `parameter` cannot be stored.
pub fn alloc_err(parameter: &str, message: impl Into<String>) -> PyErr {
    build::<AllocationError>(message.into(), Some(parameter), None, None)
}

/// `e` as the exception of its kind, the message prefixed by `prefix` (`""`: none).
fn convert(e: CoreError, prefix: &str) -> PyErr {
    let msg = format!("{prefix}{e}");
    let p = Some(e.parameter());
    match e {
        CoreError::OutOfRange { value, .. } => build::<ParameterError>(msg, p, Some(value), None),
        CoreError::NotFinite { index, .. } => build::<ParameterError>(msg, p, None, Some(index)),
        CoreError::Shape { .. } => build::<ShapeError>(msg, p, None, None),
        CoreError::NonPhysical { .. } => build::<NonPhysicalError>(msg, p, None, None),
        CoreError::Overflow { index, .. } => build::<OverflowRangeError>(msg, p, None, Some(index)),
        CoreError::SampleTooLarge { index, value, .. } => {
            build::<OverflowRangeError>(msg, p, Some(value), Some(index))
        }
        CoreError::SampleType { .. } => build::<ParameterError>(msg, p, None, None),
        CoreError::InvalidState { .. } => build::<StateError>(msg, p, None, None),
    }
}

/// Convert a core error into the exception of its kind: `OutOfRange` and `NotFinite` →
/// `ParameterError`, `Shape` → `ShapeError`, `NonPhysical` → `NonPhysicalError`,
/// `Overflow` → `OverflowRangeError`, `InvalidState` → `StateError`; `parameter` is the
/// name the core reports, `value` the out-of-range value, `index` the offending element.
pub fn to_py(e: CoreError) -> PyErr {
    convert(e, "")
}

/// A refused checkpoint: a `StateError` naming the object and method (`what`, e.g.
/// `"Pid.restore"`) with parameter `"state"`, whatever the core found wrong in it.
pub fn refused(what: &str, e: CoreError) -> PyErr {
    let index = match e {
        CoreError::NotFinite { index, .. }
        | CoreError::Overflow { index, .. }
        | CoreError::SampleTooLarge { index, .. } => Some(index),
        _ => None,
    };
    build::<StateError>(format!("{what}: {e}"), Some("state"), None, index)
}

/// Extension trait: `.py()?` on core results.
pub trait IntoPyResult<T> {
    fn py(self) -> PyResult<T>;
}

impl<T> IntoPyResult<T> for Result<T, CoreError> {
    fn py(self) -> PyResult<T> {
        self.map_err(to_py)
    }
}

/// Export the classes from `_core` (the very objects of `selfsense.errors`).
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("SelfsenseError", py.get_type::<SelfsenseError>())?;
    m.add("ParameterError", py.get_type::<ParameterError>())?;
    m.add("ShapeError", py.get_type::<ShapeError>())?;
    m.add("NonPhysicalError", py.get_type::<NonPhysicalError>())?;
    m.add("OverflowRangeError", py.get_type::<OverflowRangeError>())?;
    m.add("StateError", py.get_type::<StateError>())?;
    m.add("ParameterTypeError", py.get_type::<ParameterTypeError>())?;
    m.add("UnknownNameError", py.get_type::<UnknownNameError>())?;
    m.add("AllocationError", py.get_type::<AllocationError>())
}
