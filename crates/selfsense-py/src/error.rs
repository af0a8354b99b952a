//! The one mapping from [`CoreError`] to Python exceptions.
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use selfsense_core::CoreError;

create_exception!(
    selfsense,
    SelfsenseError,
    PyValueError,
    "Invalid input to selfsense (a ValueError): the message names the parameter at fault."
);

/// Convert a core error into a Python exception (always a `SelfsenseError`, which is a
/// `ValueError`).
pub fn to_py(e: CoreError) -> PyErr {
    SelfsenseError::new_err(e.to_string())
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

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SelfsenseError", m.py().get_type::<SelfsenseError>())
}

/// An exception of `selfsense.errors` by class name, with `parameter` set.
fn named(class: &str, parameter: &str, message: String) -> PyErr {
    Python::attach(|py| {
        let made = py.import("selfsense.errors").and_then(|m| {
            let cls = m.getattr(class)?;
            let kw = pyo3::types::PyDict::new(py);
            kw.set_item("parameter", parameter)?;
            cls.call((message.clone(),), Some(&kw))
        });
        match made {
            Ok(e) => PyErr::from_value(e),
            Err(e) => e,
        }
    })
}

/// `ParameterError` naming `parameter`.
pub fn param_error(parameter: &str, message: String) -> PyErr {
    named("ParameterError", parameter, message)
}

/// `ParameterTypeError` naming `parameter`.
pub fn type_error(parameter: &str, message: String) -> PyErr {
    named("ParameterTypeError", parameter, message)
}

/// `UnknownNameError` naming `parameter`.
pub fn unknown_name(parameter: &str, message: String) -> PyErr {
    named("UnknownNameError", parameter, message)
}
