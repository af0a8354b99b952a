//! `Pipeline` and `PipelineBatch`: the fused real-time path, for one actuator or many.
use crate::arrays::{detached_above, with_frames, FramesSink, RELEASE_GIL_ABOVE};
use crate::board::{PyChain, PyCircuit, PySupply};
use crate::calibrate::PyCalibrationMap;
use crate::control::{parse_aw, pid_kwargs};
use crate::demod::{int_arg, parse_algorithm, typed_arg, window_kind, window_obj};
use crate::error::refused;
use crate::error::IntoPyResult;
use crate::error::{param_err, shape_err, type_err};
use crate::records::{self, Row};
use crate::shared::{resumable_pymethods, state_arg, to_bytes, NewArgs, Options, Shared};
use crate::solve::parse_method;
use numpy::{PyArray1, PyArrayDescr, PyArrayDyn, PyArrayMethods, PyReadonlyArray3};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use selfsense_core::calibrate::CalibrationMap;
use selfsense_core::chain::Chain;
use selfsense_core::circuit::{Circuit, Supply};
use selfsense_core::control::PidConfig;
use selfsense_core::demod::{DetectorConfig, Frames, Sample, WindowKind};
use selfsense_core::health::HealthConfig;
use selfsense_core::pipeline::{process_batch, Pipeline, PipelineConfig, WindowRecord};
use selfsense_core::state::{Checkpoint, PipelineState};

/// The `pid` dict of `Pipeline`: `kp`, `ki`, `kd` and any other keyword of `Pid` but
/// `dt` (the pipeline's update period), checked and typed when it is extracted.
#[derive(Clone, Copy)]
struct PidArg {
    /// Every field but `dt` and `tt` as given (defaults for the missing ones).
    cfg: PidConfig,
    /// `tt` if given (default: the update period).
    tt: Option<f64>,
}

impl PidArg {
    const KNOWN: [&'static str; 13] = [
        "kp",
        "ki",
        "kd",
        "tf",
        "b",
        "c",
        "out_min",
        "out_max",
        "int_min",
        "int_max",
        "slew",
        "anti_windup",
        "tt",
    ];

    /// The controller's configuration at update period `dt`.
    fn config(self, dt: f64) -> PidConfig {
        PidConfig {
            dt,
            tt: self.tt.unwrap_or(dt),
            ..self.cfg
        }
    }
}

impl<'py> FromPyObject<'_, 'py> for PidArg {
    type Error = PyErr;

    fn extract(obj: Borrowed<'_, 'py, PyAny>) -> PyResult<Self> {
        let o = Options::new("pid", &obj, &Self::KNOWN)?;
        let num = |k: &str| o.get::<f64>(k, "a number");
        let need = |k: &str| -> PyResult<f64> {
            num(k)?.ok_or_else(|| param_err("pid", format!("pid needs {k:?}")))
        };
        let mut c = PidConfig::new(need("kp")?, need("ki")?, need("kd")?, f64::NAN);
        for (k, field) in [
            ("tf", &mut c.tf),
            ("b", &mut c.b),
            ("c", &mut c.c),
            ("out_min", &mut c.out_min),
            ("out_max", &mut c.out_max),
            ("int_min", &mut c.int_min),
            ("int_max", &mut c.int_max),
            ("slew", &mut c.slew),
        ] {
            if let Some(v) = num(k)? {
                *field = v;
            }
        }
        if let Some(a) = o.get::<String>("anti_windup", "a string")? {
            c.anti_windup = parse_aw(&a)?;
        }
        Ok(PidArg {
            cfg: c,
            tt: num("tt")?,
        })
    }
}

