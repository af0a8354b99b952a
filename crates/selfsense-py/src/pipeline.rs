//! `Pipeline` and `PipelineBatch`: the fused real-time path, for one actuator or many.
use crate::arrays::{with_frames, FramesSink, RELEASE_GIL_ABOVE};
use crate::calibrate::PyCalibrationMap;
use crate::chain::{chain, ChainArgs};
use crate::demod::{parse_algorithm, window_kind};
use crate::error::IntoPyResult;
use crate::solve::parse_method;
use numpy::{PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray3};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use selfsense_core::circuit::{Circuit, Supply};
use selfsense_core::control::{AntiWindup, PidConfig};
use selfsense_core::demod::{DetectorConfig, Frames, Sample, WindowKind};
use selfsense_core::health::HealthConfig;
use selfsense_core::pipeline::{process_batch, Pipeline, PipelineConfig, WindowRecord};

const NREC: usize = WindowRecord::FIELDS.len();

fn pid_arg(d: Option<&Bound<'_, PyDict>>, dt: f64) -> PyResult<Option<PidConfig>> {
    let Some(d) = d else { return Ok(None) };
    let get = |k: &str| -> PyResult<Option<f64>> {
        d.get_item(k)?
            .map(|v| {
                v.extract::<f64>()
                    .map_err(|_| PyTypeError::new_err(format!("pid[{k:?}] must be a number")))
            })
            .transpose()
    };
    let need = |k: &str| -> PyResult<f64> {
        get(k)?.ok_or_else(|| PyValueError::new_err(format!("pid needs {k:?}")))
    };
    let known = [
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
    for k in d.keys() {
        let k: String = k.extract()?;
        if !known.contains(&k.as_str()) {
            return Err(PyValueError::new_err(format!(
                "pid: unknown parameter {k:?}; known: {known:?}"
            )));
        }
    }
    let mut c = PidConfig::new(need("kp")?, need("ki")?, need("kd")?, dt);
    macro_rules! opt {
        ($f:ident) => {
            if let Some(v) = get(stringify!($f))? {
                c.$f = v;
            }
        };
    }
    opt!(tf);
    opt!(b);
    opt!(c);
    opt!(out_min);
    opt!(out_max);
    opt!(int_min);
    opt!(int_max);
    opt!(slew);
    opt!(tt);
    if let Some(a) = d.get_item("anti_windup")? {
        let s: String = a.extract()?;
        c.anti_windup = match s.as_str() {
            "conditional" => AntiWindup::Conditional,
            "back_calculation" => AntiWindup::BackCalculation,
            "none" => AntiWindup::None,
            _ => {
                return Err(PyValueError::new_err(format!(
                "pid['anti_windup'] must be 'conditional', 'back_calculation' or 'none', got {s:?}"
            )))
            }
        };
    }
    Ok(Some(c))
}

/// A health-monitor configuration from a dict of `HealthConfig` fields (missing: default).
fn health_arg(d: Option<&Bound<'_, PyDict>>) -> PyResult<Option<HealthConfig>> {
    let Some(d) = d else { return Ok(None) };
    let mut c = HealthConfig::default();
    for (k, v) in d.iter() {
        let k: String = k.extract()?;
        let num = || -> PyResult<f64> {
            v.extract::<f64>()
                .map_err(|_| PyTypeError::new_err(format!("health[{k:?}] must be a number")))
        };
        let count = || -> PyResult<u32> {
            v.extract::<u32>().map_err(|_| {
                PyTypeError::new_err(format!("health[{k:?}] must be a non-negative integer"))
            })
        };
        match k.as_str() {
            "clip_fraction" => c.clip_fraction = num()?,
            "stuck_span" => c.stuck_span = num()?,
            "transient_crest" => c.transient_crest = num()?,
            "open_ca" => c.open_ca = num()?,
            "short_impedance" => c.short_impedance = num()?,
            "max_tan_delta" => c.max_tan_delta = num()?,
            "jump_factor" => c.jump_factor = num()?,
            "jump_floor" => c.jump_floor = num()?,
            "rs_rise" => c.rs_rise = num()?,
            "drift_fraction" => c.drift_fraction = num()?,
            "zero_command" => c.zero_command = num()?,
            "drift_settle" => c.drift_settle = num()?,
            "ramp_rate" => c.ramp_rate = num()?,
            "baseline_windows" => c.baseline_windows = count()?,
            "clear_windows" => c.clear_windows = count()?,
            "hold_mask" | "safe_mask" => {
                let m = v.extract::<u16>().map_err(|_| {
                    PyTypeError::new_err(format!("health[{k:?}] must be a 16-bit fault mask"))
                })?;
                if k == "hold_mask" {
                    c.hold_mask = m
                } else {
                    c.safe_mask = m
                }
            }
            "latch" => {
                c.latch = v
                    .extract::<bool>()
                    .map_err(|_| PyTypeError::new_err("health['latch'] must be a bool"))?
            }
            _ => {
                return Err(PyValueError::new_err(format!(
                    "health: unknown parameter {k:?}"
                )))
            }
        }
    }
    Ok(Some(c))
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
/// circuit : tuple
///     ``(rm, ct, rs, rp)``: ohm, farad, ohm, ohm.
/// supply : tuple
///     ``(rps, rpp, cf)``: ohm, ohm, farad.
/// method : str
///     Solver: ``"phasor"``, ``"a1_exact"``, ``"a1"`` or ``"a1_printed"``.
/// estimate : {"rs", "rp"}
///     Second unknown of the phasor solve.
/// chain_vnet, chain_vm : tuple, optional
///     ``(gain, attenuation, cutoff, q, offset, bits, v_min, v_max)`` of each channel's
///     chain (None: samples are volts at the network).
/// calibration : CalibrationMap, optional
///     Capacitance (F) → controlled variable (e.g. displacement, m).
/// filter_cutoff : float, optional
///     First-order low-pass on the controlled variable, Hz.
/// pid : dict, optional
///     ``kp``, ``ki``, ``kd`` and any other :class:`selfsense.Pid` parameter; its ``dt`` is
///     the update period.
/// algorithm : {"iq", "goertzel"}
///     Demodulator.
/// window : str or tuple
///     Window by name, or ``("kaiser", beta)``.
/// extra_tones : sequence of float
///     Further sensing tones, Hz (up to 7): each gets its own detector and phasor solve,
///     and ``Rs``, ``Ca``, ``Rp`` are identified jointly per window (multi-tone).
/// health : dict, optional
///     Health-monitor thresholds (fields of ``selfsense.health.HealthConfig``, SI units);
///     each record's ``faults`` column then holds the fault word (0 without).
#[pyclass(name = "Pipeline", module = "selfsense._core")]
#[derive(Clone)]
pub struct PyPipeline {
    inner: Pipeline,
}

#[pymethods]
impl PyPipeline {
    #[new]
    #[pyo3(signature = (f, fs, window_length, hop=None, *, circuit, supply, method="phasor", estimate="rs",
                        chain_vnet=None, chain_vm=None, calibration=None, filter_cutoff=None, pid=None,
                        algorithm="iq", window=None, extra_tones=vec![], health=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        f: f64,
        fs: f64,
        window_length: usize,
        hop: Option<usize>,
        circuit: (f64, f64, f64, f64),
        supply: (f64, f64, f64),
        method: &str,
        estimate: &str,
        chain_vnet: Option<ChainArgs>,
        chain_vm: Option<ChainArgs>,
        calibration: Option<PyRef<'_, PyCalibrationMap>>,
        filter_cutoff: Option<f64>,
        pid: Option<&Bound<'_, PyDict>>,
        algorithm: &str,
        window: Option<&Bound<'_, PyAny>>,
        extra_tones: Vec<f64>,
        health: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let hop = hop.unwrap_or(window_length);
        let window = match window {
            None => WindowKind::Rectangular,
            Some(w) => window_kind(w)?
                .ok_or_else(|| PyTypeError::new_err("window must be a name or ('kaiser', beta)"))?,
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
        let (rm, ct, rs, rp) = circuit;
        let (rps, rpp, cf) = supply;
        let cfg = PipelineConfig {
            detector,
            chain_vnet: chain_vnet.map(chain).transpose()?,
            chain_vm: chain_vm.map(chain).transpose()?,
            circuit: Circuit { rm, ct, rs, rp },
            supply: Supply { rps, rpp, cf },
            method: parse_method(method, estimate)?,
            calibration: calibration.map(|c| c.inner),
            filter_cutoff,
            pid: pid_arg(pid, hop as f64 / fs)?,
            extra_tones,
        };
        let mut inner = Pipeline::new(&cfg).py()?;
        inner.set_health(health_arg(health)?).py()?;
        Ok(Self { inner })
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
    /// ndarray of float64, shape (m, 13)
    ///     Records of the windows the gap completes.
    fn gap<'py>(&mut self, py: Python<'py>, n: u64) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let m = usize::try_from(n).map_or(usize::MAX, |n| self.inner.windows_for(n));
        let mut recs = vec![WindowRecord::default(); m];
        let pipe = &mut self.inner;
        py.detach(|| pipe.gap(n, &mut recs)).py()?;
        records_array(py, &recs)
    }

    /// HV command on the supply, V, for pipelines without a controller (the health
    /// monitor's 0 V baseline uses it; NaN: unknown).
    #[getter]
    fn get_drive(&self) -> f64 {
        self.inner.drive()
    }

    #[setter]
    fn set_drive(&mut self, v: f64) {
        self.inner.set_drive(v)
    }

    /// ``True`` while the health monitor holds the loop in its safe state.
    #[getter]
    fn safe(&self) -> bool {
        self.inner.health().is_some_and(|h| h.is_safe())
    }

    /// Leave a latched safe state (re-entered at once if a safe-mask fault persists).
    fn clear_latch(&mut self) {
        if let Some(h) = self.inner.health_mut() {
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
    /// ndarray of float64, shape (m, 13)
    ///     One record per completed window; columns named by :attr:`FIELDS`.
    fn process<'py>(
        &mut self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        with_frames(
            x,
            2,
            &mut Feed {
                py,
                pipe: &mut self.inner,
            },
        )
    }

    /// The reference the controller tracks (units of the calibrated variable).
    #[getter]
    fn get_setpoint(&self) -> f64 {
        self.inner.last().setpoint
    }

    #[setter]
    fn set_setpoint(&mut self, r: f64) {
        self.inner.set_setpoint(r)
    }

    /// The controller's integral term (command units); set it to start bumplessly from a
    /// known operating point (NaN without a controller).
    #[getter]
    fn get_integral(&mut self) -> f64 {
        self.inner.pid_mut().map_or(f64::NAN, |p| p.integral())
    }

    #[setter]
    fn set_integral(&mut self, v: f64) {
        if let Some(p) = self.inner.pid_mut() {
            p.set_integral(v);
        }
    }

    /// The last window's command (NaN before the first window or without a controller).
    #[getter]
    fn command(&self) -> f64 {
        self.inner.last().command
    }

    /// The last window's record (13 values, see :attr:`FIELDS`).
    #[getter]
    fn last(&self) -> [f64; NREC] {
        self.inner.last().to_array()
    }

    /// Windows that feeding ``n`` more samples completes.
    fn windows_for(&self, n: usize) -> usize {
        self.inner.windows_for(n)
    }

    /// Number of sensing tones.
    #[getter]
    fn tones(&self) -> usize {
        self.inner.tones()
    }

    /// Samples fed so far.
    #[getter]
    fn samples_seen(&self) -> u64 {
        self.inner.detector().samples_seen()
    }

    /// Forget the stream and the loop state.
    fn reset(&mut self) {
        self.inner.reset()
    }

    /// Names of the record columns.
    #[classattr]
    #[allow(non_snake_case)]
    fn FIELDS() -> [&'static str; NREC] {
        WindowRecord::FIELDS
    }
}

struct Feed<'a, 'py> {
    py: Python<'py>,
    pipe: &'a mut Pipeline,
}

impl<'py> FramesSink for Feed<'_, 'py> {
    type Out = Bound<'py, PyArray2<f64>>;

    fn feed<S: Sample>(&mut self, frames: &Frames<'_, S>) -> PyResult<Self::Out> {
        let m = self.pipe.windows_for(frames.len());
        let mut recs = vec![WindowRecord::default(); m];
        let pipe = &mut *self.pipe;
        if frames.len() * 2 > RELEASE_GIL_ABOVE {
            self.py.detach(|| pipe.process(frames, &mut recs)).py()?;
        } else {
            pipe.process(frames, &mut recs).py()?;
        }
        records_array(self.py, &recs)
    }
}

/// Records as an ``(m, 13)`` float64 array.
fn records_array<'py>(
    py: Python<'py>,
    recs: &[WindowRecord],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let out = PyArray2::<f64>::zeros(py, [recs.len(), NREC], false);
    {
        let mut rw = out.readwrite();
        let dst = rw
            .as_slice_mut()
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        for (d, r) in dst.chunks_exact_mut(NREC).zip(recs) {
            d.copy_from_slice(&r.to_array());
        }
    }
    Ok(out)
}

