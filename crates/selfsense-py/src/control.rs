//! `Pid`, `LowPass1`, `Biquad`: the loop's controllers, streaming and block-wise.
use crate::demod::float_arg;
use crate::error::IntoPyResult;
use crate::error::{param_err, shape_err, type_err};
use crate::shared::{resumable_pymethods, NewArgs, Shared};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use selfsense_core::control::{AntiWindup, Biquad, LowPass1, Pid, PidConfig};

/// PID controller (parallel form, derivative on measurement, filtered derivative).
///
/// ``P = kp*(b*r - y)``, ``I = ki*integral(r - y)`` (limited to ``[int_min, int_max]``),
/// ``D = kd*d/dt(c*r - y)/(1 + tf*s)``, ``u = clamp(P + I + D + ff, out_min, out_max)``
/// then slew-limited to ``|du/dt| <= slew``. Integral by backward Euler, derivative filter
/// by backward Euler; the first step after a reset primes the derivative (no kick).
///
/// Parameters
/// ----------
/// kp : float
///     Proportional gain (command units per measurement unit).
/// ki : float
///     Integral gain, 1/s.
/// kd : float
///     Derivative gain, s.
/// dt : float
///     Nominal step, s (> 0); ``step(..., dt=...)`` may override it per step.
/// tf : float, default 0
///     Derivative filter time constant, s (0 = unfiltered).
/// b : float, default 1
///     Setpoint weight in the proportional term.
/// c : float, default 0
///     Setpoint weight in the derivative term (0: derivative on measurement).
/// out_min, out_max : float, default -inf, inf
///     Output limits.
/// int_min, int_max : float, default -inf, inf
///     Limits of the integral term (command units), separate from the output limits.
/// slew : float, default inf
///     Output slew-rate limit, command units per second.
/// anti_windup : {"conditional", "back_calculation", "none"}, default "conditional"
///     Integrator anti-windup scheme.
/// tt : float, optional
///     Back-calculation tracking time constant, s; default ``dt``.
///
/// Notes
/// -----
/// A non-finite setpoint, measurement, feed-forward or dt holds the last output, leaves the
/// state unchanged and raises the ``NAN_HOLD`` flag (see :class:`selfsense.PidFlags`).
///
/// A controller may be shared between threads (an internal lock makes every call run
/// whole, one after another); its state can be saved and restored (:meth:`checkpoint`,
/// :meth:`restore`) and it pickles (protocol >= 2) with its state.
#[pyclass(name = "Pid", module = "selfsense._core", frozen)]
pub struct PyPid {
    inner: Shared<Pid>,
}

/// An anti-windup scheme by name (the core's parser, shared with `Pipeline`'s `pid`).
pub(crate) fn parse_aw(s: &str) -> PyResult<AntiWindup> {
    s.parse()
        .map_err(|e| param_err("anti_windup", format!("{e}, got {s:?}")))
}

/// `K` real coefficients named `name`, or a typed error naming it and the count.
fn coefficients<const K: usize>(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<[f64; K]> {
    let v: Vec<Bound<'_, PyAny>> = obj.try_iter().and_then(|it| it.collect()).map_err(|_| {
        type_err(
            name,
            format!("{name}: expected a sequence of {K} real numbers"),
        )
    })?;
    if v.len() != K {
        return Err(shape_err(
            name,
            format!("{name}: expected {K} coefficients, got {}", v.len()),
        ));
    }
    let mut out = [0.0; K];
    for (o, x) in out.iter_mut().zip(&v) {
        *o = float_arg(x, name)?;
    }
    Ok(out)
}

/// A step length given to `step`: `None` (the nominal one) or a finite, positive time in
/// seconds; anything else raises `ParameterError` naming `dt` (the core would ignore it).
fn step_dt_arg(dt: Option<&Bound<'_, PyAny>>) -> PyResult<Option<f64>> {
    let Some(dt) = dt.filter(|d| !d.is_none()) else {
        return Ok(None);
    };
    let v = float_arg(dt, "dt")?;
    if !(v.is_finite() && v > 0.0) {
        return Err(param_err(
            "dt",
            format!("dt = {v} is out of range: requires 0 < dt < inf (seconds)"),
        ));
    }
    Ok(Some(v))
}

