//! The core's own flag tables and defaults, so that Python builds its `Fault`, `PidFlags`
//! and `HealthConfig` defaults from them instead of writing them again.
//!
//! * `FAULT_BITS`: `(name, bit)` of every bit of the health monitor's fault word, in bit
//!   order (`selfsense_core::health::faults::NAMES`).
//! * `PID_FLAGS`: `(name, bit)` of every status bit of a PID step, in bit order
//!   (`selfsense_core::control::flags::NAMES`).
//! * `health_defaults()`: `HealthConfig::default()` as the dict `Pipeline(health=...)`
//!   reads, keyed by the core's field names (the masks as plain integers).
//! * `amplifier_defaults()`: the simulator's HV amplifier models' defaults
//!   (`Trek::DEFAULT`, `Emco::DEFAULT`), by model and field name.
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use selfsense_core::control::flags;
use selfsense_core::health::{faults, HealthConfig};
use selfsense_core::sim::{Emco, Trek};

/// A `(name, bit)` tuple per entry of a core table of `(bit, name)`.
fn bit_table<'py, T: IntoPyObject<'py> + Copy>(
    py: Python<'py>,
    table: &[(T, &'static str)],
) -> PyResult<Bound<'py, PyTuple>> {
    PyTuple::new(py, table.iter().map(|&(bit, name)| (name, bit)))
}

/// Every field of a `HealthConfig` into `d`, keyed by the field's identifier; the pattern
/// is exhaustive, so a field added to the core and not here does not compile.
macro_rules! health_fields {
    ($d:ident, $c:expr; $($field:ident),* $(,)?) => {{
        let HealthConfig { $($field),* } = $c;
        $($d.set_item(stringify!($field), $field)?;)*
    }};
}

/// The health monitor's default thresholds and safe-state settings
/// (``HealthConfig::default()`` of the core), by field name.
///
/// Returns
/// -------
/// dict
///     Field name → default (float, int, or bool for ``latch``; ``hold_mask`` and
///     ``safe_mask`` as fault words).
#[pyfunction]
fn health_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    health_fields!(d, HealthConfig::default();
        clip_fraction,
        stuck_span,
        stuck_periods,
        transient_crest,
        open_ca,
        short_impedance,
        max_tan_delta,
        tail_periods,
        tail_residual,
        leak_conductance,
        leak_current,
        leak_charge,
        leak_windows,
        dc_loss_fraction,
        jump_factor,
        jump_floor,
        rs_rise,
        drift_fraction,
        zero_command,
        drift_settle,
        baseline_windows,
        clear_windows,
        hold_mask,
        safe_mask,
        ramp_rate,
        latch,
    );
    Ok(d)
}

/// The defaults of the simulator's HV amplifier models (``Trek::DEFAULT``,
/// ``Emco::DEFAULT`` of the core), by model and field name.
///
/// Returns
/// -------
/// dict
///     ``{"trek": {...}, "emco": {...}}``: field name → default, SI units.
#[pyfunction]
fn amplifier_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let Trek {
        gain,
        slew,
        bandwidth,
        i_limit,
        v_max,
    } = Trek::DEFAULT;
    let trek = PyDict::new(py);
    for (k, v) in [
        ("gain", gain),
        ("slew", slew),
        ("bandwidth", bandwidth),
        ("i_limit", i_limit),
        ("v_max", v_max),
    ] {
        trek.set_item(k, v)?;
    }
    let Emco {
        gain,
        dead_time,
        tau_rise,
        tau_fall,
        v_max,
    } = Emco::DEFAULT;
    let emco = PyDict::new(py);
    for (k, v) in [
        ("gain", gain),
        ("dead_time", dead_time),
        ("tau_rise", tau_rise),
        ("tau_fall", tau_fall),
        ("v_max", v_max),
    ] {
        emco.set_item(k, v)?;
    }
    let d = PyDict::new(py);
    d.set_item("trek", trek)?;
    d.set_item("emco", emco)?;
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("FAULT_BITS", bit_table(py, &faults::NAMES)?)?;
    m.add("PID_FLAGS", bit_table(py, &flags::NAMES)?)?;
    m.add_function(wrap_pyfunction!(health_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(amplifier_defaults, m)?)?;
    Ok(())
}
