//! `Simulator`: the time-domain simulator of the self-sensing set-up (conversions only).
use crate::arrays::{contiguous_f64, detached_above, RELEASE_GIL_ABOVE};
use crate::error::IntoPyResult;
use crate::error::{alloc_err, param_err, shape_err, type_err, unknown_name};
use crate::shared::Shared;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use selfsense_core::sim::{
    Amplifier, Dds, Emco, Generator, Input, Inputs, Noise, Record, SimConfig, Simulator, Table,
    Tone, Trek, MAX_TONES,
};

fn check_keys(d: &Bound<'_, PyDict>, what: &str, allowed: &[&str]) -> PyResult<()> {
    for k in d.keys() {
        let k: String = k
            .extract()
            .map_err(|_| type_err(what, format!("{what}: keys must be strings")))?;
        if !allowed.contains(&k.as_str()) {
            return Err(unknown_name(
                what,
                format!("{what}: unknown key {k:?}; allowed: {}", allowed.join(", ")),
            ));
        }
    }
    Ok(())
}

fn get_f(d: &Bound<'_, PyDict>, key: &str, default: f64) -> PyResult<f64> {
    match d.get_item(key)? {
        Some(v) if !v.is_none() => v
            .extract::<f64>()
            .map_err(|_| type_err(key, format!("{key} must be a real number"))),
        _ => Ok(default),
    }
}

fn get_u(d: &Bound<'_, PyDict>, key: &str, default: u64) -> PyResult<u64> {
    match d.get_item(key)? {
        Some(v) if !v.is_none() => v
            .extract::<u64>()
            .map_err(|_| type_err(key, format!("{key} must be a non-negative integer"))),
        _ => Ok(default),
    }
}

fn get_dict<'py>(d: &Bound<'py, PyDict>, key: &str) -> PyResult<Option<Bound<'py, PyDict>>> {
    match d.get_item(key)? {
        Some(v) if !v.is_none() => {
            Ok(Some(v.cast_into::<PyDict>().map_err(|_| {
                type_err(key, format!("{key} must be a dict"))
            })?))
        }
        _ => Ok(None),
    }
}

fn table(obj: Option<Bound<'_, PyAny>>, name: &str) -> PyResult<Table> {
    let mut t = Table::ZERO;
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(t);
    };
    let pts: Vec<(f64, f64)> = obj.extract().map_err(|_| {
        type_err(
            name,
            format!("{name} must be a sequence of (|vhv| in V, rms in V) pairs"),
        )
    })?;
    if pts.len() > t.v.len() {
        return Err(shape_err(
            name,
            format!("{name}: at most {} points, got {}", t.v.len(), pts.len()),
        ));
    }
    for (i, (v, r)) in pts.iter().enumerate() {
        t.v[i] = *v;
        t.rms[i] = *r;
    }
    t.n = pts.len();
    Ok(t)
}

