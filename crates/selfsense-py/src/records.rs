//! Pipeline records as a numpy structured array: one element per window, named fields.
//!
//! The core writes [`WindowRecord`]s (thirteen `f64`, the status bits packed into one of
//! them); they are converted once, in one pass, into [`Row`]s, whose layout is that of the
//! structured dtype [`Row::dtype`], and the `Vec<Row>` is handed to numpy without a copy.
//!
//! ```text
//! field                 dtype        offset  meaning
//! vnet                  complex128   0       Vnet phasor at the chain input, V
//! vm                    complex128   16      Vm phasor at the chain input, V
//! ca                    float64      32      transducer capacitance, F (NaN: solve failed)
//! rs                    float64      40      electrode resistance, ohm (several tones: NaN
//!                                            where the window does not determine it)
//! rp                    float64      48      dielectric parallel resistance, ohm (idem)
//! x                     float64      56      calibrated variable (Ca without calibration)
//! x_filtered            float64      64      after the low-pass
//! command               float64      72      controller command (NaN without controller)
//! setpoint              float64      80      setpoint used
//! solve_status          uint8        88      selfsense.SolveStatus code
//! pid_flags             uint8        89      selfsense.PidFlags bits
//! calibration_overflow  bool         90      the calibration map overflowed (x is NaN)
//! faults                uint16       91      selfsense.health.Fault word (0: no monitor)
//! itemsize 93 (packed)
//! ```
//!
//! The dtype is packed on purpose: numpy does not carry padding bytes through
//! `concatenate` and friends, so a padded record would give arrays whose bytes (`tobytes`,
//! `np.save`) differ where their fields are equal.
use crate::error::alloc_err;
use numpy::{Complex64, Element, PyArray1, PyArrayDescr};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyDict;
use selfsense_core::pipeline::{WindowRecord, CALIBRATION_OVERFLOW};
use std::mem::{offset_of, size_of};

/// One window's record in the layout of the structured dtype.
#[repr(C, packed)]
#[derive(Clone, Copy)]
pub struct Row {
    vnet: Complex64,
    vm: Complex64,
    ca: f64,
    rs: f64,
    rp: f64,
    x: f64,
    x_filtered: f64,
    command: f64,
    setpoint: f64,
    solve_status: u8,
    pid_flags: u8,
    calibration_overflow: u8,
    faults: u16,
}

/// `(name, numpy format, offset)` of every field, in order.
const FIELDS: [(&str, &str, usize); 13] = [
    ("vnet", "<c16", offset_of!(Row, vnet)),
    ("vm", "<c16", offset_of!(Row, vm)),
    ("ca", "<f8", offset_of!(Row, ca)),
    ("rs", "<f8", offset_of!(Row, rs)),
    ("rp", "<f8", offset_of!(Row, rp)),
    ("x", "<f8", offset_of!(Row, x)),
    ("x_filtered", "<f8", offset_of!(Row, x_filtered)),
    ("command", "<f8", offset_of!(Row, command)),
    ("setpoint", "<f8", offset_of!(Row, setpoint)),
    ("solve_status", "u1", offset_of!(Row, solve_status)),
    ("pid_flags", "u1", offset_of!(Row, pid_flags)),
    (
        "calibration_overflow",
        "?",
        offset_of!(Row, calibration_overflow),
    ),
    ("faults", "<u2", offset_of!(Row, faults)),
];

// the formats above are little-endian
#[cfg(target_endian = "big")]
compile_error!("the record dtype is written for little-endian targets");

/// The names of the record fields, in memory order.
pub const NAMES: [&str; 13] = {
    let mut n = [""; 13];
    let mut i = 0;
    while i < 13 {
        n[i] = FIELDS[i].0;
        i += 1;
    }
    n
};

impl From<&WindowRecord> for Row {
    fn from(r: &WindowRecord) -> Self {
        // the status word: solve status (low byte), PID flags (second byte), the
        // calibration-overflow bit; exact small integers stored as a float
        let st = r.status as u32;
        Row {
            vnet: r.vnet,
            vm: r.vm,
            ca: r.ca,
            rs: r.rs,
            rp: r.rp,
            x: r.x,
            x_filtered: r.x_filtered,
            command: r.command,
            setpoint: r.setpoint,
            solve_status: (st & 0xFF) as u8,
            pid_flags: ((st >> 8) & 0xFF) as u8,
            calibration_overflow: u8::from(st & CALIBRATION_OVERFLOW != 0),
            faults: r.faults as u16,
        }
    }
}