/// The real-valued fields of `HealthConfig`, by name (one list for reading and writing).
#[allow(clippy::type_complexity)]
const HEALTH_F64: [(&str, fn(&mut HealthConfig) -> &mut f64); 20] = [
    ("clip_fraction", |c| &mut c.clip_fraction),
    ("stuck_span", |c| &mut c.stuck_span),
    ("stuck_periods", |c| &mut c.stuck_periods),
    ("transient_crest", |c| &mut c.transient_crest),
    ("open_ca", |c| &mut c.open_ca),
    ("short_impedance", |c| &mut c.short_impedance),
    ("max_tan_delta", |c| &mut c.max_tan_delta),
    ("tail_periods", |c| &mut c.tail_periods),
    ("tail_residual", |c| &mut c.tail_residual),
    ("leak_conductance", |c| &mut c.leak_conductance),
    ("leak_charge", |c| &mut c.leak_charge),
    ("leak_current", |c| &mut c.leak_current),
    ("dc_loss_fraction", |c| &mut c.dc_loss_fraction),
    ("jump_factor", |c| &mut c.jump_factor),
    ("jump_floor", |c| &mut c.jump_floor),
    ("rs_rise", |c| &mut c.rs_rise),
    ("drift_fraction", |c| &mut c.drift_fraction),
    ("zero_command", |c| &mut c.zero_command),
    ("drift_settle", |c| &mut c.drift_settle),
    ("ramp_rate", |c| &mut c.ramp_rate),
];

/// A health-monitor configuration from a dict of `HealthConfig` fields (missing:
/// default), checked and typed when it is extracted.
struct HealthArg(HealthConfig);

impl HealthArg {
    const COUNTS: [&'static str; 3] = ["baseline_windows", "leak_windows", "clear_windows"];
    const MASKS: [&'static str; 2] = ["hold_mask", "safe_mask"];
}

impl<'py> FromPyObject<'_, 'py> for HealthArg {
    type Error = PyErr;

    fn extract(obj: Borrowed<'_, 'py, PyAny>) -> PyResult<Self> {
        let known: Vec<&str> = HEALTH_F64
            .iter()
            .map(|(n, _)| *n)
            .chain(Self::COUNTS)
            .chain(Self::MASKS)
            .chain(["latch"])
            .collect();
        let o = Options::new("health", &obj, &known)?;
        let mut c = HealthConfig::default();
        for (k, field) in HEALTH_F64.iter() {
            if let Some(v) = o.get::<f64>(k, "a number")? {
                *field(&mut c) = v;
            }
        }
        for (k, field) in Self::COUNTS.into_iter().zip([
            &mut c.baseline_windows,
            &mut c.leak_windows,
            &mut c.clear_windows,
        ]) {
            if let Some(v) = o.get::<u32>(k, "a non-negative integer")? {
                *field = v;
            }
        }
        for (k, field) in Self::MASKS
            .into_iter()
            .zip([&mut c.hold_mask, &mut c.safe_mask])
        {
            if let Some(v) = o.get::<u16>(k, "a 16-bit fault mask")? {
                *field = v;
            }
        }
        if let Some(v) = o.get::<bool>("latch", "a bool")? {
            c.latch = v;
        }
        Ok(HealthArg(c))
    }
}

/// The dict `HealthArg` reads back into `c` (for pickling).
fn health_dict<'py>(py: Python<'py>, c: &HealthConfig) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let mut c = *c;
    for (name, field) in HEALTH_F64.iter() {
        d.set_item(*name, *field(&mut c))?;
    }
    d.set_item("baseline_windows", c.baseline_windows)?;
    d.set_item("leak_windows", c.leak_windows)?;
    d.set_item("clear_windows", c.clear_windows)?;
    d.set_item("hold_mask", c.hold_mask)?;
    d.set_item("safe_mask", c.safe_mask)?;
    d.set_item("latch", c.latch)?;
    Ok(d)
}

