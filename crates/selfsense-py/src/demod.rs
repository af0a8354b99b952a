//! `PhaseDetector`: the streaming single-bin DFT demodulator.
use crate::arrays::{detached_above, with_frames, FramesSink, RELEASE_GIL_ABOVE};
use crate::error::IntoPyResult;
use crate::error::{alloc_err, param_err, shape_err, type_err};
use crate::shared::{resumable_pymethods, NewArgs, Shared};
use numpy::{Complex64, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString, PyTuple};
use selfsense_core::demod::{Algorithm, DetectorConfig, Frames, PhaseDetector, Sample, WindowKind};

/// Streaming single-bin DFT phase detector for ``channels`` channels in lockstep.
///
/// Window ``k`` covers absolute samples ``[k*hop, k*hop + window_length)`` of the stream
/// (sample 0 is the first sample ever fed) and is emitted when its last sample arrives.
/// Its phasor is ``X_k = (2 / sum(w)) * sum_n w[n] x[k*hop + n] exp(-2j*pi*f*(k*hop + n)/fs)``,
/// so ``A*cos(2*pi*f*m/fs + phi)`` gives ``A*exp(1j*phi)`` in every window (exact for an
/// integer number of cycles per window and a rectangular window; otherwise up to the
/// leakage of the tone's negative-frequency image). Amplitudes are in input units (ADC
/// codes or volts), phases in radians, referenced to sample 0 of the stream.
///
/// Parameters
/// ----------
/// f : float
///     Sensing frequency, Hz, ``0 < f < fs/2`` (any value, not only integer bins).
/// fs : float
///     Sample rate, Hz, ``> 0``.
/// window_length : int
///     Window length ``N`` in samples, ``N >= 2``.
/// hop : int, optional
///     Samples between window starts ``H``, ``1 <= H <= N``; default ``N`` (back to back).
/// channels : int, default 2
///     Number of channels ``C`` demodulated in lockstep (the board has two: Vnet and Vm).
/// algorithm : {"iq", "goertzel", "iq_f32", "iq_q15"}, optional
///     ``"iq"`` (default, also for None): table-driven I/Q (vectorised; the fast path). ``"goertzel"``: Goertzel
///     recursion with the exact phase finish (no table). The kernels made for
///     microcontrollers (``firmware/``, ``docs/mcu.md``): ``"iq_f32"``, the table and its
///     sums in float32 (within about 1e-5 relative of ``"iq"``); ``"iq_q15"``, exact
///     integer sums of int16 codes against a Q15 table (within about 1e-6 relative; the
///     same bits on every machine and for any cutting of the stream; int16 input only,
///     windows up to 2^23 samples).
/// window : str, tuple or array_like, default "rect"
///     ``"rect"``, ``"hann"``, ``"hamming"``, ``"blackman"``, ``"blackmanharris"``,
///     ``"flattop"``, ``("kaiser", beta)`` (periodic forms, as ``scipy.signal.get_window``),
///     or an array of ``N`` non-negative weights.
///
/// Notes
/// -----
/// Output rate is ``fs / hop`` phasors per second per channel. Output ``k`` is available
/// once sample ``k*hop + N - 1`` has been fed; for a symmetric window its group delay is
/// ``(N - 1) / 2`` samples behind that last sample.
///
/// A detector may be shared between threads: every call holds an internal lock, so calls
/// from several threads run one after another, each whole (the stream is the calls in the
/// order they got the lock). Its state can be saved and restored (:meth:`checkpoint`,
/// :meth:`restore`) and it pickles (protocol >= 2) with its stream position.
#[pyclass(name = "PhaseDetector", module = "selfsense._core", frozen)]
pub struct PyPhaseDetector {
    inner: Shared<PhaseDetector>,
    window_name: String,
    /// Caller-given window weights (to rebuild the detector when unpickling).
    weights: Option<Vec<f64>>,
}

