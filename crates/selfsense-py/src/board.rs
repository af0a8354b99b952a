//! The set-up types of the core ([`Board`] and its parts) as Python classes: the Python
//! types are the core's types, validated by the core, with getters only (frozen: change a
//! field with `replace`). Array methods convert numpy input and call the core.
use crate::demod::typed_arg;
use crate::error::{self, IntoPyResult};
use numpy::{Complex64, PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyComplex, PyDict, PyTuple};
use selfsense_core::board::{Board, ChannelOrder, Clamp};
use selfsense_core::chain::{Adc, Chain};
use selfsense_core::circuit::{Circuit, Supply};
use selfsense_core::CoreError;

// ------------------------------------------------------------------ dict conversion

/// A float field of a saved set-up: a real number (not a bool), or the strings "inf",
/// "-inf" (JSON has no infinity).
fn float_of(path: &str, v: &Bound<'_, PyAny>) -> PyResult<f64> {
    if v.is_instance_of::<pyo3::types::PyBool>() {
        return Err(error::type_err(
            path,
            format!("{path}: expected a number, got a bool"),
        ));
    }
    if let Ok(s) = v.extract::<String>() {
        return match s.trim().to_ascii_lowercase().as_str() {
            "inf" | "+inf" | "infinity" => Ok(f64::INFINITY),
            "-inf" | "-infinity" => Ok(f64::NEG_INFINITY),
            _ => Err(error::type_err(
                path,
                format!("{path}: expected a number, got the string {s:?}"),
            )),
        };
    }
    v.extract::<f64>().map_err(|_| {
        let t = v
            .get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_default();
        error::type_err(path, format!("{path}: expected a number, got {t}"))
    })
}

/// Walks a dict's keys, refusing any key not in `allowed` (naming the key and the table).
struct Table<'a, 'py> {
    d: &'a Bound<'py, PyDict>,
    path: &'a str,
}

impl<'a, 'py> Table<'a, 'py> {
    fn new(d: &'a Bound<'py, PyAny>, path: &'a str, allowed: &[&str]) -> PyResult<Self> {
        let d = d.cast::<PyDict>().map_err(|_| {
            error::type_err(path, format!("{path}: expected a table (dict) of fields"))
        })?;
        for k in d.keys() {
            let k: String = k
                .extract()
                .map_err(|_| error::type_err(path, format!("{path}: keys must be strings")))?;
            if !allowed.contains(&k.as_str()) {
                return Err(error::unknown_name(
                    &format!("{path}.{k}"),
                    format!("{path}.{k}: unknown key (known: {})", allowed.join(", ")),
                ));
            }
        }
        Ok(Table { d, path })
    }

    fn f(&self, key: &str, default: f64) -> PyResult<f64> {
        match self.d.get_item(key)? {
            Some(v) => float_of(&format!("{}.{key}", self.path), &v),
            None => Ok(default),
        }
    }

    fn sub(&self, key: &str) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.d.get_item(key)
    }
}

fn adc_from(v: &Bound<'_, PyAny>, path: &str, base: Adc) -> PyResult<Adc> {
    let t = Table::new(v, path, &["bits", "v_min", "v_max", "offset_code"])?;
    let bits = match t.sub("bits")? {
        Some(b) => bits_of(&format!("{path}.bits"), &b)?,
        None => base.bits,
    };
    let offset_code = match t.sub("offset_code")? {
        Some(o) => int_of(&format!("{path}.offset_code"), &o)?,
        None => base.offset_code,
    };
    let a = Adc {
        bits,
        v_min: t.f("v_min", base.v_min)?,
        v_max: t.f("v_max", base.v_max)?,
        offset_code,
    };
    a.validate().py()?;
    Ok(a)
}

fn bits_of(path: &str, b: &Bound<'_, PyAny>) -> PyResult<u32> {
    if b.is_instance_of::<pyo3::types::PyBool>() || b.is_instance_of::<pyo3::types::PyFloat>() {
        return Err(error::type_err(
            path,
            format!("{path}: expected an integer"),
        ));
    }
    let n: i64 = b
        .extract()
        .map_err(|_| error::type_err(path, format!("{path}: expected an integer")))?;
    u32::try_from(n).map_err(|_| {
        error::to_py(CoreError::OutOfRange {
            name: "bits",
            value: n as f64,
            rule: "1 <= bits <= 32",
            lo: 1.0,
            hi: 32.0,
        })
    })
}

fn int_of(path: &str, b: &Bound<'_, PyAny>) -> PyResult<i64> {
    if b.is_instance_of::<pyo3::types::PyBool>() || b.is_instance_of::<pyo3::types::PyFloat>() {
        return Err(error::type_err(
            path,
            format!("{path}: expected an integer"),
        ));
    }
    b.extract()
        .map_err(|_| error::type_err(path, format!("{path}: expected an integer")))
}

fn chain_from(v: &Bound<'_, PyAny>, path: &str, base: Chain) -> PyResult<Chain> {
    let t = Table::new(
        v,
        path,
        &["gain", "attenuation", "cutoff", "q", "offset", "adc"],
    )?;
    let adc = match t.sub("adc")? {
        Some(a) => adc_from(&a, &format!("{path}.adc"), base.adc)?,
        None => base.adc,
    };
    let c = Chain {
        gain: t.f("gain", base.gain)?,
        attenuation: t.f("attenuation", base.attenuation)?,
        cutoff: t.f("cutoff", base.cutoff)?,
        q: t.f("q", base.q)?,
        offset: t.f("offset", base.offset)?,
        adc,
    };
    c.validate().py()?;
    Ok(c)
}

fn circuit_from(v: &Bound<'_, PyAny>, path: &str, base: Circuit) -> PyResult<Circuit> {
    let t = Table::new(v, path, &["rm", "ct", "rs", "rp"])?;
    let rp = match t.sub("rp")? {
        Some(r) if r.is_none() => f64::INFINITY,
        Some(r) => float_of(&format!("{path}.rp"), &r)?,
        None => base.rp,
    };
    Circuit::new(
        t.f("rm", base.rm)?,
        t.f("ct", base.ct)?,
        t.f("rs", base.rs)?,
        rp,
    )
    .py()
}

fn supply_from(v: &Bound<'_, PyAny>, path: &str, base: Supply) -> PyResult<Supply> {
    let t = Table::new(v, path, &["rps", "rpp", "cf", "r_source"])?;
    Supply::with_source(
        t.f("rps", base.rps)?,
        t.f("rpp", base.rpp)?,
        t.f("cf", base.cf)?,
        t.f("r_source", base.r_source)?,
    )
    .py()
}