/// The fused real-time path for one actuator: two-channel ADC codes → phasors →
/// de-embedding → capacitance → calibration → low-pass → PID → command, one window at a
/// time, in one pass over the samples (see ``selfsense.pipeline`` for the object-level
/// constructor; this low-level class takes plain numbers, SI units).
///
/// Parameters
/// ----------
/// f, fs : float
///     Sensing frequency and sample rate, Hz.
/// window_length : int
///     Demodulation window ``N``, samples.
/// hop : int, optional
///     Samples between updates (default ``N``); the update period is ``hop / fs``.
/// circuit : Circuit
///     Rm, Ct, Rs, Rp (ohm, farad, ohm, ohm).
/// supply : Supply
///     The HV supply's output network.
/// method : str
///     Solver: ``"phasor"``, ``"a1_exact"``, ``"a1"`` or ``"a1_printed"``.
/// estimate : {"rs", "rp"}
///     Second unknown of the phasor solve.
/// chain_vnet, chain_vm : Chain, optional
///     Each channel's chain and ADC (None: samples are volts at the network).
/// calibration : CalibrationMap, optional
///     Capacitance (F) → controlled variable (e.g. displacement, m).
/// filter_cutoff : float, optional
///     First-order low-pass on the controlled variable, Hz.
/// pid : dict, optional
///     ``kp``, ``ki``, ``kd`` and any other :class:`selfsense.Pid` parameter; its ``dt`` is
///     the update period.
/// algorithm : {"iq", "goertzel", "iq_f32", "iq_q15"}
///     Demodulator (see :class:`PhaseDetector`; ``"iq_q15"`` takes int16 codes only).
/// window : str or tuple
///     Window by name, or ``("kaiser", beta)``.
/// extra_tones : sequence of float
///     Further sensing tones, Hz (up to 7): each gets its own detector and phasor solve,
///     and ``Rs``, ``Ca``, ``Rp`` are identified jointly per window (multi-tone).
/// health : dict, optional
///     Health-monitor thresholds (fields of ``selfsense.health.HealthConfig``, SI units);
///     each record's ``faults`` column then holds the fault word (0 without).
///
/// Notes
/// -----
/// A pipeline may be shared between threads: every call holds an internal lock, so calls
/// from several threads run one after another, each whole. Its state (every detector, the
/// filter, the controller, the health monitor, the setpoint) can be saved and restored
/// (:meth:`checkpoint`, :meth:`restore`) and it pickles (protocol >= 2) with that state.
#[pyclass(name = "Pipeline", module = "selfsense._core", frozen)]
pub struct PyPipeline {
    inner: Shared<Pipeline>,
    args: PipelineArgs,
}

/// The constructor's arguments, kept to rebuild the pipeline when unpickling.
#[derive(Clone)]
struct PipelineArgs {
    f: f64,
    fs: f64,
    window_length: usize,
    hop: usize,
    circuit: Circuit,
    supply: Supply,
    method: String,
    estimate: String,
    chain_vnet: Option<Chain>,
    chain_vm: Option<Chain>,
    calibration: Option<CalibrationMap>,
    filter_cutoff: Option<f64>,
    pid: Option<PidConfig>,
    algorithm: String,
    window: WindowKind,
    extra_tones: Vec<f64>,
    health: Option<HealthConfig>,
}

impl PipelineArgs {
    /// `(positional, keywords)` for `Pipeline.__new__`.
    fn to_python<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
        let kw = PyDict::new(py);
        kw.set_item("circuit", PyCircuit(self.circuit))?;
        kw.set_item("supply", PySupply(self.supply))?;
        kw.set_item("method", &self.method)?;
        kw.set_item("estimate", &self.estimate)?;
        kw.set_item("chain_vnet", self.chain_vnet.map(PyChain))?;
        kw.set_item("chain_vm", self.chain_vm.map(PyChain))?;
        let cal = self
            .calibration
            .map(|inner| Bound::new(py, PyCalibrationMap { inner }))
            .transpose()?;
        kw.set_item("calibration", cal)?;
        kw.set_item("filter_cutoff", self.filter_cutoff)?;
        let pid = match &self.pid {
            Some(c) => {
                let d = pid_kwargs(py, c)?;
                d.set_item("kp", c.kp)?;
                d.set_item("ki", c.ki)?;
                d.set_item("kd", c.kd)?;
                Some(d)
            }
            None => None,
        };
        kw.set_item("pid", pid)?;
        kw.set_item("algorithm", &self.algorithm)?;
        kw.set_item("window", window_obj(py, self.window)?)?;
        kw.set_item("extra_tones", self.extra_tones.clone())?;
        let health = self
            .health
            .as_ref()
            .map(|h| health_dict(py, h))
            .transpose()?;
        kw.set_item("health", health)?;
        let args = (self.f, self.fs, self.window_length, self.hop).into_pyobject(py)?;
        Ok((args, kw))
    }
}