pub(crate) fn int_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<usize> {
    if obj.is_instance_of::<pyo3::types::PyBool>() || obj.is_instance_of::<pyo3::types::PyFloat>() {
        return Err(type_err(
            name,
            format!("{name} must be an integer, got {}", obj.get_type().name()?),
        ));
    }
    let v: i128 = obj
        .call_method0("__index__")
        .and_then(|i| i.extract())
        .map_err(|_| {
            type_err(
                name,
                format!(
                    "{name} must be an integer, got {}",
                    obj.get_type()
                        .name()
                        .map(|n| n.to_string())
                        .unwrap_or_default()
                ),
            )
        })?;
    usize::try_from(v).map_err(|_| {
        param_err(
            name,
            format!("{name} = {v} is out of range: must be a non-negative integer"),
        )
    })
}

/// `obj` as the binding class `T`, or a `ParameterTypeError` naming `name`, what it
/// expects (`what`, e.g. `"a selfsense.Circuit"`) and the type it got.
pub(crate) fn typed_arg<'py, T>(obj: &Bound<'py, PyAny>, name: &str, what: &str) -> PyResult<T>
where
    T: for<'a> pyo3::FromPyObject<'a, 'py>,
{
    obj.extract::<T>().map_err(|_| {
        type_err(
            name,
            format!(
                "{name}: expected {what}, got {}",
                obj.get_type()
                    .name()
                    .map(|n| n.to_string())
                    .unwrap_or_default()
            ),
        )
    })
}

pub(crate) fn float_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<f64> {
    if obj.is_instance_of::<pyo3::types::PyBool>() {
        return Err(type_err(
            name,
            format!("{name} must be a real number, got bool"),
        ));
    }
    crate::arrays::refuse_complex(name, obj)?;
    obj.extract::<f64>().map_err(|_| {
        type_err(
            name,
            format!(
                "{name} must be a real number, got {}",
                obj.get_type()
                    .name()
                    .map(|n| n.to_string())
                    .unwrap_or_default()
            ),
        )
    })
}

pub(crate) fn parse_algorithm(s: &str) -> PyResult<Algorithm> {
    s.parse()
        .map_err(|e| param_err("algorithm", format!("{e}, got {s:?}")))
}

fn named_window(name: &str, beta: Option<f64>) -> PyResult<WindowKind> {
    if name.eq_ignore_ascii_case("kaiser") {
        return beta.map(WindowKind::Kaiser).ok_or_else(|| {
            param_err(
                "window",
                "window 'kaiser' needs its beta: pass window=('kaiser', beta)",
            )
        });
    }
    let k: WindowKind = name
        .parse()
        .map_err(|e| param_err("window", format!("{e}, got {name:?}")))?;
    if beta.is_some() {
        return Err(param_err(
            "window",
            format!("window {name:?} takes no parameter"),
        ));
    }
    Ok(k)
}

/// A window given by name (`"hann"`) or as `("kaiser", beta)`; `None` for anything else
/// (an array of weights, handled by the caller).
pub(crate) fn window_kind(w: &Bound<'_, PyAny>) -> PyResult<Option<WindowKind>> {
    if let Ok(s) = w.cast::<PyString>() {
        return named_window(s.to_str()?, None).map(Some);
    }
    if let Ok(t) = w.cast::<PyTuple>() {
        if t.len() == 2 {
            if let Ok(s) = t.get_item(0)?.cast::<PyString>() {
                let beta = float_arg(&t.get_item(1)?, "beta")?;
                return named_window(s.to_str()?, Some(beta)).map(Some);
            }
        }
    }
    Ok(None)
}

fn kind_name(k: WindowKind) -> String {
    match k {
        WindowKind::Rectangular => "rect".into(),
        WindowKind::Hann => "hann".into(),
        WindowKind::Hamming => "hamming".into(),
        WindowKind::Blackman => "blackman".into(),
        WindowKind::BlackmanHarris => "blackmanharris".into(),
        WindowKind::FlatTop => "flattop".into(),
        WindowKind::Kaiser(b) => format!("('kaiser', {b})"),
    }
}