fn clamp_from(v: &Bound<'_, PyAny>, path: &str, base: Clamp) -> PyResult<Clamp> {
    let t = Table::new(v, path, &["v", "r"])?;
    let c = Clamp {
        v: t.f("v", base.v)?,
        r: t.f("r", base.r)?,
    };
    c.validate().py()?;
    Ok(c)
}

fn order_of(path: &str, v: &Bound<'_, PyAny>) -> PyResult<ChannelOrder> {
    let s: String = v.extract().map_err(|_| {
        error::type_err(path, format!("{path}: expected \"vnet,vm\" or \"vm,vnet\""))
    })?;
    s.parse().map_err(|_| {
        error::param_err(
            path,
            format!("{path} = {s:?} is not a channel order: expected \"vnet,vm\" or \"vm,vnet\""),
        )
    })
}

fn adc_dict<'py>(py: Python<'py>, a: &Adc) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("bits", a.bits)?;
    d.set_item("v_min", a.v_min)?;
    d.set_item("v_max", a.v_max)?;
    d.set_item("offset_code", a.offset_code)?;
    Ok(d)
}

fn chain_dict<'py>(py: Python<'py>, c: &Chain) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("gain", c.gain)?;
    d.set_item("attenuation", c.attenuation)?;
    d.set_item("cutoff", c.cutoff)?;
    d.set_item("q", c.q)?;
    d.set_item("offset", c.offset)?;
    d.set_item("adc", adc_dict(py, &c.adc)?)?;
    Ok(d)
}

fn circuit_dict<'py>(py: Python<'py>, c: &Circuit) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("rm", c.rm)?;
    d.set_item("ct", c.ct)?;
    d.set_item("rs", c.rs)?;
    d.set_item("rp", c.rp)?;
    Ok(d)
}

fn supply_dict<'py>(py: Python<'py>, s: &Supply) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("rps", s.rps)?;
    d.set_item("rpp", s.rpp)?;
    d.set_item("cf", s.cf)?;
    d.set_item("r_source", s.r_source)?;
    Ok(d)
}

fn clamp_dict<'py>(py: Python<'py>, c: &Clamp) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("v", c.v)?;
    d.set_item("r", c.r)?;
    Ok(d)
}

/// Keyword arguments as a dict (empty when none were given).
fn kwargs<'py>(py: Python<'py>, kw: Option<&Bound<'py, PyDict>>) -> Bound<'py, PyDict> {
    kw.cloned().unwrap_or_else(|| PyDict::new(py))
}

// ------------------------------------------------------------------ arrays

/// Apply `f` to every element of `x` (any shape, or a scalar) as float64 or complex128,
/// returning the same shape (a Python scalar for a scalar).
fn map_array<'py, T, U>(
    py: Python<'py>,
    name: &str,
    x: &Bound<'py, PyAny>,
    dtype: &str,
    mut f: impl FnMut(usize, T) -> PyResult<U>,
) -> PyResult<Bound<'py, PyAny>>
where
    T: numpy::Element + Copy,
    U: numpy::Element,
{
    let np = py.import("numpy")?;
    let a = np
        .call_method1("asarray", (x, dtype))
        .map_err(|e| error::type_err(name, format!("{name}: cannot be read as {dtype}: {e}")))?;
    let shape = a.getattr("shape")?;
    let ndim: usize = a.getattr("ndim")?.extract()?;
    let size: usize = a.getattr("size")?.extract()?;
    let bytes = size.saturating_mul(core::mem::size_of::<U>());
    let too_big = || {
        error::alloc_err(
            name,
            format!("{name}: {size} elements: the result ({bytes} bytes) cannot be stored"),
        )
    };
    let memory = |e: PyErr| {
        if e.is_instance_of::<pyo3::exceptions::PyMemoryError>(py) {
            too_big()
        } else {
            e
        }
    };
    let flat = a.call_method1("reshape", (-1,)).map_err(memory)?;
    let flat = np
        .call_method1("ascontiguousarray", (flat,))
        .map_err(memory)?;
    let flat: PyReadonlyArray1<'py, T> = flat.extract()?;
    let src = flat
        .as_slice()
        .map_err(|e| error::param_err(name, format!("{name}: {e}")))?;
    let mut out = Vec::new();
    out.try_reserve_exact(src.len()).map_err(|_| too_big())?;
    for (i, &v) in src.iter().enumerate() {
        out.push(f(i, v)?);
    }
    let arr = PyArray1::from_vec(py, out);
    if ndim == 0 {
        arr.call_method1("__getitem__", (0,))?.call_method0("item")
    } else {
        Ok(arr.reshape(shape.extract::<Vec<usize>>()?)?.into_any())
    }
}

fn check_f(name: &'static str, f: f64) -> PyResult<()> {
    if f > 0.0 && f.is_finite() {
        Ok(())
    } else {
        Err(error::to_py(CoreError::OutOfRange {
            name,
            value: f,
            rule: "0 < f < inf",
            lo: 0.0,
            hi: f64::INFINITY,
        }))
    }
}

// ------------------------------------------------------------------ Adc

/// An ideal ADC: ``bits`` of resolution over ``[v_min, v_max]`` volts.
///
/// Parameters
/// ----------
/// bits : int
///     Resolution, bits (1-32).
/// v_min : float
///     Voltage of code 0, V.
/// v_max : float
///     Full-scale voltage (``2**bits`` codes above ``v_min``), V (``> v_min``).
/// offset_code : int, default 0
///     The code the ADC reports for ``v_min``: 0 for straight binary, ``-2**(bits-1)`` for
///     two's complement output (``|offset_code| <= 2**52``); the simulator writes unsigned
///     codes and needs ``offset_code >= 0``.
///
/// Raises
/// ------
/// ParameterError
///     Naming the first bad field.
///
/// Examples
/// --------
/// >>> from selfsense import Adc
/// >>> Adc(12, 0.0, 2.5).lsb
/// 0.0006103515625
#[pyclass(name = "Adc", module = "selfsense._core", frozen, eq, from_py_object)]
#[derive(Clone, PartialEq)]
pub struct PyAdc(pub Adc);