/// Build a core configuration from the dict made by `selfsense.sim.SimulationConfig`.
fn config(d: &Bound<'_, PyDict>) -> PyResult<SimConfig> {
    check_keys(
        d,
        "config",
        &[
            "board",
            "substeps",
            "tones",
            "offset",
            "dds",
            "supply",
            "noise",
            "exact_tones",
        ],
    )?;
    let exact_tones = match d.get_item("exact_tones")? {
        Some(v) if !v.is_none() => v
            .extract::<bool>()
            .map_err(|_| type_err("exact_tones", "exact_tones: expected a bool"))?,
        _ => true,
    };
    let substeps = get_u(d, "substeps", 1)? as usize;
    let board = match d.get_item("board")? {
        Some(b) if !b.is_none() => crate::board::board_arg(&b)?,
        _ => selfsense_core::board::Board::SEED,
    };
    let mut generator = Generator {
        tones: [Tone::default(); MAX_TONES],
        n_tones: 0,
        offset: get_f(d, "offset", 0.0)?,
        dds: None,
    };
    if let Some(t) = d.get_item("tones")?.filter(|t| !t.is_none()) {
        let tones: Vec<(f64, f64, f64)> = t.extract().map_err(|_| {
            type_err(
                "tones",
                "tones must be a sequence of (amplitude V, frequency Hz, phase rad)",
            )
        })?;
        if tones.len() > MAX_TONES {
            return Err(shape_err(
                "tones",
                format!("tones: at most {MAX_TONES} tones, got {}", tones.len()),
            ));
        }
        for (i, (a, f, p)) in tones.iter().enumerate() {
            generator.tones[i] = Tone {
                amplitude: *a,
                frequency: *f,
                phase: *p,
            };
        }
        generator.n_tones = tones.len();
    }
    if let Some(dd) = get_dict(d, "dds")? {
        check_keys(&dd, "dds", &["clock", "acc_bits", "phase_bits", "dac_bits"])?;
        generator.dds = Some(Dds {
            clock: get_f(&dd, "clock", 25e6)?,
            acc_bits: get_u(&dd, "acc_bits", 28)? as u32,
            phase_bits: get_u(&dd, "phase_bits", 12)? as u32,
            dac_bits: get_u(&dd, "dac_bits", 10)? as u32,
        });
    }
    let supply = match get_dict(d, "supply")? {
        None => Amplifier::Ideal { gain: 1.0 },
        Some(s) => {
            let kind: String = s
                .get_item("kind")?
                .map(|k| k.extract())
                .transpose()?
                .unwrap_or_else(|| "ideal".into());
            match kind.as_str() {
                "ideal" => {
                    check_keys(&s, "supply", &["kind", "gain"])?;
                    Amplifier::Ideal {
                        gain: get_f(&s, "gain", 1.0)?,
                    }
                }
                "trek" => {
                    check_keys(
                        &s,
                        "supply",
                        &["kind", "gain", "slew", "bandwidth", "i_limit", "v_max"],
                    )?;
                    let t = Trek::DEFAULT;
                    Amplifier::Trek(Trek {
                        gain: get_f(&s, "gain", t.gain)?,
                        slew: get_f(&s, "slew", t.slew)?,
                        bandwidth: get_f(&s, "bandwidth", t.bandwidth)?,
                        i_limit: get_f(&s, "i_limit", t.i_limit)?,
                        v_max: get_f(&s, "v_max", t.v_max)?,
                    })
                }
                "emco" => {
                    check_keys(
                        &s,
                        "supply",
                        &["kind", "gain", "dead_time", "tau_rise", "tau_fall", "v_max"],
                    )?;
                    let e = Emco::DEFAULT;
                    Amplifier::Emco(Emco {
                        gain: get_f(&s, "gain", e.gain)?,
                        dead_time: get_f(&s, "dead_time", e.dead_time)?,
                        tau_rise: get_f(&s, "tau_rise", e.tau_rise)?,
                        tau_fall: get_f(&s, "tau_fall", e.tau_fall)?,
                        v_max: get_f(&s, "v_max", e.v_max)?,
                    })
                }
                other => {
                    return Err(param_err(
                        "supply",
                        format!("supply kind must be 'ideal', 'trek' or 'emco', got {other:?}"),
                    ))
                }
            }
        }
    };
    let mut noise = Noise::OFF;
    if let Some(n) = get_dict(d, "noise")? {
        check_keys(
            &n,
            "noise",
            &[
                "seed",
                "adc_rms",
                "amp_density",
                "ripple_frequency",
                "ripple",
                "lf",
                "lf_cutoff",
                "supply_scale",
            ],
        )?;
        let adc: (f64, f64) = match n.get_item("adc_rms")? {
            Some(v) if !v.is_none() => {
                if let Ok(x) = v.extract::<f64>() {
                    (x, x)
                } else {
                    v.extract().map_err(|_| {
                        type_err("adc_rms", "adc_rms must be a number or a (vnet, vm) pair")
                    })?
                }
            }
            _ => (0.0, 0.0),
        };
        noise = Noise {
            seed: get_u(&n, "seed", 0)?,
            adc_rms: [adc.0, adc.1],
            amp_density: get_f(&n, "amp_density", 0.0)?,
            ripple_frequency: get_f(&n, "ripple_frequency", 40e3)?,
            ripple: table(n.get_item("ripple")?, "ripple")?,
            lf: table(n.get_item("lf")?, "lf")?,
            lf_cutoff: get_f(&n, "lf_cutoff", 2e3)?,
            supply_scale: get_f(&n, "supply_scale", 1.0)?,
        };
    }
    Ok(SimConfig {
        board,
        substeps,
        generator,
        amplifier: supply,
        noise,
        exact_tones,
    })
}