resumable_pymethods! {
    "PhaseDetector",
    checkpoint: {
        /// Save the detector's state: stream position and every open window's accumulators.
        ///
        /// Returns
        /// -------
        /// bytes
        ///     A versioned, checksummed checkpoint (format version
        ///     ``selfsense._core.STATE_VERSION``). It does not hold the configuration: restore
        ///     it into a detector built with the same parameters (its fingerprint is checked).
        ///
        /// Examples
        /// --------
        /// >>> import numpy as np
        /// >>> from selfsense import PhaseDetector
        /// >>> x = np.cos(2 * np.pi * 0.01 * np.arange(2500))[:, None] * [1.0, 0.5]
        /// >>> a = PhaseDetector(10e3, 1e6, 1000)
        /// >>> z1 = a.process(x[:1234])
        /// >>> b = PhaseDetector(10e3, 1e6, 1000)
        /// >>> b.restore(a.checkpoint())
        /// >>> bool(np.array_equal(b.process(x[1234:]), a.process(x[1234:])))
        /// True
    },
    restore: {
        /// Resume from a checkpoint: the next sample fed continues the saved stream, and the
        /// phasors are bit-identical to those of the detector that was saved.
        ///
        /// Parameters
        /// ----------
        /// state : bytes
        ///     From :meth:`checkpoint` of a detector with the same parameters.
        ///
        /// Raises
        /// ------
        /// StateError (a SelfsenseError and ValueError)
        ///     Not a checkpoint, corrupted, another format version or kind of object, a
        ///     differently configured detector, or inconsistent values; the detector is then
        ///     left unchanged.
    },
    delegate: {
        /// Forget the stream: the next sample fed is sample 0 again.
        fn reset();
        /// Samples (per channel) fed so far.
        #[getter]
        fn samples_seen() -> u64;
        /// Windows emitted so far.
        #[getter]
        fn windows_emitted() -> u64;
    },
    config: {
        /// Sensing frequency, Hz.
        #[getter]
        fn f() -> f64 = f;
        /// Sample rate, Hz.
        #[getter]
        fn fs() -> f64 = fs;
        /// Window length, samples.
        #[getter]
        fn window_length() -> usize = window_len;
        /// Hop between window starts, samples.
        #[getter]
        fn hop() -> usize = hop;
        /// Number of channels.
        #[getter]
        fn channels() -> usize = channels;
    },
    impl PyPhaseDetector {
        #[new]
        #[pyo3(signature = (f, fs, window_length, hop=None, channels=None, algorithm=None, window=None))]
        fn new(
            f: &Bound<'_, PyAny>,
            fs: &Bound<'_, PyAny>,
            window_length: &Bound<'_, PyAny>,
            hop: Option<&Bound<'_, PyAny>>,
            channels: Option<&Bound<'_, PyAny>>,
            algorithm: Option<&Bound<'_, PyAny>>,
            window: Option<&Bound<'_, PyAny>>,
        ) -> PyResult<Self> {
            let algorithm = match algorithm {
                None => Algorithm::TableIq,
                Some(a) => match a.cast::<PyString>() {
                    Ok(s) => parse_algorithm(s.to_str()?)?,
                    Err(_) => {
                        return Err(type_err(
                            "algorithm",
                            format!(
                                "algorithm must be a string, 'iq', 'goertzel', 'iq_f32' or 'iq_q15', got {}",
                                a.get_type()
                                    .name()
                                    .map(|n| n.to_string())
                                    .unwrap_or_default()
                            ),
                        ))
                    }
                },
            };
            let window_len = int_arg(window_length, "window_length")?;
            let cfg = DetectorConfig {
                f: float_arg(f, "f")?,
                fs: float_arg(fs, "fs")?,
                window_len,
                hop: match hop {
                    Some(h) if !h.is_none() => int_arg(h, "hop")?,
                    _ => window_len,
                },
                channels: match channels {
                    Some(c) if !c.is_none() => int_arg(c, "channels")?,
                    _ => 2,
                },
                algorithm,
                window: WindowKind::Rectangular,
            };
            let Some(w) = window.filter(|w| !w.is_none()) else {
                return Ok(Self {
                    inner: Shared::new(PhaseDetector::new(cfg).py()?),
                    window_name: "rect".into(),
                    weights: None,
                });
            };
            if let Some(kind) = window_kind(w)? {
                let inner = PhaseDetector::new(DetectorConfig {
                    window: kind,
                    ..cfg
                })
                .py()?;
                return Ok(Self {
                    inner: Shared::new(inner),
                    window_name: kind_name(kind),
                    weights: None,
                });
            }
            let arr = w
                .py()
                .import("numpy")?
                .call_method1("asarray", (w, "float64"))
                .map_err(|_| {
                    type_err(
                        "window",
                        "window must be a name, ('kaiser', beta) or a 1-D array of weights",
                    )
                })?;
            let ndim: usize = arr.getattr("ndim")?.extract()?;
            if ndim != 1 {
                return Err(shape_err("window", format!(
                    "window must be a name, ('kaiser', beta) or a 1-D array of weights, got a {ndim}-D array"
                )));
            }
            let weights: Vec<f64> = arr.extract()?;
            let inner = PhaseDetector::with_weights(cfg, &weights).py()?;
            Ok(Self {
                inner: Shared::new(inner),
                window_name: "custom".into(),
                weights: Some(weights),
            })
        }

        /// Feed a block of samples and return the phasors of the windows it completes.
        ///
        /// Parameters
        /// ----------
        /// x : ndarray or sequence of ndarray
        ///     Samples shaped ``(n, channels)`` (or ``(n,)`` for one channel), or a list/tuple
        ///     of ``channels`` 1-D arrays of equal length. dtype int16, uint16, int32, uint32
        ///     (raw ADC codes), float32 or float64 (volts); borrowed without a copy when the
        ///     strides allow. Any ``n >= 0``.
        ///
        /// Returns
        /// -------
        /// ndarray of complex128, shape (m, channels)
        ///     One phasor per completed window and channel, in input units and radians.
        ///
        /// Raises
        /// ------
        /// ShapeError (a ParameterError, a ValueError)
        ///     Wrong channel count or dimensions (the detector's state is then unchanged).
        /// ParameterError (a SelfsenseError and ValueError)
        ///     NaN/inf in float input (``index`` is the element; the state is unchanged).
        /// ParameterTypeError (a SelfsenseError and TypeError)
        ///     Unsupported dtype.
        fn process<'py>(
            &self,
            py: Python<'py>,
            x: &Bound<'py, PyAny>,
        ) -> PyResult<Bound<'py, PyArray2<Complex64>>> {
            let channels = self.cfg(py).channels;
            with_frames(
                x,
                channels,
                &mut Feed {
                    py,
                    det: &self.inner,
                },
            )
        }

        /// Number of windows that feeding ``n`` more samples would emit.
        fn outputs_for(&self, n: &Bound<'_, PyAny>) -> PyResult<usize> {
            let py = n.py();
            let n = int_arg(n, "n")?;
            let det = self.inner.lock(py);
            if det.samples_seen().checked_add(n as u64).is_none() {
                return Err(param_err(
                    "n",
                    format!("n = {n} is out of range: samples_seen + n must be below 2^64"),
                ));
            }
            Ok(det.outputs_for(n))
        }

        /// First absolute sample index covered by window ``k`` (``k * hop``).
        fn window_start(&self, k: &Bound<'_, PyAny>) -> PyResult<u64> {
            let py = k.py();
            let k = int_arg(k, "k")?;
            self.inner.lock(py).window_start(k as u64).ok_or_else(|| {
                param_err(
                    "k",
                    format!("k = {k} is out of range: k * hop must be below 2^64"),
                )
            })
        }

        /// ``"iq"``, ``"goertzel"``, ``"iq_f32"`` or ``"iq_q15"``.
        #[getter]
        fn algorithm(&self, py: Python<'_>) -> &'static str {
            self.cfg(py).algorithm.name()
        }

        /// The window's name (``"custom"`` for caller-given weights).
        #[getter]
        fn window(&self) -> String {
            self.window_name.clone()
        }

        /// Pickle support: the constructor's arguments.
        fn __getnewargs_ex__<'py>(&self, py: Python<'py>) -> NewArgs<'py> {
            let c = self.cfg(py);
            let window = match &self.weights {
                Some(w) => PyArray1::from_slice(py, w).into_any(),
                None => window_obj(py, c.window)?,
            };
            let args = (
                c.f,
                c.fs,
                c.window_len,
                c.hop,
                c.channels,
                c.algorithm.name(),
                window,
            )
                .into_pyobject(py)?;
            Ok((args, PyDict::new(py)))
        }

        fn __repr__(&self, py: Python<'_>) -> String {
            let c = self.cfg(py);
            format!(
                "PhaseDetector(f={:?}, fs={:?}, window_length={}, hop={}, channels={}, algorithm='{}', window={})",
                c.f,
                c.fs,
                c.window_len,
                c.hop,
                c.channels,
                c.algorithm.name(),
                if self.window_name.starts_with('(') { self.window_name.clone() } else { format!("'{}'", self.window_name) }
            )
        }
    }
}