#[pymethods]
impl PyAdc {
    #[new]
    #[pyo3(signature = (bits, v_min, v_max, offset_code = None))]
    fn new(
        bits: &Bound<'_, PyAny>,
        v_min: &Bound<'_, PyAny>,
        v_max: &Bound<'_, PyAny>,
        offset_code: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let a = Adc {
            bits: bits_of("bits", bits)?,
            v_min: float_of("v_min", v_min)?,
            v_max: float_of("v_max", v_max)?,
            offset_code: offset_code
                .map(|o| int_of("offset_code", o))
                .transpose()?
                .unwrap_or(0),
        };
        a.validate().py()?;
        Ok(PyAdc(a))
    }
    /// Resolution, bits.
    #[getter]
    fn bits(&self) -> u32 {
        self.0.bits
    }
    /// Voltage of the lowest code (``offset_code``), V.
    #[getter]
    fn v_min(&self) -> f64 {
        self.0.v_min
    }
    /// The code the ADC reports for ``v_min`` (0 for straight binary, ``-2**(bits-1)`` for
    /// two's complement).
    #[getter]
    fn offset_code(&self) -> i64 {
        self.0.offset_code
    }
    /// The lowest and highest codes (the rails).
    #[getter]
    fn code_range(&self) -> (f64, f64) {
        self.0.code_range()
    }
    /// Full-scale voltage, V.
    #[getter]
    fn v_max(&self) -> f64 {
        self.0.v_max
    }
    /// Volts per code (one LSB), V.
    #[getter]
    fn lsb(&self) -> f64 {
        self.0.lsb()
    }
    /// Largest code, ``2**bits - 1``.
    #[getter]
    fn max_code(&self) -> u64 {
        self.0.max_code() as u64
    }
    /// Standard deviation of the quantisation error, ``lsb / sqrt(12)``, V.
    #[getter]
    fn quantization_sigma(&self) -> f64 {
        self.0.lsb() / 12f64.sqrt()
    }
    /// A copy with the given fields changed (``bits``, ``v_min``, ``v_max``).
    #[pyo3(signature = (**changes))]
    fn replace(&self, py: Python<'_>, changes: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Ok(PyAdc(adc_from(
            kwargs(py, changes).as_any(),
            "adc",
            self.0,
        )?))
    }
    /// The fields as a dict (``bits``, ``v_min``, ``v_max``).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        adc_dict(py, &self.0)
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let a = slf.get().0;
        (slf.get_type(), (a.bits, a.v_min, a.v_max, a.offset_code)).into_pyobject(slf.py())
    }
    fn __repr__(&self) -> String {
        let a = &self.0;
        if a.offset_code == 0 {
            format!(
                "Adc(bits={}, v_min={:?}, v_max={:?})",
                a.bits, a.v_min, a.v_max
            )
        } else {
            format!(
                "Adc(bits={}, v_min={:?}, v_max={:?}, offset_code={})",
                a.bits, a.v_min, a.v_max, a.offset_code
            )
        }
    }
}

// ------------------------------------------------------------------ Chain

/// Analogue signal conditioning in front of one ADC channel: an amplifier (``gain``), an
/// attenuator (``attenuation``), a 2nd-order low-pass (``cutoff``, ``q``), a level shift
/// (``offset``) and the ADC.
///
/// At the sensing frequency the chain multiplies the phasor by :meth:`response`; a
/// 2nd-order 10 kHz Butterworth shifts a 1 kHz tone by about 8.1 degrees and a 10 kHz tone
/// by 90, so the chain is removed (:meth:`deembed`) before any solve. A board's two chains
/// are :attr:`Board.vnet` and :attr:`Board.vm`.
///
/// Parameters
/// ----------
/// gain : float
///     Amplifier gain, V/V (``> 0``).
/// attenuation : float
///     Attenuator ratio, V/V (``> 0``; 0.1 for 10:1).
/// cutoff : float
///     Low-pass corner frequency, Hz (``> 0``; ``inf`` for no filter).
/// q : float
///     Low-pass quality factor (``> 0``; Butterworth ``1/sqrt(2)``).
/// offset : float
///     Level shift added before the ADC, V.
/// adc : Adc, optional
///     The converter (default: 12-bit, 0-2.5 V).
///
/// Raises
/// ------
/// ParameterError
///     Naming the first bad field.
///
/// Examples
/// --------
/// >>> import numpy as np
/// >>> from selfsense import Board
/// >>> round(-float(np.angle(Board.seed().vm.response(1e3), deg=True)), 2)
/// 8.1
#[pyclass(name = "Chain", module = "selfsense._core", frozen, eq, from_py_object)]
#[derive(Clone, PartialEq)]
pub struct PyChain(pub Chain);