resumable_pymethods! {
    "Pipeline",
    checkpoint: {
        /// Save the pipeline's state: every tone's detector (stream position, open windows),
        /// the low-pass, the controller (integral, derivative, last output, mode), the
        /// setpoint and the last record.
        ///
        /// Returns
        /// -------
        /// bytes
        ///     A versioned, checksummed checkpoint (format version
        ///     ``selfsense._core.STATE_VERSION``; one section per component, so later
        ///     components add sections). It does not hold the configuration: restore it into
        ///     a pipeline built with the same parameters (their fingerprint is checked), e.g.
        ///     in a restarted process.
    },
    restore: {
        /// Resume from a checkpoint: feeding the rest of the stream gives records
        /// bit-identical to those of the pipeline that was saved.
        ///
        /// Parameters
        /// ----------
        /// state : bytes
        ///     From :meth:`checkpoint` of a pipeline with the same parameters.
        ///
        /// Raises
        /// ------
        /// StateError (a SelfsenseError and ValueError)
        ///     Not a checkpoint, corrupted, another format version or kind of object, a
        ///     differently configured pipeline, or inconsistent or non-finite component
        ///     states; every component is checked first, so the pipeline is then unchanged.
    },
    delegate: {
        /// HV command on the supply, V, for pipelines without a controller (the health
        /// monitor's 0 V baseline uses it; NaN: unknown).
        #[getter]
        fn drive() -> f64;
        #[setter]
        fn set_drive(v: f64);
        /// Windows that feeding ``n`` more samples completes.
        fn windows_for(n: usize) -> usize;
        /// Number of sensing tones.
        #[getter]
        fn tones() -> usize;
        /// Forget the stream and the loop state.
        fn reset();
    },
    impl PyPipeline {
        #[new]
        #[pyo3(signature = (f, fs, window_length, hop=None, *, circuit, supply, method="phasor", estimate="rs",
                            chain_vnet=None, chain_vm=None, calibration=None, filter_cutoff=None, pid=None,
                            algorithm="iq", window=None, extra_tones=vec![], health=None))]
        #[allow(clippy::too_many_arguments)]
        fn new(
            f: f64,
            fs: f64,
            window_length: &Bound<'_, PyAny>,
            hop: Option<&Bound<'_, PyAny>>,
            circuit: &Bound<'_, PyAny>,
            supply: &Bound<'_, PyAny>,
            method: &str,
            estimate: &str,
            chain_vnet: Option<&Bound<'_, PyAny>>,
            chain_vm: Option<&Bound<'_, PyAny>>,
            calibration: Option<PyRef<'_, PyCalibrationMap>>,
            filter_cutoff: Option<f64>,
            pid: Option<PidArg>,
            algorithm: &str,
            window: Option<&Bound<'_, PyAny>>,
            extra_tones: Vec<f64>,
            health: Option<HealthArg>,
        ) -> PyResult<Self> {
            let window_length = int_arg(window_length, "window_length")?;
            let hop = match hop {
                Some(h) if !h.is_none() => int_arg(h, "hop")?,
                _ => window_length,
            };
            let circuit = typed_arg::<PyCircuit>(circuit, "circuit", "a selfsense.Circuit")?;
            let supply = typed_arg::<PySupply>(supply, "supply", "a selfsense.Supply")?;
            let window = match window {
                None => WindowKind::Rectangular,
                Some(w) => window_kind(w)?
                    .ok_or_else(|| type_err("window", "window must be a name or ('kaiser', beta)"))?,
            };
            let detector = DetectorConfig {
                f,
                fs,
                window_len: window_length,
                hop,
                channels: 2,
                algorithm: parse_algorithm(algorithm)?,
                window,
            };
            let (circuit, supply) = (circuit.0, supply.0);
            let chain = |c: Option<&Bound<'_, PyAny>>, name: &str| {
                c.filter(|c| !c.is_none())
                    .map(|c| typed_arg::<PyChain>(c, name, "a selfsense.Chain").map(|c| c.0))
                    .transpose()
            };
            let (chain_vnet, chain_vm) = (chain(chain_vnet, "chain_vnet")?, chain(chain_vm, "chain_vm")?);
            let pid = pid.map(|p| p.config(hop as f64 / fs));
            let calibration = calibration.map(|c| c.inner);
            let args = PipelineArgs {
                f,
                fs,
                window_length,
                hop,
                circuit,
                supply,
                method: method.to_string(),
                estimate: estimate.to_string(),
                chain_vnet,
                chain_vm,
                calibration,
                filter_cutoff,
                pid,
                algorithm: algorithm.to_string(),
                window,
                extra_tones: extra_tones.clone(),
                health: health.map(|h| h.0),
            };
            let cfg = PipelineConfig {
                detector,
                chain_vnet,
                chain_vm,
                circuit,
                supply,
                method: parse_method(method, estimate)?,
                calibration,
                filter_cutoff,
                pid,
                extra_tones,
            };
            let mut inner = Pipeline::new(&cfg).py()?;
            inner.set_health(args.health).py()?;
            Ok(Self {
                inner: Shared::new(inner),
                args,
            })
        }

        /// Declare ``n`` samples lost from the stream (between two ``process`` calls): the
        /// detectors are advanced over them so the phase reference of later samples stays
        /// right, and windows overlapping the gap carry the ``LOST_SAMPLES`` fault.
        ///
        /// Parameters
        /// ----------
        /// n : int
        ///     Number of lost samples (per channel).
        ///
        /// Returns
        /// -------
        /// numpy.ndarray, shape (m,), dtype ``Pipeline.RECORD_DTYPE``
        ///     Records of the windows the gap completes (as :meth:`process` returns).
        ///
        /// Raises
        /// ------
        /// AllocationError (a MemoryError)
        ///     The records of the windows ``n`` completes cannot be stored.
        fn gap<'py>(
            &self,
            py: Python<'py>,
            n: &Bound<'py, PyAny>,
        ) -> PyResult<Bound<'py, PyArray1<Row>>> {
            let n = int_arg(n, "n")? as u64;
            let recs = {
                let mut guard = self.inner.lock(py);
                let pipe = &mut *guard;
                let m = usize::try_from(n).map_or(usize::MAX, |n| pipe.windows_for(n));
                let mut recs = records::buffer("n", m)?;
                py.detach(|| pipe.gap(n, &mut recs)).py()?;
                recs
            };
            records::to_array(py, "n", &recs)
        }

        /// ``True`` while the health monitor holds the loop in its safe state.
        #[getter]
        fn safe(&self, py: Python<'_>) -> bool {
            self.inner.lock(py).health().is_some_and(|h| h.is_safe())
        }

        /// The health monitor's DC balance of the last window: ``(conductance, charge)``,
        /// the dielectric's DC conductance estimate (the leaked charge over dt·``|V|``), S, and
        /// the charge the last window leaked in the direction of the HV, C (NaN when not
        /// judged: no monitor, a sample-level fault, ``|HV|`` at most ``zero_command``).
        #[getter]
        fn dc_leak(&self, py: Python<'_>) -> (f64, f64) {
            self.inner
                .lock(py)
                .health()
                .map_or((f64::NAN, f64::NAN), |h| {
                    (h.state().leak_g, h.state().leak_q)
                })
        }

        /// Leave a latched safe state (re-entered at once if a safe-mask fault persists).
        fn clear_latch(&self, py: Python<'_>) {
            if let Some(h) = self.inner.lock(py).health_mut() {
                h.clear_latch();
            }
        }

        /// Feed two-channel samples; run the whole chain on every window they complete.
        ///
        /// Parameters
        /// ----------
        /// x : ndarray or sequence of ndarray
        ///     ``(n, 2)`` samples (Vnet, Vm) or two 1-D arrays; int16/uint16/int32/uint32 ADC
        ///     codes or float32/float64 volts.
        ///
        /// Returns
        /// -------
        /// numpy.ndarray, shape (m,), dtype ``Pipeline.RECORD_DTYPE``
        ///     One structured record per completed window, fields named by :attr:`FIELDS`
        ///     (``rec["ca"]`` is every window's capacitance; ``np.save`` and
        ///     ``pandas.DataFrame(rec)`` take it as it is). The dtype (offsets in bytes,
        ///     itemsize 93, packed):
        ///
        ///     ====================  ==========  ======  ================================
        ///     field                 dtype       offset  meaning
        ///     ====================  ==========  ======  ================================
        ///     vnet                  complex128  0       Vnet phasor at the chain input, V
        ///     vm                    complex128  16      Vm phasor at the chain input, V
        ///     ca                    float64     32      capacitance, F (NaN: no solve)
        ///     rs                    float64     40      electrode resistance, ohm
        ///     rp                    float64     48      parallel resistance, ohm
        ///     x                     float64     56      calibrated variable
        ///     x_filtered            float64     64      after the low-pass
        ///     command               float64     72      command (NaN: no controller)
        ///     setpoint              float64     80      setpoint used
        ///     solve_status          uint8       88      :class:`selfsense.SolveStatus`
        ///     pid_flags             uint8       89      :class:`selfsense.PidFlags`
        ///     calibration_overflow  bool        90      the calibration overflowed
        ///     faults                uint16      91      :class:`selfsense.health.Fault`
        ///     ====================  ==========  ======  ================================
        fn process<'py>(
            &self,
            py: Python<'py>,
            x: &Bound<'py, PyAny>,
        ) -> PyResult<Bound<'py, PyArray1<Row>>> {
            with_frames(
                x,
                2,
                &mut Feed {
                    py,
                    pipe: &self.inner,
                },
            )
        }

        /// The reference the controller tracks (units of the calibrated variable).
        #[getter]
        fn get_setpoint(&self, py: Python<'_>) -> f64 {
            self.inner.lock(py).last().setpoint
        }

        #[setter]
        fn set_setpoint(&self, py: Python<'_>, r: f64) {
            self.inner.lock(py).set_setpoint(r)
        }

        /// The controller's integral term (command units); set it to start bumplessly from a
        /// known operating point (NaN without a controller).
        #[getter]
        fn get_integral(&self, py: Python<'_>) -> f64 {
            self.inner
                .lock(py)
                .pid_mut()
                .map_or(f64::NAN, |p| p.integral())
        }

        #[setter]
        fn set_integral(&self, py: Python<'_>, v: f64) -> PyResult<()> {
            if !v.is_finite() {
                return Err(param_err(
                    "integral",
                    format!("integral = {v} is out of range: requires a finite value"),
                ));
            }
            if let Some(p) = self.inner.lock(py).pid_mut() {
                p.set_integral(v);
            }
            Ok(())
        }

        /// The last window's command (NaN before the first window or without a controller).
        #[getter]
        fn command(&self, py: Python<'_>) -> f64 {
            self.inner.lock(py).last().command
        }

        /// The last window's record: a ``numpy.void`` of ``RECORD_DTYPE`` (``last["ca"]``).
        #[getter]
        fn last<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
            let rec = *self.inner.lock(py).last();
            records::to_scalar(py, &rec)
        }

        /// Samples fed so far.
        #[getter]
        fn samples_seen(&self, py: Python<'_>) -> u64 {
            self.inner.lock(py).detector().samples_seen()
        }

        /// Pickle support: the constructor's arguments.
        fn __getnewargs_ex__<'py>(&self, py: Python<'py>) -> NewArgs<'py> {
            self.args.to_python(py)
        }

        /// Names of the record columns.
        #[classattr]
        #[allow(non_snake_case)]
        fn FIELDS() -> [&'static str; 13] {
            records::NAMES
        }

        /// The structured dtype of the records (see :meth:`process`).
        #[classattr]
        #[allow(non_snake_case)]
        fn RECORD_DTYPE(py: Python<'_>) -> PyResult<Bound<'_, PyArrayDescr>> {
            Row::dtype(py)
        }
    }
}