enum Arg<'py> {
    Const(f64),
    Arr(PyReadonlyArray1<'py, f64>),
}

fn arg<'py>(name: &str, obj: &Bound<'py, PyAny>) -> PyResult<Arg<'py>> {
    if let Ok(v) = obj.extract::<f64>() {
        return Ok(Arg::Const(v));
    }
    let a = contiguous_f64(
        name,
        obj,
        "expected a number or a 1-D float array",
        type_err,
    )?;
    let a = a
        .cast_into::<PyArray1<f64>>()
        .map_err(|_| shape_err(name, format!("{name} must be a number or 1-D")))?;
    Ok(Arg::Arr(a.readonly()))
}

/// Time-domain simulator of the self-sensing set-up (seed Fig. 1d / S1): what the board's
/// two ADC channels record. Built from ``selfsense.sim.SimulationConfig(...).to_dict()``;
/// most users call :func:`selfsense.sim.simulate` or :func:`selfsense.sim.stream` instead.
///
/// Parameters
/// ----------
/// config : dict
///     Configuration dict (board, substeps, tones, offset, dds, supply, noise) as
///     ``selfsense.sim.SimulationConfig.to_dict()`` makes it; unknown keys raise
///     ``UnknownNameError`` (a ``KeyError``).
///
/// Notes
/// -----
/// Shareable between threads: an internal lock serialises the calls (each runs whole).
#[pyclass(name = "Simulator", module = "selfsense._core", frozen)]
pub struct PySimulator {
    inner: Shared<Simulator>,
}

#[pymethods]
impl PySimulator {
    #[new]
    fn new(config: &Bound<'_, PyDict>) -> PyResult<Self> {
        let cfg = self::config(config)?;
        Ok(Self {
            inner: Shared::new(Simulator::new(cfg).py()?),
        })
    }

    /// Put the network, chains and supply in the periodic steady state for a constant
    /// supply ``command``, capacitance ``ca`` (F) and parallel resistance ``rp`` (Ω).
    #[pyo3(signature = (command, ca, rp=f64::INFINITY))]
    fn settle(&self, py: Python<'_>, command: f64, ca: f64, rp: f64) -> PyResult<()> {
        self.inner.lock(py).settle(command, ca, rp).py()
    }

    /// Multiplier of the supply noise from the next sample on (load dependence).
    fn set_supply_scale(&self, py: Python<'_>, scale: f64) -> PyResult<()> {
        self.inner.lock(py).set_supply_scale(scale).py()
    }

    /// Index of the next sample.
    #[getter]
    fn sample_index(&self, py: Python<'_>) -> u64 {
        self.inner.lock(py).sample_index()
    }

    /// Network state ``(vj V, q C, vcf V)`` at the last emitted sample.
    #[getter]
    fn state(&self, py: Python<'_>) -> (f64, f64, f64) {
        let s = self.inner.lock(py).state();
        (s[0], s[1], s[2])
    }