#[pymethods]
impl PyChain {
    #[new]
    #[pyo3(signature = (gain, attenuation, cutoff, q, offset, adc = None))]
    fn new(
        gain: &Bound<'_, PyAny>,
        attenuation: &Bound<'_, PyAny>,
        cutoff: &Bound<'_, PyAny>,
        q: &Bound<'_, PyAny>,
        offset: &Bound<'_, PyAny>,
        adc: Option<PyAdc>,
    ) -> PyResult<Self> {
        let c = Chain {
            gain: float_of("gain", gain)?,
            attenuation: float_of("attenuation", attenuation)?,
            cutoff: float_of("cutoff", cutoff)?,
            q: float_of("q", q)?,
            offset: float_of("offset", offset)?,
            adc: adc.map(|a| a.0).unwrap_or(Chain::seed_board().adc),
        };
        c.validate().py()?;
        Ok(PyChain(c))
    }
    /// The seed board's Vm chain (:attr:`Board.vm` of :meth:`Board.seed`): INA129 (gain 1,
    /// an estimate), 10:1, 2nd-order Butterworth at 10 kHz, +1.25 V, 12-bit 0-2.5 V ADC.
    /// The Vnet channel's chain differs (:attr:`Board.vnet`).
    #[staticmethod]
    fn seed_board() -> Self {
        PyChain(Board::SEED.vm)
    }
    /// The upgrade's Vm chain (:attr:`Board.vm` of :meth:`Board.upgrade`): the low-pass at
    /// 100 kHz and a 16-bit ADC.
    #[staticmethod]
    fn upgrade_1mhz() -> Self {
        PyChain(Board::UPGRADE.vm)
    }
    /// Amplifier gain, V/V.
    #[getter]
    fn gain(&self) -> f64 {
        self.0.gain
    }
    /// Attenuator ratio, V/V.
    #[getter]
    fn attenuation(&self) -> f64 {
        self.0.attenuation
    }
    /// Low-pass corner, Hz.
    #[getter]
    fn cutoff(&self) -> f64 {
        self.0.cutoff
    }
    /// Low-pass quality factor.
    #[getter]
    fn q(&self) -> f64 {
        self.0.q
    }
    /// Level shift, V.
    #[getter]
    fn offset(&self) -> f64 {
        self.0.offset
    }
    /// The ADC.
    #[getter]
    fn adc(&self) -> PyAdc {
        PyAdc(self.0.adc)
    }
    /// A copy with another amplifier gain, V/V.
    fn with_gain(&self, gain: &Bound<'_, PyAny>) -> PyResult<Self> {
        let c = Chain {
            gain: float_of("gain", gain)?,
            ..self.0
        };
        c.validate().py()?;
        Ok(PyChain(c))
    }
    /// A copy with the given fields changed (``gain``, ``attenuation``, ``cutoff``, ``q``,
    /// ``offset``, ``adc``: an :class:`Adc` or a dict of its fields).
    #[pyo3(signature = (**changes))]
    fn replace(&self, py: Python<'_>, changes: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let d = kwargs(py, changes).copy()?;
        if let Some(a) = d.get_item("adc")? {
            if let Ok(a) = a.extract::<PyAdc>() {
                d.set_item("adc", adc_dict(py, &a.0)?)?;
            }
        }
        Ok(PyChain(chain_from(d.as_any(), "chain", self.0)?))
    }
    /// The fields as a dict (the ADC as a nested dict).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        chain_dict(py, &self.0)
    }
    /// Small-signal response from chain input to ADC pin at ``f`` (Hz), complex V/V:
    /// ``gain * attenuation / (1 - (f/fc)**2 + j (f/fc)/q)``; a float ``f`` gives a complex,
    /// an array an array of its shape.
    fn response<'py>(&self, py: Python<'py>, f: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let c = self.0;
        map_array(py, "f", f, "float64", |_, x: f64| {
            check_f("f", x)?;
            Ok(c.response(x))
        })
    }
    /// Chain-input phasors (V) behind phasors measured in ADC codes at ``f`` (Hz):
    /// ``phasor_codes * lsb / response(f)`` (the level shift has no phasor at ``f > 0``).
    ///
    /// Parameters
    /// ----------
    /// phasor_codes : complex or array_like of complex
    ///     Detector output in ADC codes.
    /// f : float
    ///     Tone frequency, Hz.
    ///
    /// Returns
    /// -------
    /// complex or ndarray of complex128
    ///     Phasors at the chain input, V, shaped like ``phasor_codes``.
    ///
    /// Raises
    /// ------
    /// OverflowRangeError
    ///     Naming ``phasor_codes`` and the element when a finite phasor's chain input is
    ///     beyond the float64 range. Where the response itself under- or overflows the
    ///     inverse response is applied in extended range.
    fn deembed<'py>(
        &self,
        py: Python<'py>,
        phasor_codes: &Bound<'py, PyAny>,
        f: f64,
    ) -> PyResult<Bound<'py, PyAny>> {
        check_f("f", f)?;
        let c = self.0;
        let finite = |z: Complex64| z.re.is_finite() && z.im.is_finite();
        map_array(
            py,
            "phasor_codes",
            phasor_codes,
            "complex128",
            |i, z: Complex64| {
                let v = c.input_phasor(z, f);
                if finite(z) && !finite(v) {
                    return Err(error::to_py(CoreError::Overflow {
                        name: "phasor_codes",
                        index: i,
                    }));
                }
                Ok(v)
            },
        )
    }
    /// ADC-pin volts of ADC codes: ``v_min + code * lsb``.
    fn volts<'py>(
        &self,
        py: Python<'py>,
        codes: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let a = self.0.adc;
        map_array(py, "codes", codes, "float64", |_, x: f64| Ok(a.volts(x)))
    }
    /// Ideal ADC codes (rounded to nearest, clipped to ``[0, max_code]``) of ADC-pin volts.
    fn quantize<'py>(&self, py: Python<'py>, v: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let a = self.0.adc;
        map_array(py, "v", v, "float64", |_, x: f64| Ok(a.quantize(x)))
    }
    /// The phasor in ADC codes that a chain-input phasor ``v_in`` (V) produces at ``f``
    /// (Hz): the inverse of :meth:`deembed`.
    fn codes_phasor<'py>(
        &self,
        py: Python<'py>,
        v_in: &Bound<'py, PyAny>,
        f: f64,
    ) -> PyResult<Bound<'py, PyAny>> {
        check_f("f", f)?;
        let k = self.0.response(f) * self.0.adc.codes_per_volt();
        map_array(py, "v_in", v_in, "complex128", |_, z: Complex64| Ok(z * k))
    }
    /// Lowest and highest ADC-pin voltage of a tone of ``amplitude_in`` (V, chain input) at
    /// ``f`` (Hz) around the level shift: ``offset -/+ |response(f)| * amplitude_in``.
    fn pin_range(&self, amplitude_in: f64, f: f64) -> PyResult<(f64, f64)> {
        check_f("f", f)?;
        let a = self.0.response(f).norm() * amplitude_in;
        Ok((self.0.offset - a, self.0.offset + a))
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let c = slf.get().0;
        (
            slf.get_type(),
            (c.gain, c.attenuation, c.cutoff, c.q, c.offset, PyAdc(c.adc)),
        )
            .into_pyobject(slf.py())
    }
    fn __repr__(&self) -> String {
        let c = &self.0;
        format!(
            "Chain(gain={:?}, attenuation={:?}, cutoff={:?}, q={:?}, offset={:?}, adc={})",
            c.gain,
            c.attenuation,
            c.cutoff,
            c.q,
            c.offset,
            PyAdc(c.adc).__repr__()
        )
    }
}

// ------------------------------------------------------------------ Circuit

/// The measuring network and the transducer's electrical model.
///
/// ::
///
///      sine gen --Rm--+(j)---- transducer: Rs -- (Ca || Rp) ----+(o)-- HV supply output
///        Vnet     Vm  |
///                     Ct (to ground)
///
/// Parameters
/// ----------
/// rm : float
///     Measuring resistor Rm, ohm (``0 < rm < inf``).
/// ct : float
///     Transient-suppression capacitor Ct from the junction to ground, F (``0 < ct < inf``;
///     the authors' firmware calls it ``Cf``).
/// rs : float, default 0.0
///     Transducer electrode (series) resistance Rs, ohm (``0 <= rs < inf``).
/// rp : float or None, default None
///     Dielectric parallel resistance Rp, ohm (``0 < rp <= inf``); ``None`` or ``inf`` is a
///     lossless dielectric.
///
/// Raises
/// ------
/// ParameterError
///     Naming the first field that is NaN, infinite where it must be finite, or out of its
///     range.
///
/// Examples
/// --------
/// >>> from selfsense import Circuit
/// >>> Circuit.authors_board().rm
/// 31100.0
#[pyclass(
    name = "Circuit",
    module = "selfsense._core",
    frozen,
    eq,
    from_py_object
)]
#[derive(Clone, PartialEq)]
pub struct PyCircuit(pub Circuit);