/// A scalar, or an array with one value per step.
enum Series<'py> {
    Scalar(f64),
    Array(PyReadonlyArray1<'py, f64>),
}

impl Series<'_> {
    fn len(&self) -> Option<usize> {
        match self {
            Series::Scalar(_) => None,
            Series::Array(a) => Some(a.as_array().len()),
        }
    }

    /// The values as a slice view: `(slice, step)` with step 0 for a held scalar.
    fn view(&self) -> (&[f64], usize) {
        match self {
            Series::Scalar(v) => (std::slice::from_ref(v), 0),
            Series::Array(a) => (a.as_slice().unwrap_or(&[]), 1),
        }
    }
}

fn series<'py>(name: &str, obj: Option<&Bound<'py, PyAny>>, default: f64) -> PyResult<Series<'py>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(Series::Scalar(default));
    };
    crate::arrays::refuse_complex(name, obj)?;
    if !obj.hasattr("dtype")? && !obj.is_instance_of::<pyo3::types::PyFloat>() {
        // a list or another sequence: complex elements make a complex array
        let a = obj.py().import("numpy")?.call_method1("asarray", (obj,));
        if let Ok(a) = a {
            crate::arrays::refuse_complex(name, &a)?;
        }
    }
    if let Ok(v) = obj.extract::<f64>() {
        return Ok(Series::Scalar(v));
    }
    let arr =
        crate::arrays::contiguous_f64(name, obj, "cannot convert to a float64 array", |n, m| {
            param_err(n, m)
        })?;
    let arr = arr
        .cast_into::<PyArray1<f64>>()
        .map_err(|_| shape_err(name, format!("{name} must be a scalar or a 1-D array")))?;
    Ok(Series::Array(arr.readonly()))
}