/// Feeds a pipeline; the lock is held from counting the windows to the end of the core
/// call, and released before the record array is built.
struct Feed<'a, 'py> {
    py: Python<'py>,
    pipe: &'a Shared<Pipeline>,
}

impl<'py> FramesSink for Feed<'_, 'py> {
    type Out = Bound<'py, PyArray1<Row>>;

    fn feed<S: Sample>(&mut self, frames: &Frames<'_, S>) -> PyResult<Self::Out> {
        let recs = {
            let mut guard = self.pipe.lock(self.py);
            let pipe = &mut *guard;
            let mut recs = records::buffer("x", pipe.windows_for(frames.len()))?;
            let n = frames.len() * 2;
            detached_above(self.py, n, RELEASE_GIL_ABOVE, || {
                pipe.process(frames, &mut recs)
            })
            .py()?;
            recs
        };
        records::to_array(self.py, "x", &recs)
    }
}

/// Most worker threads a [`PyPipelineBatch`] starts (a documented bound, so that a typo
/// cannot spawn OS threads without limit).
const MAX_THREADS: usize = 256;

/// Many pipelines (an array of actuators, each with its own circuit, calibration and
/// controller) run in parallel with rayon; results are identical to running each alone.
///
/// Parameters
/// ----------
/// pipelines : sequence of Pipeline
///     The actuators' pipelines (copied: the batch owns its state).
/// threads : int, optional
///     Worker threads, 1 to 256 (default: the number of cores; ``RAYON_NUM_THREADS`` is
///     not read). More than 256 raise ``ParameterError`` naming ``threads``.
///
/// Notes
/// -----
/// Shareable between threads like :class:`Pipeline` (an internal lock serialises calls).
/// :meth:`checkpoint` gives one pipeline checkpoint per actuator; pickling keeps the state.
#[pyclass(name = "PipelineBatch", module = "selfsense._core", frozen)]
pub struct PyPipelineBatch {
    pipes: Shared<Vec<Pipeline>>,
    args: Vec<PipelineArgs>,
    pool: rayon::ThreadPool,
}