#[pymethods]
impl PyCircuit {
    #[new]
    #[pyo3(signature = (rm, ct, rs = None, rp = None))]
    fn new(
        rm: &Bound<'_, PyAny>,
        ct: &Bound<'_, PyAny>,
        rs: Option<&Bound<'_, PyAny>>,
        rp: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let rs = match rs {
            Some(v) => float_of("rs", v)?,
            None => 0.0,
        };
        let rp = match rp {
            Some(v) if !v.is_none() => float_of("rp", v)?,
            _ => f64::INFINITY,
        };
        Ok(PyCircuit(
            Circuit::new(float_of("rm", rm)?, float_of("ct", ct)?, rs, rp).py()?,
        ))
    }
    /// The seed paper's self-sensing board: Rm = 31.1 kohm, Ct = 220 pF, Rs = 1 ohm
    /// (:attr:`Board.circuit` of :meth:`Board.seed`).
    ///
    /// Parameters
    /// ----------
    /// rs : float, default 1.0
    ///     Electrode resistance, ohm.
    /// rp : float or None
    ///     Dielectric parallel resistance, ohm; ``None`` is lossless.
    #[staticmethod]
    #[pyo3(signature = (rs = None, rp = None))]
    fn authors_board(
        rs: Option<&Bound<'_, PyAny>>,
        rp: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let s = Board::SEED.circuit;
        let rs = match rs {
            Some(v) => float_of("rs", v)?,
            None => s.rs,
        };
        let rp = match rp {
            Some(v) if !v.is_none() => float_of("rp", v)?,
            _ => s.rp,
        };
        Ok(PyCircuit(Circuit::new(s.rm, s.ct, rs, rp).py()?))
    }
    /// Measuring resistor Rm, ohm.
    #[getter]
    fn rm(&self) -> f64 {
        self.0.rm
    }
    /// Transient-suppression capacitor Ct, F.
    #[getter]
    fn ct(&self) -> f64 {
        self.0.ct
    }
    /// Electrode resistance Rs, ohm.
    #[getter]
    fn rs(&self) -> f64 {
        self.0.rs
    }
    /// Dielectric parallel resistance Rp, ohm, or ``None`` for a lossless dielectric.
    #[getter]
    fn rp(&self) -> Option<f64> {
        self.0.rp.is_finite().then_some(self.0.rp)
    }
    /// Rp, ohm, with ``inf`` for a lossless dielectric.
    #[getter]
    fn rp_or_inf(&self) -> f64 {
        self.0.rp
    }
    /// A copy with the given fields changed (``rm``, ``ct``, ``rs``, ``rp``).
    #[pyo3(signature = (**changes))]
    fn replace(&self, py: Python<'_>, changes: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Ok(PyCircuit(circuit_from(
            kwargs(py, changes).as_any(),
            "circuit",
            self.0,
        )?))
    }
    /// The fields as a dict (``rp`` is ``inf`` for a lossless dielectric).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        circuit_dict(py, &self.0)
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let c = slf.get().0;
        (slf.get_type(), (c.rm, c.ct, c.rs, c.rp)).into_pyobject(slf.py())
    }
    fn __repr__(&self) -> String {
        let c = &self.0;
        format!(
            "Circuit(rm={:?}, ct={:?}, rs={:?}, rp={:?})",
            c.rm, c.ct, c.rs, c.rp
        )
    }
}

// ------------------------------------------------------------------ Supply

/// The HV supply as the sensing signal sees it: ``Rpp || Rsrc || (Rps + 1/(j w Cf))`` to
/// ground.
///
/// The authors' constants (their ``Rvs``, ``Rvp``, ``C``) differ by orders of magnitude
/// across their MATLAB script and firmware versions; each preset says which it follows.
/// Fit them from reference capacitors before trusting absolute capacitances.
///
/// Parameters
/// ----------
/// rps : float
///     Series resistance in front of the output filter capacitor, ohm (``0 <= rps < inf``).
/// rpp : float
///     Parallel (bleeder / feedback divider) resistance, ohm (``0 < rpp <= inf``).
/// cf : float
///     Output ripple-filter capacitor, F (``0 < cf < inf``).
/// r_source : float, default inf
///     Output resistance of the HV source, ohm (``0 < r_source <= inf``; ``inf``: none).
///
/// Raises
/// ------
/// ParameterError
///     Naming the first bad field.
#[pyclass(
    name = "Supply",
    module = "selfsense._core",
    frozen,
    eq,
    from_py_object
)]
#[derive(Clone, PartialEq)]
pub struct PySupply(pub Supply);