resumable_pymethods! {
    "Pid",
    checkpoint: {
        /// Save the controller's state (integral, derivative filter, previous error, last
        /// output, manual mode).
        ///
        /// Returns
        /// -------
        /// bytes
        ///     A versioned, checksummed checkpoint; restore it into a ``Pid`` with the same
        ///     parameters (their fingerprint is checked).
    },
    restore: {
        /// Resume from a checkpoint; the following steps are bit-identical to those of the
        /// saved controller.
        ///
        /// Parameters
        /// ----------
        /// state : bytes
        ///     From :meth:`checkpoint` of a ``Pid`` with the same parameters.
        ///
        /// Raises
        /// ------
        /// StateError (a SelfsenseError and ValueError)
        ///     Not a checkpoint, corrupted, another version or kind, other parameters, or
        ///     non-finite values; the controller is then left unchanged.
    },
    delegate: {
        /// Switch to automatic mode (bumpless).
        fn set_auto();
        /// Forget the state (integral, derivative, last output).
        fn reset();
    },
    impl PyPid {
        #[new]
        #[pyo3(signature = (kp, ki, kd, dt, *, tf=0.0, b=1.0, c=0.0, out_min=f64::NEG_INFINITY, out_max=f64::INFINITY,
                            int_min=f64::NEG_INFINITY, int_max=f64::INFINITY, slew=f64::INFINITY, anti_windup="conditional", tt=None))]
        #[allow(clippy::too_many_arguments)]
        fn new(
            kp: f64,
            ki: f64,
            kd: f64,
            dt: f64,
            tf: f64,
            b: f64,
            c: f64,
            out_min: f64,
            out_max: f64,
            int_min: f64,
            int_max: f64,
            slew: f64,
            anti_windup: &str,
            tt: Option<f64>,
        ) -> PyResult<Self> {
            let cfg = PidConfig {
                kp,
                ki,
                kd,
                dt,
                tf,
                b,
                c,
                out_min,
                out_max,
                int_min,
                int_max,
                slew,
                anti_windup: parse_aw(anti_windup)?,
                tt: tt.unwrap_or(dt),
            };
            Ok(Self {
                inner: Shared::new(Pid::new(cfg).py()?),
            })
        }

        /// One control step; returns the command ``u``.
        ///
        /// Parameters
        /// ----------
        /// setpoint : float
        ///     Reference ``r`` (measurement units).
        /// measurement : float
        ///     Measured value ``y``.
        /// feedforward : float, default 0
        ///     Added to the command before the limits.
        /// dt : float, optional
        ///     Step length, s; default the nominal ``dt``.
        ///
        /// Returns
        /// -------
        /// float
        ///     The command; its parts are in :attr:`terms`.
        #[pyo3(signature = (setpoint, measurement, feedforward=None, dt=None))]
        fn step(
            &self,
            py: Python<'_>,
            setpoint: &Bound<'_, PyAny>,
            measurement: &Bound<'_, PyAny>,
            feedforward: Option<&Bound<'_, PyAny>>,
            dt: Option<&Bound<'_, PyAny>>,
        ) -> PyResult<f64> {
            let setpoint = float_arg(setpoint, "setpoint")?;
            let measurement = float_arg(measurement, "measurement")?;
            let feedforward = match feedforward {
                Some(v) if !v.is_none() => float_arg(v, "feedforward")?,
                _ => 0.0,
            };
            let dt = step_dt_arg(dt)?;
            let mut pid = self.inner.lock(py);
            Ok(match dt {
                Some(dt) => pid.step_dt(setpoint, measurement, feedforward, dt).u,
                None => pid.step(setpoint, measurement, feedforward).u,
            })
        }

        /// The integral term (settable, clamped to the integral limits; NaN and
        /// infinities raise ``ParameterError`` naming ``integral``).
        #[getter]
        fn integral(&self, py: Python<'_>) -> f64 {
            self.inner.lock(py).integral()
        }

        #[setter]
        fn set_integral(&self, py: Python<'_>, v: &Bound<'_, PyAny>) -> PyResult<()> {
            let v = float_arg(v, "integral")?;
            if !v.is_finite() {
                return Err(param_err(
                    "integral",
                    format!("integral = {v} is out of range: requires a finite value"),
                ));
            }
            self.inner.lock(py).set_integral(v);
            Ok(())
        }

        /// Run a block of steps (state carries over from and to streaming steps).
        ///
        /// Parameters
        /// ----------
        /// setpoint : float or array_like
        ///     Reference per step (a scalar is held).
        /// measurement : array_like
        ///     Measurement per step; its length sets the number of steps.
        /// feedforward : float or array_like, optional
        ///     Feed-forward per step (default 0).
        /// dt : float or array_like, optional
        ///     Step lengths, s (default the nominal ``dt``).
        /// terms : bool, default True
        ///     Also return the parts ``p``, ``i``, ``d``, ``ff`` (False: only ``u`` and
        ///     ``flags``).
        /// out : ndarray of float64, optional
        ///     A buffer of one value per step to write the commands into (with
        ///     ``terms=False``); reusing it across calls avoids fresh memory, the fastest form.
        ///     The result then holds ``u`` (this buffer) and ``flags_any`` (the OR of every
        ///     step's flags).
        ///
        /// Returns
        /// -------
        /// dict of ndarray
        ///     ``u`` (float64) and ``flags`` (uint8), and with ``terms`` ``p``, ``i``, ``d``,
        ///     ``ff``, one per step.
        #[pyo3(signature = (setpoint, measurement, feedforward=None, dt=None, terms=true, out=None))]
        fn run<'py>(
            &self,
            setpoint: &Bound<'py, PyAny>,
            measurement: &Bound<'py, PyAny>,
            feedforward: Option<&Bound<'py, PyAny>>,
            dt: Option<&Bound<'py, PyAny>>,
            terms: bool,
            out: Option<Bound<'py, PyAny>>,
        ) -> PyResult<Bound<'py, PyDict>> {
            let py = setpoint.py();
            // a typed argument would fail with "'ndarray' object is not an instance of
            // 'ndarray'" for a float32 or 2-D buffer: name it instead
            let out = out
                .filter(|o| !o.is_none())
                .map(|o| {
                    o.cast_into::<PyArray1<f64>>()
                        .map_err(|_| shape_err("out", "out must be a 1-D float64 array"))
                })
                .transpose()?;
            let y = series("measurement", Some(measurement), f64::NAN)?;
            let r = series("setpoint", Some(setpoint), f64::NAN)?;
            let ff = series("feedforward", feedforward, 0.0)?;
            let dt0 = self.inner.lock(py).config().dt; // the configuration never changes
            let dts = series("dt", dt, dt0)?;
            let n = y.len().ok_or_else(|| {
                shape_err(
                    "measurement",
                    "measurement must be a 1-D array (one value per step)",
                )
            })?;
            for (name, s) in [("setpoint", &r), ("feedforward", &ff), ("dt", &dts)] {
                if let Some(l) = s.len().filter(|&l| l != n) {
                    return Err(shape_err(
                        name,
                        format!(
                        "{name} has {l} values but measurement has {n}: give one per step or a scalar"
                    ),
                    ));
                }
            }
            let (ys, _) = y.view();
            let ((rs, rk), (fs, fk), (ds, dk)) = (r.view(), ff.view(), dts.view());
            let nominal = rk == 0 && fk == 0 && dk == 0 && ds[0] == dt0;
            let mut guard = self.inner.lock(py);
            // Step a local copy (the controller is `Copy`): its state then lives in registers
            // instead of being stored to and reloaded from the Python object every step. The
            // lock is held throughout, so the block is one atomic update.
            let mut pid = *guard;
            let block = Block {
                n,
                r: (rs, rk),
                y: ys,
                ff: (fs, fk),
                dt: (ds, dk),
                nominal,
            };
            let result = Self::run_loop(py, &mut pid, block, terms, out);
            *guard = pid;
            result
        }

        /// ``(u, p, i, d, ff, flags)`` of the last step.
        #[getter]
        fn terms(&self, py: Python<'_>) -> (f64, f64, f64, f64, f64, u8) {
            let o = self.inner.lock(py).last();
            (o.u, o.p, o.i, o.d, o.ff, o.flags)
        }

        /// Status bits of the last step (see :class:`selfsense.PidFlags`).
        #[getter]
        fn flags(&self, py: Python<'_>) -> u8 {
            self.inner.lock(py).last().flags
        }

        /// Switch to manual mode with output ``u`` (the integral tracks: bumpless return).
        fn set_manual(&self, py: Python<'_>, u: f64) -> PyResult<()> {
            if !u.is_finite() {
                return Err(param_err("u", format!("u must be finite, got {u}")));
            }
            self.inner.lock(py).set_manual(u);
            Ok(())
        }

        /// ``True`` in manual mode.
        #[getter]
        fn manual(&self, py: Python<'_>) -> bool {
            self.inner.lock(py).is_manual()
        }

        /// Pickle support: the constructor's arguments.
        fn __getnewargs_ex__<'py>(&self, py: Python<'py>) -> NewArgs<'py> {
            let c = *self.inner.lock(py).config();
            let kw = pid_kwargs(py, &c)?;
            Ok(((c.kp, c.ki, c.kd, c.dt).into_pyobject(py)?, kw))
        }

        fn __repr__(&self, py: Python<'_>) -> String {
            let c = *self.inner.lock(py).config();
            format!(
                "Pid(kp={}, ki={}, kd={}, dt={}, tf={}, b={}, c={}, out_min={}, out_max={}, int_min={}, int_max={}, slew={}, anti_windup='{}', tt={})",
                c.kp, c.ki, c.kd, c.dt, c.tf, c.b, c.c, c.out_min, c.out_max, c.int_min, c.int_max, c.slew, c.anti_windup.name(), c.tt
            )
        }
    }
}