/// Feeds a detector and returns its phasors as a new `(m, C)` array.
///
/// The lock is held from counting the windows to the end of the core call, so the count
/// and the stream position cannot be changed in between by another thread; no Python
/// object is touched while it is held (the phasors go to a Rust buffer first).
struct Feed<'a, 'py> {
    py: Python<'py>,
    det: &'a Shared<PhaseDetector>,
}

impl<'py> FramesSink for Feed<'_, 'py> {
    type Out = Bound<'py, PyArray2<Complex64>>;

    fn feed<S: Sample>(&mut self, frames: &Frames<'_, S>) -> PyResult<Self::Out> {
        let (buf, c) = {
            let mut guard = self.det.lock(self.py);
            let det = &mut *guard;
            let c = det.config().channels;
            let mut buf = phasor_buffer(det.outputs_for(frames.len()), c)?;
            let n = frames.len() * c;
            detached_above(self.py, n, RELEASE_GIL_ABOVE, || {
                det.process(frames, &mut buf)
            })
            .py()?;
            (buf, c)
        };
        let m = buf.len() / c;
        let arr = numpy::ndarray::Array2::from_shape_vec((m, c), buf)
            .map_err(|e| shape_err("x", e.to_string()))?;
        Ok(PyArray2::from_owned_array(self.py, arr))
    }
}