#[pymethods]
impl PySupply {
    #[new]
    #[pyo3(signature = (rps, rpp, cf, r_source = None))]
    fn new(
        rps: &Bound<'_, PyAny>,
        rpp: &Bound<'_, PyAny>,
        cf: &Bound<'_, PyAny>,
        r_source: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let r_source = match r_source {
            Some(v) => float_of("r_source", v)?,
            None => f64::INFINITY,
        };
        Ok(PySupply(
            Supply::with_source(
                float_of("rps", rps)?,
                float_of("rpp", rpp)?,
                float_of("cf", cf)?,
                r_source,
            )
            .py()?,
        ))
    }
    /// The authors' MATLAB HV script: Rps (their ``Rvs``) 70.742 ohm, Rpp (``Rvp``)
    /// 6.435 Gohm, Cf (``C``) 3000 pF. The seed board's default.
    #[staticmethod]
    fn authors_matlab() -> Self {
        PySupply(Supply::AUTHORS_MATLAB)
    }
    /// The same as :meth:`authors_matlab` (the name of earlier releases; these are the
    /// MATLAB script's constants, not the firmware's: see :meth:`firmware_v4_collect`,
    /// :meth:`firmware_v4`, :meth:`firmware_v5`).
    #[staticmethod]
    fn authors_firmware() -> Self {
        PySupply(Supply::AUTHORS_MATLAB)
    }
    /// Firmware ``Teensy_Pure_DFT_V4_cap_Phase_collect``: Rvs 70 000.742 ohm, Rvp
    /// 6.435 Gohm, C 4022 pF.
    #[staticmethod]
    fn firmware_v4_collect() -> Self {
        PySupply(Supply::FIRMWARE_V4_COLLECT)
    }
    /// Firmware V4: Rvs 2680 ohm, Rvp 956.6 kohm, C 3135 pF.
    #[staticmethod]
    fn firmware_v4() -> Self {
        PySupply(Supply::FIRMWARE_V4)
    }
    /// Firmware ``V5_Closed_loop``: Rvs 2650 ohm, Rvp 987.6 kohm, C 3113 pF.
    #[staticmethod]
    fn firmware_v5() -> Self {
        PySupply(Supply::FIRMWARE_V5)
    }
    /// ESTIMATE for the Trek 50/12 amplifier (Rps = 1 kohm, Rpp = 1 Gohm, Cf = 10 nF): not
    /// published by the manufacturer, an order-of-magnitude guess to be replaced by a fit.
    #[staticmethod]
    fn trek_50_12() -> Self {
        PySupply(Supply::TREK_50_12_ESTIMATE)
    }
    /// ESTIMATE for the EMCO C80 DC-DC converter: the authors ran it with their MATLAB
    /// script's constants (:meth:`authors_matlab`); its real output network is not
    /// published. Fit before trusting.
    #[staticmethod]
    fn emco_c80() -> Self {
        PySupply(Supply::EMCO_C80_ESTIMATE)
    }
    /// Series resistance Rps, ohm.
    #[getter]
    fn rps(&self) -> f64 {
        self.0.rps
    }
    /// Parallel resistance Rpp, ohm.
    #[getter]
    fn rpp(&self) -> f64 {
        self.0.rpp
    }
    /// Filter capacitor Cf, F.
    #[getter]
    fn cf(&self) -> f64 {
        self.0.cf
    }
    /// Output resistance of the HV source, ohm (``inf``: none).
    #[getter]
    fn r_source(&self) -> f64 {
        self.0.r_source
    }
    /// The exact impedance at ``f`` (Hz), ohm.
    fn impedance<'py>(&self, py: Python<'py>, f: f64) -> PyResult<Bound<'py, PyComplex>> {
        let w = selfsense_core::circuit::angular_frequency(f).py()?;
        let z = self.0.z(w);
        Ok(PyComplex::from_doubles(py, z.re, z.im))
    }
    /// A copy with the given fields changed (``rps``, ``rpp``, ``cf``, ``r_source``).
    #[pyo3(signature = (**changes))]
    fn replace(&self, py: Python<'_>, changes: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Ok(PySupply(supply_from(
            kwargs(py, changes).as_any(),
            "supply",
            self.0,
        )?))
    }
    /// The fields as a dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        supply_dict(py, &self.0)
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let s = slf.get().0;
        (slf.get_type(), (s.rps, s.rpp, s.cf, s.r_source)).into_pyobject(slf.py())
    }
    fn __repr__(&self) -> String {
        let s = &self.0;
        format!(
            "Supply(rps={:?}, rpp={:?}, cf={:?}, r_source={:?})",
            s.rps, s.rpp, s.cf, s.r_source
        )
    }
}

// ------------------------------------------------------------------ Clamp

/// The bidirectional Zener pair across Ct.
///
/// Parameters
/// ----------
/// v : float, default 13.0
///     Clamp voltage, V (``0 < v <= inf``; ``inf``: no clamp).
/// r : float, default 10.0
///     On-resistance above the clamp voltage, ohm.
#[pyclass(name = "Clamp", module = "selfsense._core", frozen, eq, from_py_object)]
#[derive(Clone, PartialEq)]
pub struct PyClamp(pub Clamp);

#[pymethods]
impl PyClamp {
    #[new]
    #[pyo3(signature = (v = None, r = None))]
    fn new(v: Option<&Bound<'_, PyAny>>, r: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let c = Clamp {
            v: v.map(|x| float_of("clamp_v", x))
                .transpose()?
                .unwrap_or(Clamp::SEED.v),
            r: r.map(|x| float_of("clamp_r", x))
                .transpose()?
                .unwrap_or(Clamp::SEED.r),
        };
        c.validate().py()?;
        Ok(PyClamp(c))
    }
    /// Clamp voltage, V.
    #[getter]
    fn v(&self) -> f64 {
        self.0.v
    }
    /// On-resistance, ohm.
    #[getter]
    fn r(&self) -> f64 {
        self.0.r
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let c = slf.get().0;
        (slf.get_type(), (c.v, c.r)).into_pyobject(slf.py())
    }
    fn __repr__(&self) -> String {
        format!("Clamp(v={:?}, r={:?})", self.0.v, self.0.r)
    }
}

// ------------------------------------------------------------------ Board

const PRESETS: [(&str, Board); 5] = [
    ("seed", Board::SEED),
    ("upgrade", Board::UPGRADE),
    ("firmware_v4_collect", Board::FIRMWARE_V4_COLLECT),
    ("firmware_v4", Board::FIRMWARE_V4),
    ("firmware_v5", Board::FIRMWARE_V5),
];

fn preset(name: &str) -> PyResult<Board> {
    let key = name.trim().to_ascii_lowercase().replace('-', "_");
    PRESETS
        .iter()
        .find(|(n, _)| *n == key)
        .map(|(_, b)| *b)
        .ok_or_else(|| {
            let names: Vec<&str> = PRESETS.iter().map(|(n, _)| *n).collect();
            error::unknown_name(
                "preset",
                format!(
                    "preset {name:?} is not a board preset (known: {})",
                    names.join(", ")
                ),
            )
        })
}

const BOARD_KEYS: [&str; 10] = [
    "preset",
    "circuit",
    "supply",
    "clamp",
    "vnet",
    "vm",
    "f",
    "amplitude",
    "fs",
    "order",
];

fn board_from(d: &Bound<'_, PyAny>, base: Board) -> PyResult<Board> {
    let t = Table::new(d, "board", &BOARD_KEYS)?;
    let mut b = match t.sub("preset")? {
        Some(p) => preset(&p.extract::<String>().map_err(|_| {
            error::type_err(
                "board.preset",
                "board.preset: expected a preset name".to_string(),
            )
        })?)?,
        None => base,
    };
    if let Some(v) = t.sub("circuit")? {
        b.circuit = circuit_from(&v, "board.circuit", b.circuit)?;
    }
    if let Some(v) = t.sub("supply")? {
        b.supply = supply_from(&v, "board.supply", b.supply)?;
    }
    if let Some(v) = t.sub("clamp")? {
        b.clamp = clamp_from(&v, "board.clamp", b.clamp)?;
    }
    if let Some(v) = t.sub("vnet")? {
        b.vnet = chain_from(&v, "board.vnet", b.vnet)?;
    }
    if let Some(v) = t.sub("vm")? {
        b.vm = chain_from(&v, "board.vm", b.vm)?;
    }
    b.f = t.f("f", b.f)?;
    b.amplitude = t.f("amplitude", b.amplitude)?;
    b.fs = t.f("fs", b.fs)?;
    if let Some(v) = t.sub("order")? {
        b.order = order_of("board.order", &v)?;
    }
    b.validate().py()?;
    Ok(b)
}