/// The keyword arguments (everything but `kp`, `ki`, `kd`, `dt`) that rebuild a `Pid`
/// with configuration `c`.
pub(crate) fn pid_kwargs<'py>(py: Python<'py>, c: &PidConfig) -> PyResult<Bound<'py, PyDict>> {
    let kw = PyDict::new(py);
    for (k, v) in [
        ("tf", c.tf),
        ("b", c.b),
        ("c", c.c),
        ("out_min", c.out_min),
        ("out_max", c.out_max),
        ("int_min", c.int_min),
        ("int_max", c.int_max),
        ("slew", c.slew),
        ("tt", c.tt),
    ] {
        kw.set_item(k, v)?;
    }
    kw.set_item("anti_windup", c.anti_windup.name())?;
    Ok(kw)
}

/// The inputs of one `Pid.run` block: `n` steps; each series as `(values, step)`, step 0
/// for a held scalar; `nominal` when setpoint and feed-forward are held and every step is
/// the nominal `dt`.
struct Block<'a> {
    n: usize,
    r: (&'a [f64], usize),
    y: &'a [f64],
    ff: (&'a [f64], usize),
    dt: (&'a [f64], usize),
    nominal: bool,
}

impl PyPid {
    fn run_loop<'py>(
        py: Python<'py>,
        pid: &mut Pid,
        block: Block<'_>,
        terms: bool,
        out: Option<Bound<'py, PyArray1<f64>>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let Block {
            n,
            r: (rs, rk),
            y: ys,
            ff: (fs, fk),
            dt: (ds, dk),
            nominal,
        } = block;
        let result = PyDict::new(py);
        if let Some(buf) = out {
            // commands only, into the caller's (reused) buffer: no fresh memory per call
            if terms {
                return Err(param_err(
                    "out",
                    "out: give terms=False with an output buffer",
                ));
            }
            {
                let mut rw = buf
                    .try_readwrite()
                    .map_err(|e| param_err("out", format!("out: {e}")))?;
                let u = rw
                    .as_slice_mut()
                    .map_err(|_| shape_err("out", "out must be a contiguous float64 array"))?;
                if u.len() != n {
                    return Err(shape_err(
                        "out",
                        format!("out has {} values but measurement has {n}", u.len()),
                    ));
                }
                let mut any = 0u8;
                for k in 0..n {
                    let o = pid.step_dt(rs[k * rk], ys[k], fs[k * fk], ds[k * dk]);
                    u[k] = o.u;
                    any |= o.flags;
                }
                result.set_item("flags_any", any)?;
            }
            result.set_item("u", buf)?;
            return Ok(result);
        }
        let out = result;
        let mut u = crate::records::filled("measurement", n, 0.0)?;
        let mut flags = crate::records::filled("measurement", n, 0u8)?;
        if !terms {
            if nominal {
                // the common case: held setpoint, no feed-forward series, the nominal dt
                let (r0, f0) = (rs[0], fs[0]);
                for ((uk, fl), &yk) in u.iter_mut().zip(flags.iter_mut()).zip(ys) {
                    let o = pid.step(r0, yk, f0);
                    (*uk, *fl) = (o.u, o.flags);
                }
            } else {
                for k in 0..n {
                    let o = pid.step_dt(rs[k * rk], ys[k], fs[k * fk], ds[k * dk]);
                    (u[k], flags[k]) = (o.u, o.flags);
                }
            }
        } else {
            let mut cols: [Vec<f64>; 4] = [
                crate::records::filled("measurement", n, 0.0)?,
                crate::records::filled("measurement", n, 0.0)?,
                crate::records::filled("measurement", n, 0.0)?,
                crate::records::filled("measurement", n, 0.0)?,
            ];
            let [cp, ci, cd, cf] = &mut cols;
            for k in 0..n {
                let o = pid.step_dt(rs[k * rk], ys[k], fs[k * fk], ds[k * dk]);
                (u[k], cp[k], ci[k], cd[k], cf[k], flags[k]) = (o.u, o.p, o.i, o.d, o.ff, o.flags);
            }
            for (name, col) in ["p", "i", "d", "ff"].into_iter().zip(cols) {
                out.set_item(name, PyArray1::from_vec(py, col))?;
            }
        }
        out.set_item("u", PyArray1::from_vec(py, u))?;
        out.set_item("flags", PyArray1::from_vec(py, flags))?;
        Ok(out)
    }
}