    /// Simulate ``n`` samples.
    ///
    /// Parameters
    /// ----------
    /// n : int
    ///     Number of samples.
    /// command : float or ndarray of float64, shape (n,) or (n * substeps,)
    ///     Amplifier command (V at the amplifier input; volts at the output for the ideal
    ///     supply with gain 1): at each sample instant (linear in between), or, with
    ///     ``n * substeps`` values, at the end of every integration substep (value
    ///     ``k * substeps + j`` at ``(s_k - 1 + (j + 1) / substeps) / fs`` for the
    ///     stream's sample ``s_k``; linear inside a substep): a drive with content above
    ///     the sample rate then reaches the network as it is instead of sampled at the
    ///     ADC instants (:func:`selfsense.sim.stream` does this for callables).
    /// ca, rp : float or ndarray of float64, shape (n,)
    ///     Transducer capacitance (F) and parallel resistance (Ω, may be ``inf``) at each
    ///     sample instant; linear in between.
    /// record : bool
    ///     Also return the internals (vj, vo, ia, vhv, vm, vg, q).
    ///
    /// Returns
    /// -------
    /// codes : ndarray of uint32, shape (n, 2)
    ///     ADC codes: column 0 the Vnet reference channel, column 1 the Vm channel (the
    ///     pipeline's (Vnet, Vm) order).
    /// internals : dict of ndarray or None
    ///
    /// Raises
    /// ------
    /// AllocationError
    ///     When the output of ``n`` samples cannot be allocated (the message names the
    ///     bytes): simulate in blocks instead (successive calls carry the state).
    /// KeyboardInterrupt
    ///     On Ctrl-C (signals are checked between blocks of 2**20 samples); the
    ///     simulator is then left as it was before the call, as after any error.
    #[pyo3(signature = (n, command, ca, rp=None, record=false))]
    #[allow(clippy::type_complexity)] // (codes, internals): the Python-visible pair
    fn process<'py>(
        &self,
        py: Python<'py>,
        n: usize,
        command: &Bound<'py, PyAny>,
        ca: &Bound<'py, PyAny>,
        rp: Option<&Bound<'py, PyAny>>,
        record: bool,
    ) -> PyResult<(Bound<'py, PyArray2<u32>>, Option<Bound<'py, PyDict>>)> {
        let cmd = arg("command", command)?;
        let ca = arg("ca", ca)?;
        let rp = match rp {
            Some(r) if !r.is_none() => arg("rp", r)?,
            _ => Arg::Const(f64::INFINITY),
        };
        let m = self.inner.lock(py).config().substeps;
        let inputs = Inputs {
            command: command_input(&cmd, n, m)?,
            ca: as_input("ca", &ca)?,
            rp: as_input("rp", &rp)?,
        };
        let names = ["vj", "vo", "ia", "vhv", "vm", "vg", "q"];
        let mut codes = buffer::<u32>(n, 2, record)?;
        let mut recs: Vec<Vec<f64>> = Vec::new();
        if record {
            for _ in names {
                recs.push(buffer::<f64>(n, 1, record)?);
            }
        }
        let mut guard = self.inner.lock(py);
        let inner = &mut *guard;
        {
            let rec = record_of(&mut recs, 0, n);
            inner.check_call(n, &inputs, &codes, &rec).py()?;
        }
        // a long call runs in blocks with the signals checked in between; an error or an
        // interrupt puts the simulator back where the call found it
        let snapshot = (n > BLOCK).then(|| inner.clone());
        let mut k = 0;
        while k < n {
            let len = BLOCK.min(n - k);
            let part = Inputs {
                command: slice_input(&inputs.command, k, len, m),
                ca: slice_input(&inputs.ca, k, len, 1),
                rp: slice_input(&inputs.rp, k, len, 1),
            };
            let out = &mut codes[2 * k..2 * (k + len)];
            let mut rec = record_of(&mut recs, k, len);
            let result = detached_above(py, len, RELEASE_GIL_ABOVE / 8, || {
                inner.process(len, &part, out, &mut rec)
            });
            k += len;
            let result = result
                .py()
                .and_then(|()| if k < n { py.check_signals() } else { Ok(()) });
            if let Err(e) = result {
                if let Some(s) = snapshot {
                    *inner = s;
                }
                return Err(e);
            }
        }
        drop(guard);
        let arr = PyArray1::from_vec(py, codes).reshape([n, 2])?;
        let out = if record {
            let d = PyDict::new(py);
            for (name, v) in names.iter().zip(recs) {
                d.set_item(*name, PyArray1::from_vec(py, v))?;
            }
            Some(d)
        } else {
            None
        };
        Ok((arr, out))
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let sim = self.inner.lock(py);
        let c = sim.config();
        format!(
            "Simulator(fs={}, substeps={}, tones={}, sample_index={})",
            c.board.fs,
            c.substeps,
            c.generator.n_tones,
            sim.sample_index()
        )
    }
}

