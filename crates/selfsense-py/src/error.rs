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