/// First-order low-pass ``1/(1 + s/(2*pi*cutoff))``, step-invariant discretisation.
///
/// Parameters
/// ----------
/// cutoff : float
///     Corner frequency, Hz (> 0).
/// dt : float
///     Step, s (> 0).
///
/// Notes
/// -----
/// ``y[k] = y[k-1] + a*(x[k] - y[k-1])`` with ``a = 1 - exp(-2*pi*cutoff*dt)``; the first
/// sample initialises the output; non-finite samples hold it.
///
/// Shareable between threads (internal lock); :meth:`checkpoint`/:meth:`restore` and
/// pickling save its state.
#[pyclass(name = "LowPass1", module = "selfsense._core", frozen)]
pub struct PyLowPass1 {
    inner: Shared<LowPass1>,
}

resumable_pymethods! {
    "LowPass1",
    checkpoint: {
        /// Save the filter's state (output, primed flag).
        ///
        /// Returns
        /// -------
        /// bytes
        ///     A versioned, checksummed checkpoint for a ``LowPass1`` with the same ``cutoff``
        ///     and ``dt``.
    },
    restore: {
        /// Resume from a checkpoint (bit-identical continuation).
        ///
        /// Parameters
        /// ----------
        /// state : bytes
        ///     From :meth:`checkpoint` of a ``LowPass1`` with the same ``cutoff`` and ``dt``.
        ///
        /// Raises
        /// ------
        /// StateError (a SelfsenseError and ValueError)
        ///     The checkpoint is refused (the filter is left unchanged).
    },
    delegate: {
        /// Current output (settable: start from a value instead of the first sample).
        #[getter]
        fn value() -> f64;
        #[setter]
        fn set_value(y: f64);
        /// Corner frequency, Hz.
        #[getter]
        fn cutoff() -> f64;
        /// Fixed step, s.
        #[getter]
        fn dt() -> f64;
        /// Forget the state.
        fn reset();
    },
    process: {
        /// Filter a block (float64 array), continuing the state; returns a new array.
    },
    impl PyLowPass1 {
        #[new]
        fn new(cutoff: f64, dt: f64) -> PyResult<Self> {
            Ok(Self {
                inner: Shared::new(LowPass1::new(cutoff, dt).py()?),
            })
        }

        /// One sample; ``dt`` (s) overrides the nominal step.
        #[pyo3(signature = (x, dt=None))]
        fn step(
            &self,
            py: Python<'_>,
            x: &Bound<'_, PyAny>,
            dt: Option<&Bound<'_, PyAny>>,
        ) -> PyResult<f64> {
            let x = float_arg(x, "x")?;
            let dt = step_dt_arg(dt)?;
            let mut f = self.inner.lock(py);
            Ok(match dt {
                Some(dt) => f.step_dt(x, dt),
                None => f.step(x),
            })
        }

        /// Pickle support: the constructor's arguments.
        fn __getnewargs_ex__<'py>(&self, py: Python<'py>) -> NewArgs<'py> {
            let f = *self.inner.lock(py);
            Ok(((f.cutoff(), f.dt()).into_pyobject(py)?, PyDict::new(py)))
        }
    }
}