/// Samples per block of a long `process` call (signals are checked between blocks).
const BLOCK: usize = 1 << 20;

/// A zeroed buffer of `per` values per sample for `n` samples; an `AllocationError` naming
/// `n` and the bytes of the whole call's output when it cannot be allocated.
fn buffer<T: Clone + Default>(n: usize, per: usize, record: bool) -> PyResult<Vec<T>> {
    let refuse = || {
        // codes (2 × u32) and, when recording, 7 internals (f64) per sample
        let bytes = n as u128 * (8 + if record { 56 } else { 0 });
        alloc_err(
            "n",
            format!(
                "n: the output of {n} samples needs {bytes} bytes, which cannot be allocated; \
                 simulate in blocks instead (successive Simulator.process calls carry the \
                 state across blocks; selfsense.sim.stream yields them)"
            ),
        )
    };
    let len = n.checked_mul(per).ok_or_else(refuse)?;
    let mut v = Vec::new();
    v.try_reserve_exact(len).map_err(|_| refuse())?;
    v.resize(len, T::default());
    Ok(v)
}

/// The recordings of samples `k .. k + len` of the call (none when `recs` is empty).
fn record_of(recs: &mut [Vec<f64>], k: usize, len: usize) -> Record<'_> {
    let mut it = recs.iter_mut().map(|v| &mut v[k..k + len]);
    Record {
        vj: it.next(),
        vo: it.next(),
        ia: it.next(),
        vhv: it.next(),
        vm: it.next(),
        vg: it.next(),
        q: it.next(),
    }
}

/// Samples `k .. k + len` of an input (`m` values per sample for per-substep values).
fn slice_input<'a>(a: &Input<'a>, k: usize, len: usize, m: usize) -> Input<'a> {
    match *a {
        Input::Const(v) => Input::Const(v),
        Input::Samples(s) => Input::Samples(&s[k..k + len]),
        Input::Substeps(s) => Input::Substeps(&s[k * m..(k + len) * m]),
    }
}

fn as_input<'a>(name: &str, a: &'a Arg<'_>) -> PyResult<Input<'a>> {
    Ok(match a {
        Arg::Const(v) => Input::Const(*v),
        Arg::Arr(r) => Input::Samples(r.as_slice().map_err(|e| shape_err(name, e.to_string()))?),
    })
}

/// The command: a constant, one value per sample, or (`m > 1`) one per substep.
fn command_input<'a>(a: &'a Arg<'_>, n: usize, m: usize) -> PyResult<Input<'a>> {
    let input = as_input("command", a)?;
    Ok(match input {
        Input::Samples(s) if s.len() != n => {
            if m > 1 && Some(s.len()) == n.checked_mul(m) {
                Input::Substeps(s)
            } else {
                return Err(shape_err(
                    "command",
                    format!(
                        "command: expected a number, {n} values (one per sample) or {} (one \
                         per substep, {m} substeps), got {}",
                        n as u128 * m as u128,
                        s.len()
                    ),
                ));
            }
        }
        other => other,
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySimulator>()
}