/// A zeroed buffer for the phasors of `m` windows of `c` channels; an `AllocationError`
/// naming `x` and the size in bytes when it cannot be allocated (instead of aborting).
fn phasor_buffer(m: usize, c: usize) -> PyResult<Vec<Complex64>> {
    let too_big = || {
        let bytes = m as u128 * c as u128 * std::mem::size_of::<Complex64>() as u128;
        alloc_err(
            "x",
            format!(
                "x: the phasors of {m} windows of {c} channels need {bytes} bytes, which cannot \
                 be allocated; process the stream in blocks"
            ),
        )
    };
    let len = m.checked_mul(c).ok_or_else(too_big)?;
    let mut buf = Vec::new();
    buf.try_reserve_exact(len).map_err(|_| too_big())?;
    buf.resize(len, Complex64::new(0.0, 0.0));
    Ok(buf)
}

/// A window as the constructors take it: a name, or `("kaiser", beta)`.
pub(crate) fn window_obj(py: Python<'_>, k: WindowKind) -> PyResult<Bound<'_, PyAny>> {
    Ok(match k {
        WindowKind::Kaiser(b) => ("kaiser", b).into_pyobject(py)?.into_any(),
        k => kind_name(k).into_pyobject(py)?.into_any(),
    })
}

/// Checkpoints, pickling and the lock (not exported as methods).
impl PyPhaseDetector {
    fn cfg(&self, py: Python<'_>) -> DetectorConfig {
        *self.inner.lock(py).config()
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyPhaseDetector>()
}