/// Many pipelines (an array of actuators, each with its own circuit, calibration and
/// controller) run in parallel with rayon; results are identical to running each alone.
///
/// Parameters
/// ----------
/// pipelines : sequence of Pipeline
///     The actuators' pipelines (copied: the batch owns its state).
/// threads : int, optional
///     Worker threads (default: the number of cores; ``RAYON_NUM_THREADS`` is not read).
#[pyclass(name = "PipelineBatch", module = "selfsense._core")]
pub struct PyPipelineBatch {
    pipes: Vec<Pipeline>,
    pool: rayon::ThreadPool,
}

#[pymethods]
impl PyPipelineBatch {
    #[new]
    #[pyo3(signature = (pipelines, threads=None))]
    fn new(pipelines: Vec<PyRef<'_, PyPipeline>>, threads: Option<usize>) -> PyResult<Self> {
        if pipelines.is_empty() {
            return Err(PyValueError::new_err(
                "pipelines: a batch needs at least one pipeline",
            ));
        }
        if threads == Some(0) {
            return Err(PyValueError::new_err(
                "threads = 0 is out of range: requires threads >= 1",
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
            .map_err(|e| {
                PyValueError::new_err(format!("threads: cannot start {n} threads: {e}"))
            })?;
        Ok(Self {
            pipes: pipelines.iter().map(|p| p.inner.clone()).collect(),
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
    /// ndarray of float64, shape (actuators, m, 13)
    ///     Records per actuator (every actuator must complete the same number of windows).
    fn process<'py>(
        &mut self,
        py: Python<'py>,
        x: PyReadonlyArray3<'py, i16>,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let shape = x.as_array().shape().to_vec();
        if shape[0] != self.pipes.len() || shape[2] != 2 {
            return Err(PyValueError::new_err(format!(
                "x must be shaped (actuators, n, 2) = ({}, n, 2), got {shape:?}",
                self.pipes.len()
            )));
        }
        let data = x
            .as_slice()
            .map_err(|_| PyValueError::new_err("x must be C-contiguous"))?;
        let n = shape[1];
        let m = self.pipes[0].windows_for(n);
        if self.pipes.iter().any(|p| p.windows_for(n) != m) {
            return Err(PyValueError::new_err("x: the actuators would complete different numbers of windows (different hops or positions)"));
        }
        let k = self.pipes.len();
        let frames: Vec<Frames<'_, i16>> = (0..k)
            .map(|i| Frames::interleaved(&data[2 * n * i..2 * n * (i + 1)], 2))
            .collect::<Result<_, _>>()
            .py()?;
        let mut recs = vec![WindowRecord::default(); m * self.pipes.len()];
        {
            let pipes = &mut self.pipes;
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
        }
        let out = PyArray3::<f64>::zeros(py, [self.pipes.len(), m, NREC], false);
        {
            let mut rw = out.readwrite();
            let dst = rw
                .as_slice_mut()
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            for (d, r) in dst.chunks_exact_mut(NREC).zip(&recs) {
                d.copy_from_slice(&r.to_array());
            }
        }
        Ok(out)
    }

    /// Set every actuator's setpoint (one value each).
    fn set_setpoints(&mut self, r: Vec<f64>) -> PyResult<()> {
        if r.len() != self.pipes.len() {
            return Err(PyValueError::new_err(format!(
                "r has {} values for {} actuators",
                r.len(),
                self.pipes.len()
            )));
        }
        for (p, v) in self.pipes.iter_mut().zip(r) {
            p.set_setpoint(v);
        }
        Ok(())
    }

    /// Number of actuators.
    fn __len__(&self) -> usize {
        self.pipes.len()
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
