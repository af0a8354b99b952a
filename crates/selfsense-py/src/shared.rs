//! What every streaming pyclass shares: an internal lock (so one object may be used from
//! several Python threads, each call running whole, one after another) and the
//! conversions of its checkpoints (bytes in, bytes out, errors naming the object).
//!
//! The lock is taken with [`MutexExt::lock_py_attached`]: a thread that has to wait for it
//! detaches from the interpreter first, so a call that holds the lock while the GIL is
//! released (large blocks) can never deadlock with one waiting for the lock.
use crate::error::{refused, type_err, unknown_name};
use pyo3::prelude::*;
use pyo3::sync::MutexExt;
use pyo3::types::{PyByteArray, PyBytes, PyDict, PyMemoryView};
use selfsense_core::state::{Checkpoint, Resumable};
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
    /// `StateError` naming `what` (e.g. `"Pid.restore"`), and leaves the object as it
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
    Err(type_err(
        "state",
        format!(
            "{what}: state must be bytes (as returned by checkpoint()), got {}",
            obj.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default()
        ),
    ))
}

/// A dict of named options (e.g. `Pipeline`'s `pid=` and `health=`): its keys checked
/// against the known names, its values extracted by type; every error names the dict
/// (`parameter`) and the key (in the message).
pub struct Options<'py> {
    what: &'static str,
    d: Bound<'py, PyDict>,
}

impl<'py> Options<'py> {
    /// `obj` as the option dict `what`: an `UnknownNameError` for a key not in `known`, a
    /// `ParameterTypeError` for a non-dict or a non-string key.
    pub fn new(what: &'static str, obj: &Bound<'py, PyAny>, known: &[&str]) -> PyResult<Self> {
        let d = obj
            .cast::<PyDict>()
            .map_err(|_| type_err(what, format!("{what} must be a dict")))?
            .clone();
        for k in d.keys() {
            let k: String = k
                .extract()
                .map_err(|_| type_err(what, format!("{what}: keys must be strings")))?;
            if !known.contains(&k.as_str()) {
                return Err(unknown_name(
                    what,
                    format!("{what}: unknown parameter {k:?}; known: {known:?}"),
                ));
            }
        }
        Ok(Self { what, d })
    }

    /// The value of `key` as a `T` (`None` when missing); a `ParameterTypeError` saying
    /// `"{what}[{key}] must be {kind}"` when it is not one.
    pub fn get<T>(&self, key: &str, kind: &str) -> PyResult<Option<T>>
    where
        T: for<'a> FromPyObject<'a, 'py>,
    {
        match self.d.get_item(key)? {
            None => Ok(None),
            Some(v) => v
                .extract::<T>()
                .map(Some)
                .map_err(|_| type_err(self.what, format!("{}[{key:?}] must be {kind}", self.what))),
        }
    }
}

/// The `#[pymethods]` block of a stateful pyclass (a field `inner: Shared<T>` with `T:
/// Resumable`), with the checkpoint methods every such class has added to the methods
/// given: `checkpoint()`, `restore(state)`, and the pickle pair `__getstate__` (the
/// checkpoint) / `__setstate__` (restore it). The class gives its own
/// `__getnewargs_ex__` (the constructor's arguments) among its methods.
///
/// ```ignore
/// resumable_pymethods! {
///     "Pid",
///     checkpoint: { /// Save the controller's state ... },
///     restore: { /// Resume from a checkpoint ... },
///     impl PyPid { /* the other methods */ }
/// }
/// ```
///
/// `"Pid"` names the object in refusals (`"Pid.restore: ..."`); the doc comments become
/// the docstrings of `checkpoint` and `restore`.
///
/// Three optional sections, before `impl`, write out the methods that only take the lock:
///
/// ```ignore
///     delegate: {
///         /// Corner frequency, Hz.
///         #[getter]
///         fn cutoff() -> f64;
///         #[setter]
///         fn set_value(y: f64);
///     },
///     config: {
///         /// Sample rate, Hz.
///         #[getter]
///         fn fs() -> f64 = fs;
///     },
///     process: { /// Filter a block ... },
/// ```
///
/// `delegate`: each `fn name(arg: T) -> R;` (argument and result optional, attributes
/// and docs kept) becomes `fn name(&self, py, arg: T) -> R` returning
/// `self.inner.lock(py).name(arg)`. `config`: each `fn name() -> T = field;` becomes
/// `fn name(&self, py) -> T` returning `self.cfg(py).field` (the class has a `cfg(py)`
/// giving its configuration). `process`: a `process(x)` that filters a float64 copy
/// of `x` in place with the object's own `process(&mut [f64])` and returns it, with the
/// docs given.
macro_rules! resumable_pymethods {
    (
        $what:literal,
        checkpoint: { $(#[$cdoc:meta])* },
        restore: { $(#[$rdoc:meta])* },
        $(delegate: {
            $(
                $(#[$dmeta:meta])*
                fn $dname:ident($($darg:ident: $daty:ty)?) $(-> $dret:ty)?;
            )*
        },)?
        $(config: {
            $(
                $(#[$cmeta:meta])*
                fn $cname:ident() -> $cty:ty = $cfield:ident;
            )*
        },)?
        $(process: { $(#[$pdoc:meta])* },)?
        impl $ty:ident { $($body:tt)* }
    ) => {
        #[pymethods]
        impl $ty {
            $($body)*

            $($(
                $(#[$dmeta])*
                fn $dname(&self, py: Python<'_> $(, $darg: $daty)?) $(-> $dret)? {
                    self.inner.lock(py).$dname($($darg)?)
                }
            )*)?

            $($(
                $(#[$cmeta])*
                fn $cname(&self, py: Python<'_>) -> $cty {
                    self.cfg(py).$cfield
                }
            )*)?

            $(
                $(#[$pdoc])*
                fn process<'py>(
                    &self,
                    py: Python<'py>,
                    x: &Bound<'py, PyAny>,
                ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
                    // convert first: no Python code runs while the lock is held
                    let mut v = crate::arrays::vector::<f64>("x", x)?.as_array().to_vec();
                    self.inner.lock(py).process(&mut v);
                    Ok(numpy::PyArray1::from_vec(py, v))
                }
            )?

            $(#[$cdoc])*
            fn checkpoint<'py>(&self, py: Python<'py>) -> Bound<'py, pyo3::types::PyBytes> {
                self.inner.checkpoint(py)
            }

            $(#[$rdoc])*
            fn restore(&self, state: &Bound<'_, PyAny>) -> PyResult<()> {
                self.inner.restore(concat!($what, ".restore"), state)
            }

            /// Pickle support: the checkpoint.
            fn __getstate__<'py>(&self, py: Python<'py>) -> Bound<'py, pyo3::types::PyBytes> {
                self.inner.checkpoint(py)
            }

            /// Pickle support: restore the checkpoint.
            fn __setstate__(&self, state: &Bound<'_, PyAny>) -> PyResult<()> {
                self.inner.restore(concat!($what, ".restore"), state)
            }
        }
    };
}
pub(crate) use resumable_pymethods;

/// What `__getnewargs_ex__` returns: the constructor's positional and keyword arguments.
pub type NewArgs<'py> = PyResult<(Bound<'py, pyo3::types::PyTuple>, Bound<'py, PyDict>)>;