#[pymethods]
impl PyPipelineBatch {
    #[new]
    #[pyo3(signature = (pipelines, threads=None))]
    fn new(
        py: Python<'_>,
        pipelines: Vec<PyRef<'_, PyPipeline>>,
        threads: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let threads = match threads {
            Some(t) if !t.is_none() => Some(int_arg(t, "threads")?),
            _ => None,
        };
        if pipelines.is_empty() {
            return Err(param_err(
                "pipelines",
                "pipelines: a batch needs at least one pipeline",
            ));
        }
        if let Some(t) = threads.filter(|t| !(1..=MAX_THREADS).contains(t)) {
            return Err(param_err(
                "threads",
                format!("threads = {t} is out of range: requires 1 <= threads <= {MAX_THREADS}"),
            ));
        }
        let n = threads.unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        });
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| param_err("threads", format!("threads: cannot start {n} threads: {e}")))?;
        Ok(Self {
            pipes: Shared::new(pipelines.iter().map(|p| p.inner.lock(py).clone()).collect()),
            args: pipelines.iter().map(|p| p.args.clone()).collect(),
            pool,
        })
    }

    /// Feed every actuator its block and run all pipelines in parallel.
    ///
    /// Parameters
    /// ----------
    /// x : ndarray of int16, shape (actuators, n, 2)
    ///     Each actuator's two-channel ADC codes (C-contiguous).
    ///
    /// Returns
    /// -------
    /// numpy.ndarray, shape (actuators, m), dtype ``Pipeline.RECORD_DTYPE``
    ///     Structured records per actuator (every actuator must complete the same number
    ///     of windows), as :meth:`Pipeline.process` returns them.
    fn process<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray3<'py, i16>,
    ) -> PyResult<Bound<'py, PyArrayDyn<Row>>> {
        let shape = x.as_array().shape().to_vec();
        let k = self.args.len();
        if shape[0] != k || shape[2] != 2 {
            return Err(shape_err(
                "x",
                format!("x must be shaped (actuators, n, 2) = ({k}, n, 2), got {shape:?}"),
            ));
        }
        let data = x
            .as_slice()
            .map_err(|_| shape_err("x", "x must be C-contiguous"))?;
        let n = shape[1];
        let frames: Vec<Frames<'_, i16>> = (0..k)
            .map(|i| Frames::interleaved(&data[2 * n * i..2 * n * (i + 1)], 2))
            .collect::<Result<_, _>>()
            .py()?;
        let (recs, m) = {
            let mut guard = self.pipes.lock(py);
            let pipes = &mut *guard;
            let m = pipes[0].windows_for(n);
            if pipes.iter().any(|p| p.windows_for(n) != m) {
                return Err(shape_err("x", "x: the actuators would complete different numbers of windows (different hops or positions)"));
            }
            let mut recs = records::buffer("x", m.saturating_mul(k))?;
            let pool = &self.pool;
            py.detach(|| {
                let mut views: Vec<&mut [WindowRecord]> = if m == 0 {
                    (0..k).map(|_| <&mut [WindowRecord]>::default()).collect()
                } else {
                    recs.chunks_mut(m).collect()
                };
                pool.install(|| process_batch(pipes, &frames, &mut views))
            })
            .py()?;
            (recs, m)
        };
        let out = records::to_array(py, "x", &recs)?.reshape(vec![k, m])?;
        Ok(out)
    }

    /// Set every actuator's setpoint (one value each).
    fn set_setpoints(&self, py: Python<'_>, r: Vec<f64>) -> PyResult<()> {
        let mut pipes = self.pipes.lock(py);
        if r.len() != pipes.len() {
            return Err(shape_err(
                "r",
                format!("r has {} values for {} actuators", r.len(), pipes.len()),
            ));
        }
        for (p, v) in pipes.iter_mut().zip(r) {
            p.set_setpoint(v);
        }
        Ok(())
    }

    /// Number of actuators.
    fn __len__(&self) -> usize {
        self.args.len()
    }

    /// Save every actuator's pipeline state.
    ///
    /// Returns
    /// -------
    /// list of bytes
    ///     One :meth:`Pipeline.checkpoint` per actuator, in order (each restorable into
    ///     a single :class:`Pipeline` with that actuator's parameters too).
    fn checkpoint<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let states: Vec<Vec<u8>> = self
            .pipes
            .lock(py)
            .iter()
            .map(|p| p.state().to_bytes())
            .collect();
        PyList::new(py, states.iter().map(|b| to_bytes(py, b)))
    }

    /// Resume every actuator from its checkpoint.
    ///
    /// Parameters
    /// ----------
    /// states : sequence of bytes
    ///     One checkpoint per actuator, as :meth:`checkpoint` returns.
    ///
    /// Raises
    /// ------
    /// StateError (a SelfsenseError and ValueError)
    ///     A checkpoint is refused (naming the actuator); all are checked before any is
    ///     applied, so the batch is then unchanged.
    fn restore(&self, states: &Bound<'_, PyAny>) -> PyResult<()> {
        let py = states.py();
        let items: Vec<Bound<'_, PyAny>> = states
            .try_iter()
            .map_err(|_| {
                type_err(
                    "states",
                    "PipelineBatch.restore: states must be a sequence of bytes",
                )
            })?
            .collect::<PyResult<_>>()?;
        if items.len() != self.args.len() {
            return Err(shape_err(
                "states",
                format!(
                    "PipelineBatch.restore: states has {} checkpoints for {} actuators",
                    items.len(),
                    self.args.len()
                ),
            ));
        }
        let mut parsed = Vec::with_capacity(items.len());
        for (i, it) in items.iter().enumerate() {
            let what = format!("PipelineBatch.restore (actuator {i})");
            let s =
                PipelineState::from_bytes(&state_arg(it, &what)?).map_err(|e| refused(&what, e))?;
            parsed.push(s);
        }
        let mut pipes = self.pipes.lock(py);
        // check all on copies first, so a refusal leaves every actuator as it was
        let mut next: Vec<Pipeline> = pipes.clone();
        for (i, (p, s)) in next.iter_mut().zip(&parsed).enumerate() {
            p.restore(s)
                .map_err(|e| refused(&format!("PipelineBatch.restore (actuator {i})"), e))?;
        }
        *pipes = next;
        Ok(())
    }

    /// Pickle support: rebuild from the actuators' pipelines (with their state) and the
    /// thread count.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let me = slf.get();
        let pipes: Vec<Pipeline> = me.pipes.lock(py).clone();
        let list = PyList::empty(py);
        for (p, a) in pipes.into_iter().zip(&me.args) {
            list.append(Bound::new(
                py,
                PyPipeline {
                    inner: Shared::new(p),
                    args: a.clone(),
                },
            )?)?;
        }
        let args = (list, me.pool.current_num_threads()).into_pyobject(py)?;
        Ok((slf.get_type().into_any(), args))
    }

    /// Worker threads.
    #[getter]
    fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyPipeline>()?;
    m.add_class::<PyPipelineBatch>()
}