static DTYPE: PyOnceLock<Py<PyArrayDescr>> = PyOnceLock::new();

impl Row {
    /// The structured dtype (built once per interpreter).
    pub fn dtype(py: Python<'_>) -> PyResult<Bound<'_, PyArrayDescr>> {
        DTYPE
            .get_or_try_init(py, || {
                let spec = PyDict::new(py);
                spec.set_item("names", FIELDS.map(|f| f.0).to_vec())?;
                spec.set_item("formats", FIELDS.map(|f| f.1).to_vec())?;
                spec.set_item("offsets", FIELDS.map(|f| f.2).to_vec())?;
                spec.set_item("itemsize", size_of::<Row>())?;
                let d = PyArrayDescr::new(py, &spec)?;
                let itemsize: usize = d.getattr("itemsize")?.extract()?;
                assert_eq!(itemsize, size_of::<Row>(), "record dtype layout");
                Ok::<_, PyErr>(d.unbind())
            })
            .map(|d| d.bind(py).clone())
    }
}

// SAFETY: `Row` is `repr(C, packed)`, `Copy`, holds plain numbers only (no pointers, no Python
// objects), and its dtype (`Row::dtype`) describes exactly its fields at their
// `offset_of!` offsets with its size as the itemsize.
unsafe impl Element for Row {
    const IS_COPY: bool = true;

    fn get_dtype(py: Python<'_>) -> Bound<'_, PyArrayDescr> {
        Row::dtype(py).expect("the record dtype is valid")
    }

    fn clone_ref(&self, _py: Python<'_>) -> Self {
        *self
    }
}

/// A zeroed buffer for `m` records of `parameter`'s windows; an `AllocationError` naming
/// `parameter` and the size when it cannot be allocated (instead of aborting).
pub fn buffer(parameter: &str, m: usize) -> PyResult<Vec<WindowRecord>> {
    let mut v = Vec::new();
    if v.try_reserve_exact(m).is_err() {
        let bytes = (m as u128) * (size_of::<WindowRecord>() + size_of::<Row>()) as u128;
        return Err(alloc_err(
            parameter,
            format!(
                "{parameter}: the records of {m} windows need {bytes} bytes, which cannot be allocated; process the stream in blocks"
            ),
        ));
    }
    v.resize(m, WindowRecord::default());
    Ok(v)
}

/// Records as a 1-D structured array (one conversion pass; numpy takes the buffer).
pub fn to_array<'py>(
    py: Python<'py>,
    parameter: &str,
    recs: &[WindowRecord],
) -> PyResult<Bound<'py, PyArray1<Row>>> {
    Row::dtype(py)?; // a failure to build the dtype raises here, not in `get_dtype`
    let mut rows = Vec::new();
    rows.try_reserve_exact(recs.len()).map_err(|_| {
        alloc_err(
            parameter,
            format!(
                "{parameter}: the records of {} windows need {} bytes, which cannot be allocated; process the stream in blocks",
                recs.len(),
                recs.len() as u128 * size_of::<Row>() as u128
            ),
        )
    })?;
    rows.extend(recs.iter().map(Row::from));
    Ok(PyArray1::from_vec(py, rows))
}

/// One record as a numpy structured scalar (`numpy.void`).
pub fn to_scalar<'py>(py: Python<'py>, rec: &WindowRecord) -> PyResult<Bound<'py, PyAny>> {
    to_array(py, "last", std::slice::from_ref(rec))?
        .as_any()
        .get_item(0)
}

/// `n` copies of `v`, or an `AllocationError` naming `parameter` and the size in bytes
/// when they cannot be allocated (instead of aborting).
pub fn filled<T: Clone>(parameter: &str, n: usize, v: T) -> PyResult<Vec<T>> {
    let mut out = Vec::new();
    if out.try_reserve_exact(n).is_err() {
        let bytes = n as u128 * size_of::<T>() as u128;
        return Err(alloc_err(
            parameter,
            format!(
                "{parameter}: the results of {n} elements need {bytes} bytes, which cannot be allocated; process the data in blocks"
            ),
        ));
    }
    out.resize(n, v);
    Ok(out)
}
