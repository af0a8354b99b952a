//! What every streaming pyclass shares: an internal lock (so one object may be used from
//! several Python threads, each call running whole, one after another) and the
//! conversions of its checkpoints (bytes in, bytes out, errors naming the object).
//!
//! The lock is taken with [`MutexExt::lock_py_attached`]: a thread that has to wait for it
//! detaches from the interpreter first, so a call that holds the lock while the GIL is
//! released (large blocks) can never deadlock with one waiting for the lock.
use crate::error::SelfsenseError;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::sync::MutexExt;
use pyo3::types::{PyByteArray, PyBytes, PyMemoryView};
use selfsense_core::state::{Checkpoint, Resumable};
use selfsense_core::CoreError;
use std::sync::{Mutex, MutexGuard};

/// A core object behind a lock.
pub struct Shared<T>(Mutex<T>);

impl<T> Shared<T> {
    pub fn new(t: T) -> Self {
        Shared(Mutex::new(t))
    }

    /// Wait for the object (detached from the interpreter while waiting). A poisoned lock
    /// (a panic inside the core, which is a bug) still hands out the object.
    pub fn lock(&self, py: Python<'_>) -> MutexGuard<'_, T> {
        self.0
            .lock_py_attached(py)
            .unwrap_or_else(|e| e.into_inner())
    }
}

impl<T: Resumable> Shared<T> {
    /// The object's checkpoint as Python `bytes`.
    pub fn checkpoint<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        let b = self.lock(py).save().to_bytes();
        to_bytes(py, &b)
    }

    /// Restore a checkpoint given as `bytes`, `bytearray` or `memoryview`; a refusal is a
    /// `SelfsenseError` naming `what` (e.g. `"Pid.restore"`), and leaves the object as it
    /// was.
    pub fn restore(&self, what: &str, state: &Bound<'_, PyAny>) -> PyResult<()> {
        let s = T::State::from_bytes(&state_arg(state, what)?).map_err(|e| refused(what, e))?;
        self.lock(state.py())
            .resume(&s)
            .map_err(|e| refused(what, e))
    }
}

/// A checkpoint as Python `bytes`.
pub fn to_bytes<'py>(py: Python<'py>, b: &[u8]) -> Bound<'py, PyBytes> {
    PyBytes::new(py, b)
}

/// The bytes of a checkpoint given as `bytes`, `bytearray` or `memoryview`.
pub fn state_arg(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<u8>> {
    if let Ok(b) = obj.cast::<PyBytes>() {
        return Ok(b.as_bytes().to_vec());
    }
    if let Ok(b) = obj.cast::<PyByteArray>() {
        return Ok(b.to_vec());
    }
    if obj.cast::<PyMemoryView>().is_ok() {
        let b = obj.call_method0("tobytes")?;
        return Ok(b.cast::<PyBytes>()?.as_bytes().to_vec());
    }
    Err(PyTypeError::new_err(format!(
        "{what}: state must be bytes (as returned by checkpoint()), got {}",
        obj.get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_default()
    )))
}

/// A refused checkpoint, as a `SelfsenseError` naming the object and method.
pub fn refused(what: &str, e: CoreError) -> PyErr {
    SelfsenseError::new_err(format!("{what}: {e}"))
}