/// Biquad (RBJ cookbook designs, transposed direct form II).
///
/// Build with :meth:`lowpass`, :meth:`highpass`, :meth:`bandpass`, :meth:`notch` or from
/// normalised coefficients.
///
/// Parameters
/// ----------
/// b : sequence of 3 float
///     Numerator ``(b0, b1, b2)``.
/// a : sequence of 2 float
///     Denominator ``(a1, a2)`` after normalising ``a0 = 1``; the poles must lie inside
///     the unit circle.
///
/// Notes
/// -----
/// Shareable between threads (internal lock); :meth:`checkpoint`/:meth:`restore` and
/// pickling save its state.
#[pyclass(name = "Biquad", module = "selfsense._core", frozen)]
pub struct PyBiquad {
    inner: Shared<Biquad>,
}

resumable_pymethods! {
    "Biquad",
    checkpoint: {
        /// Save the filter's state (its two delay registers).
        ///
        /// Returns
        /// -------
        /// bytes
        ///     A versioned, checksummed checkpoint for a ``Biquad`` with the same coefficients.
    },
    restore: {
        /// Resume from a checkpoint (bit-identical continuation).
        ///
        /// Parameters
        /// ----------
        /// state : bytes
        ///     From :meth:`checkpoint` of a ``Biquad`` with the same coefficients.
        ///
        /// Raises
        /// ------
        /// StateError (a SelfsenseError and ValueError)
        ///     The checkpoint is refused (the filter is left unchanged).
    },
    delegate: {
        /// ``(b, a)``: ``(b0, b1, b2)`` and ``(a1, a2)``.
        #[getter]
        fn coefficients() -> ([f64; 3], [f64; 2]);
        /// One sample.
        fn step(x: f64) -> f64;
        /// Zero the state.
        fn reset();
    },
    process: {
        /// Filter a block (float64 array), continuing the state; returns a new array.
    },
    impl PyBiquad {
        #[new]
        fn new(b: &Bound<'_, PyAny>, a: &Bound<'_, PyAny>) -> PyResult<Self> {
            let b: [f64; 3] = coefficients(b, "b")?;
            let a: [f64; 2] = coefficients(a, "a")?;
            Ok(Self {
                inner: Shared::new(Biquad::from_coefficients(b, a).py()?),
            })
        }

        /// Low-pass at ``f0`` Hz, quality factor ``q`` (0.7071: Butterworth), sample rate ``fs`` Hz.
        #[staticmethod]
        fn lowpass(f0: f64, q: f64, fs: f64) -> PyResult<Self> {
            Ok(Self {
                inner: Shared::new(Biquad::lowpass(f0, q, fs).py()?),
            })
        }

        /// High-pass at ``f0`` Hz, quality factor ``q``, sample rate ``fs`` Hz.
        #[staticmethod]
        fn highpass(f0: f64, q: f64, fs: f64) -> PyResult<Self> {
            Ok(Self {
                inner: Shared::new(Biquad::highpass(f0, q, fs).py()?),
            })
        }

        /// Band-pass (0 dB peak) at ``f0`` Hz, quality factor ``q``, sample rate ``fs`` Hz.
        #[staticmethod]
        fn bandpass(f0: f64, q: f64, fs: f64) -> PyResult<Self> {
            Ok(Self {
                inner: Shared::new(Biquad::bandpass(f0, q, fs).py()?),
            })
        }

        /// Notch at ``f0`` Hz, quality factor ``q``, sample rate ``fs`` Hz.
        #[staticmethod]
        fn notch(f0: f64, q: f64, fs: f64) -> PyResult<Self> {
            Ok(Self {
                inner: Shared::new(Biquad::notch(f0, q, fs).py()?),
            })
        }

        /// Pickle support: the constructor's arguments (the normalised coefficients).
        fn __getnewargs_ex__<'py>(&self, py: Python<'py>) -> NewArgs<'py> {
            let (b, a) = self.inner.lock(py).coefficients();
            Ok(((b, a).into_pyobject(py)?, PyDict::new(py)))
        }
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyPid>()?;
    m.add_class::<PyLowPass1>()?;
    m.add_class::<PyBiquad>()
}