/// One self-sensing set-up: the network, the HV supply's output network, the Zener clamp,
/// each channel's analogue chain and ADC, the sensing tone, the sample rate and the order
/// of the channels in the board's raw stream.
///
/// Every component takes a board: the simulator (:func:`selfsense.sim.simulate`), the
/// detector and solve path, the fused pipeline (:func:`selfsense.pipeline.build_pipeline`),
/// the closed-loop harness and every CLI command (``--board NAME`` or ``--board FILE``).
/// Arrays in the library are always (Vnet, Vm); :attr:`order` says how this board's raw
/// stream arrives, and the readers put it into that order once. Save and load with
/// :func:`selfsense.board.save` / :func:`selfsense.board.load` (TOML or JSON).
///
/// Parameters
/// ----------
/// circuit : Circuit, optional
/// supply : Supply, optional
/// clamp : Clamp, optional
/// vnet, vm : Chain, optional
///     The Vnet and Vm channels' chains.
/// f : float, optional
///     Sensing tone frequency, Hz.
/// amplitude : float, optional
///     Sensing tone amplitude at the network, V peak.
/// fs : float, optional
///     ADC sample rate, Hz.
/// order : {"vnet,vm", "vm,vnet"}, optional
///     Channel order of the raw stream.
///
/// Every parameter not given is the seed board's (:meth:`seed`).
///
/// Raises
/// ------
/// ParameterError
///     Naming the first bad field (e.g. ``f`` at or above ``fs / 2``).
///
/// Notes
/// -----
/// The presets and where their constants come from (the authors' names in brackets:
/// their ``Cf`` is our ``ct``, their ``C`` our ``supply.cf``, their ``Rvs``/``Rvp`` our
/// ``supply.rps``/``supply.rpp``, their ``Gain_T``/``Gain_R`` the Vnet/Vm chains' volts per
/// code):
///
/// ``seed``
///     The paper's board and its MATLAB HV script's supply constants (Rvs 70.742 ohm,
///     C 3000 pF, Rvp 6.435 Gohm); 12 V at 1 kHz, 40 kHz, 12-bit 0-2.5 V ADC; Vm chain
///     INA gain 1 (estimate), 10:1, 10 kHz Butterworth, +1.25 V; Vnet 20:1 (estimate).
/// ``upgrade``
///     The upgrade the paper points to: 1 MHz ADC (16-bit), 10 kHz tone, the low-pass
///     at 100 kHz; otherwise as ``seed``. A design choice, not a built board.
/// ``firmware_v4_collect``
///     Firmware ``Teensy_Pure_DFT_V4_cap_Phase_collect``: Rvs 70 000.742 ohm, Rvp 6.435
///     Gohm, C 4022 pF, ``Gain_T`` 0.02996 and ``Gain_R`` 0.00717 V per code.
/// ``firmware_v4``
///     Firmware V4: Rvs 2680 ohm, Rvp 956.6 kohm, C 3135 pF.
/// ``firmware_v5``
///     Firmware ``V5_Closed_loop``: Rvs 2650 ohm, Rvp 987.6 kohm, C 3113 pF, Rs 3710 ohm,
///     Rm 31.11 kohm.
///
/// Rm is 31.1-31.11 kohm and Ct 220 pF throughout. The supply constants vary by orders of
/// magnitude between sources: treat them as parameters to fit
/// (:mod:`selfsense.compensation`).
///
/// Examples
/// --------
/// >>> from selfsense import Board
/// >>> b = Board.seed()
/// >>> b.circuit.rm, b.f, b.fs, b.order
/// (31100.0, 1000.0, 40000.0, 'vnet,vm')
/// >>> Board.preset("upgrade").fs
/// 1000000.0
/// >>> b.replace(circuit=b.circuit.replace(rs=3710.0)).circuit.rs
/// 3710.0
#[pyclass(name = "Board", module = "selfsense._core", frozen, eq, from_py_object)]
#[derive(Clone, PartialEq)]
pub struct PyBoard(pub Board);

#[pymethods]
impl PyBoard {
    #[new]
    #[pyo3(signature = (*, circuit = None, supply = None, clamp = None, vnet = None, vm = None, f = None, amplitude = None, fs = None, order = None))]
    #[allow(clippy::too_many_arguments)] // the Python signature: one keyword per field
    fn new(
        circuit: Option<&Bound<'_, PyAny>>,
        supply: Option<&Bound<'_, PyAny>>,
        clamp: Option<&Bound<'_, PyAny>>,
        vnet: Option<&Bound<'_, PyAny>>,
        vm: Option<&Bound<'_, PyAny>>,
        f: Option<&Bound<'_, PyAny>>,
        amplitude: Option<&Bound<'_, PyAny>>,
        fs: Option<&Bound<'_, PyAny>>,
        order: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let circuit = circuit
            .filter(|v| !v.is_none())
            .map(|v| typed_arg::<PyCircuit>(v, "circuit", "a selfsense.Circuit"))
            .transpose()?;
        let supply = supply
            .filter(|v| !v.is_none())
            .map(|v| typed_arg::<PySupply>(v, "supply", "a selfsense.Supply"))
            .transpose()?;
        let clamp = clamp
            .filter(|v| !v.is_none())
            .map(|v| typed_arg::<PyClamp>(v, "clamp", "a selfsense.Clamp"))
            .transpose()?;
        let vnet = vnet
            .filter(|v| !v.is_none())
            .map(|v| typed_arg::<PyChain>(v, "vnet", "a selfsense.Chain"))
            .transpose()?;
        let vm = vm
            .filter(|v| !v.is_none())
            .map(|v| typed_arg::<PyChain>(v, "vm", "a selfsense.Chain"))
            .transpose()?;
        let s = Board::SEED;
        let b = Board {
            circuit: circuit.map_or(s.circuit, |c| c.0),
            supply: supply.map_or(s.supply, |c| c.0),
            clamp: clamp.map_or(s.clamp, |c| c.0),
            vnet: vnet.map_or(s.vnet, |c| c.0),
            vm: vm.map_or(s.vm, |c| c.0),
            f: f.map(|v| float_of("f", v)).transpose()?.unwrap_or(s.f),
            amplitude: amplitude
                .map(|v| float_of("amplitude", v))
                .transpose()?
                .unwrap_or(s.amplitude),
            fs: fs.map(|v| float_of("fs", v)).transpose()?.unwrap_or(s.fs),
            order: order
                .map(|v| order_of("order", v))
                .transpose()?
                .unwrap_or(s.order),
        };
        b.validate().py()?;
        Ok(PyBoard(b))
    }
    /// The seed paper's board (see the class notes).
    #[staticmethod]
    fn seed() -> Self {
        PyBoard(Board::SEED)
    }
    /// The 1 MHz / 10 kHz upgrade (see the class notes).
    #[staticmethod]
    fn upgrade() -> Self {
        PyBoard(Board::UPGRADE)
    }
    /// A preset by name: ``"seed"``, ``"upgrade"``, ``"firmware_v4_collect"``,
    /// ``"firmware_v4"``, ``"firmware_v5"``.
    ///
    /// Raises
    /// ------
    /// UnknownNameError
    ///     For any other name (the message lists the known ones).
    #[staticmethod]
    #[pyo3(name = "preset")]
    fn preset_py(name: &str) -> PyResult<Self> {
        preset(name).map(PyBoard)
    }
    /// The preset names, in the order of the class notes.
    #[staticmethod]
    fn presets() -> Vec<&'static str> {
        PRESETS.iter().map(|(n, _)| *n).collect()
    }
    /// A board from a dict as :meth:`to_dict` writes it (or a saved TOML/JSON file holds):
    /// a ``preset`` key (default ``"seed"``) and any fields to change, nested as in
    /// :meth:`to_dict`.
    ///
    /// Raises
    /// ------
    /// UnknownNameError
    ///     An unknown key, named with its path (e.g. ``board.vm.gian``) or an unknown preset.
    /// ParameterTypeError
    ///     A value of the wrong type, named with its path.
    /// ParameterError
    ///     A value out of range.
    #[staticmethod]
    fn from_dict(d: &Bound<'_, PyAny>) -> PyResult<Self> {
        board_from(d, Board::SEED).map(PyBoard)
    }
    /// The board as a plain dict of its fields (nested dicts for the parts; floats in SI
    /// units, ``inf`` where a field is infinite; ``order`` as a string).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let b = &self.0;
        let d = PyDict::new(py);
        d.set_item("circuit", circuit_dict(py, &b.circuit)?)?;
        d.set_item("supply", supply_dict(py, &b.supply)?)?;
        d.set_item("clamp", clamp_dict(py, &b.clamp)?)?;
        d.set_item("vnet", chain_dict(py, &b.vnet)?)?;
        d.set_item("vm", chain_dict(py, &b.vm)?)?;
        d.set_item("f", b.f)?;
        d.set_item("amplitude", b.amplitude)?;
        d.set_item("fs", b.fs)?;
        d.set_item("order", b.order.name())?;
        Ok(d)
    }
    /// A copy with the given fields changed: parts as objects (``circuit=Circuit(...)``) or
    /// as dicts of the fields to change (``vm={"gain": 2.0}``).
    #[pyo3(signature = (**changes))]
    fn replace(&self, py: Python<'_>, changes: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let d = kwargs(py, changes).copy()?;
        for (k, v) in d.clone().iter() {
            let k: String = k.extract()?;
            let dict = if let Ok(c) = v.extract::<PyCircuit>() {
                Some(circuit_dict(py, &c.0)?)
            } else if let Ok(c) = v.extract::<PySupply>() {
                Some(supply_dict(py, &c.0)?)
            } else if let Ok(c) = v.extract::<PyClamp>() {
                Some(clamp_dict(py, &c.0)?)
            } else if let Ok(c) = v.extract::<PyChain>() {
                Some(chain_dict(py, &c.0)?)
            } else {
                None
            };
            if let Some(dict) = dict {
                d.set_item(k, dict)?;
            }
        }
        if d.contains("preset")? {
            return Err(error::unknown_name(
                "preset",
                "replace: 'preset' is not a field (use Board.preset(name))".to_string(),
            ));
        }
        board_from(d.as_any(), self.0).map(PyBoard)
    }
    /// The measuring network and transducer model.
    #[getter]
    fn circuit(&self) -> PyCircuit {
        PyCircuit(self.0.circuit)
    }
    /// The HV supply's output network.
    #[getter]
    fn supply(&self) -> PySupply {
        PySupply(self.0.supply)
    }
    /// The Zener clamp across Ct.
    #[getter]
    fn clamp(&self) -> PyClamp {
        PyClamp(self.0.clamp)
    }
    /// The Vnet channel's chain and ADC.
    #[getter]
    fn vnet(&self) -> PyChain {
        PyChain(self.0.vnet)
    }
    /// The Vm channel's chain and ADC.
    #[getter]
    fn vm(&self) -> PyChain {
        PyChain(self.0.vm)
    }
    /// Sensing tone frequency, Hz.
    #[getter]
    fn f(&self) -> f64 {
        self.0.f
    }
    /// Sensing tone amplitude, V peak.
    #[getter]
    fn amplitude(&self) -> f64 {
        self.0.amplitude
    }
    /// ADC sample rate, Hz.
    #[getter]
    fn fs(&self) -> f64 {
        self.0.fs
    }
    /// Channel order of the raw stream: ``"vnet,vm"`` or ``"vm,vnet"``.
    #[getter]
    fn order(&self) -> &'static str {
        self.0.order.name()
    }
    /// The raw columns holding (Vnet, Vm): ``(0, 1)`` or ``(1, 0)``.
    #[getter]
    fn columns(&self) -> (usize, usize) {
        self.0.order.columns()
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let from_dict = slf.get_type().getattr("from_dict")?;
        (from_dict, (slf.get().to_dict(py)?,)).into_pyobject(py)
    }
    fn __repr__(&self) -> String {
        let b = &self.0;
        let name = PRESETS
            .iter()
            .find(|(_, p)| p == b)
            .map(|(n, _)| format!("Board.preset({n:?})"));
        name.unwrap_or_else(|| {
            format!(
                "Board(f={:?}, fs={:?}, amplitude={:?}, order={:?}, circuit={}, supply={}, ...)",
                b.f,
                b.fs,
                b.amplitude,
                b.order.name(),
                PyCircuit(b.circuit).__repr__(),
                PySupply(b.supply).__repr__()
            )
        })
    }
}

/// Extract a board argument: a `Board`, a preset name, or a dict (as `Board.from_dict`).
pub fn board_arg(obj: &Bound<'_, PyAny>) -> PyResult<Board> {
    if let Ok(b) = obj.extract::<PyBoard>() {
        return Ok(b.0);
    }
    if let Ok(s) = obj.extract::<String>() {
        return preset(&s);
    }
    if obj.cast::<PyDict>().is_ok() {
        return board_from(obj, Board::SEED);
    }
    Err(error::type_err(
        "board",
        "board: expected a Board, a preset name or a dict of fields".to_string(),
    ))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyAdc>()?;
    m.add_class::<PyChain>()?;
    m.add_class::<PyCircuit>()?;
    m.add_class::<PySupply>()?;
    m.add_class::<PyClamp>()?;
    m.add_class::<PyBoard>()?;
    Ok(())
}
