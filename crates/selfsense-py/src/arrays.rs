//! Borrowing numpy arrays as core [`Frames`] without copying where the layout allows.
use crate::error::{param_err, shape_err, type_err};
use numpy::prelude::*;
use numpy::{Element, PyArrayDyn, PyReadonlyArrayDyn, PyUntypedArray};
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};
use selfsense_core::demod::{Channel, Frames, Sample};
use selfsense_core::CoreError;

/// Inputs above this many samples are processed with the GIL released.
pub const RELEASE_GIL_ABOVE: usize = 1 << 15;

/// `f()`, detached from the interpreter (other Python threads run meanwhile) when the
/// work, `n` samples, is above `above`; attached for small blocks, where detaching costs
/// more than it frees.
pub fn detached_above<T: Send>(
    py: Python<'_>,
    n: usize,
    above: usize,
    f: impl FnOnce() -> T + Send,
) -> T {
    if n > above {
        py.detach(f)
    } else {
        f()
    }
}

/// `obj` through `numpy.ascontiguousarray(obj, "float64")`; a failed conversion is
/// `err(name, "{name}: {what}: {numpy's error}")`.
pub fn contiguous_f64<'py>(
    name: &str,
    obj: &Bound<'py, PyAny>,
    what: &str,
    err: impl FnOnce(&str, String) -> PyErr,
) -> PyResult<Bound<'py, PyAny>> {
    obj.py()
        .import("numpy")?
        .call_method1("ascontiguousarray", (obj, "float64"))
        .map_err(|e| err(name, format!("{name}: {what}: {e}")))
}

/// The supported sample dtypes, for messages.
pub const DTYPES: &str = "int16, uint16, int32, uint32, float32, float64";

/// A borrowed array: base slice covering every element, shape, strides in elements.
pub struct View<'a, T> {
    pub data: &'a [T],
    pub shape: Vec<usize>,
    pub strides: Vec<usize>,
}

/// Borrow `a` as a strided slice, or `None` when its layout cannot be expressed that way
/// (negative or unaligned strides): the caller then makes a contiguous copy.
pub fn view<'a, T: Element>(a: &'a PyReadonlyArrayDyn<'_, T>) -> Option<View<'a, T>> {
    let arr: &Bound<'_, PyArrayDyn<T>> = a;
    let isz = std::mem::size_of::<T>() as isize;
    if !arr.is_aligned() {
        return None;
    }
    let shape = arr.shape().to_vec();
    let mut strides = Vec::with_capacity(shape.len());
    for &s in arr.strides() {
        if s < 0 || s % isz != 0 {
            return None;
        }
        strides.push((s / isz) as usize);
    }
    let extent = if shape.contains(&0) {
        0
    } else {
        1 + shape
            .iter()
            .zip(&strides)
            .map(|(&d, &s)| (d - 1) * s)
            .sum::<usize>()
    };
    let data = if extent == 0 {
        &[][..]
    } else {
        // SAFETY: numpy guarantees that every element addressed by shape and (non-negative)
        // strides lies inside the array's buffer, so [data, data + extent) is readable; the
        // read-only borrow `a` keeps the buffer alive and unaliased by writers from Rust for
        // the lifetime 'a.
        unsafe { std::slice::from_raw_parts(arr.data() as *const T, extent) }
    };
    Some(View {
        data,
        shape,
        strides,
    })
}

/// One input in one of the supported dtypes.
pub enum AnyArray<'py> {
    I16(PyReadonlyArrayDyn<'py, i16>),
    U16(PyReadonlyArrayDyn<'py, u16>),
    I32(PyReadonlyArrayDyn<'py, i32>),
    U32(PyReadonlyArrayDyn<'py, u32>),
    F32(PyReadonlyArrayDyn<'py, f32>),
    F64(PyReadonlyArrayDyn<'py, f64>),
}

fn dtype_error(name: &str, arr: &Bound<'_, PyUntypedArray>) -> PyErr {
    let dt = arr.dtype();
    let native = dt.is_native_byteorder().unwrap_or(true);
    let s = dt
        .str()
        .map(|s| s.to_string())
        .unwrap_or_else(|_| "?".into());
    if !native {
        type_err(name, format!(
            "{name}: dtype {s} has non-native byte order; convert with {name}.astype({name}.dtype.newbyteorder('='))"
        ))
    } else {
        type_err(
            name,
            format!("{name}: unsupported dtype {s}; supported: {DTYPES}"),
        )
    }
}

/// Borrow `obj` (a numpy array, or anything `numpy.asarray` accepts) in its own dtype;
/// arrays whose layout needs it are made contiguous first.
pub fn any_array<'py>(name: &str, obj: &Bound<'py, PyAny>) -> PyResult<AnyArray<'py>> {
    let py = obj.py();
    let obj = if obj.cast::<PyUntypedArray>().is_ok() {
        obj.clone()
    } else {
        py.import("numpy")?
            .call_method1("asarray", (obj,))
            .map_err(|e| {
                type_err(
                    name,
                    format!("{name}: cannot convert to a numpy array: {e}"),
                )
            })?
    };
    let untyped = obj.cast::<PyUntypedArray>()?;
    macro_rules! try_dtype {
        ($t:ty, $v:ident) => {
            if let Ok(a) = obj.cast::<PyArrayDyn<$t>>() {
                let ro = a
                    .try_readonly()
                    .map_err(|e| param_err(name, format!("{name}: {e}")))?;
                if view(&ro).is_some() {
                    return Ok(AnyArray::$v(ro));
                }
                // A fresh C-ordered copy is always aligned with non-negative strides.
                let kw = pyo3::types::PyDict::new(py);
                kw.set_item("order", "C")?;
                kw.set_item("copy", true)?;
                let c = py
                    .import("numpy")?
                    .getattr("array")?
                    .call((a,), Some(&kw))?;
                let c = c.cast_into::<PyArrayDyn<$t>>()?;
                return Ok(AnyArray::$v(c.readonly()));
            }
        };
    }
    try_dtype!(i16, I16);
    try_dtype!(u16, U16);
    try_dtype!(i32, I32);
    try_dtype!(u32, U32);
    try_dtype!(f32, F32);
    try_dtype!(f64, F64);
    Err(dtype_error(name, untyped))
}

/// A list or tuple of 1-D arrays (one per channel), or `None` for a single array.
pub fn as_sequence<'py>(obj: &Bound<'py, PyAny>) -> Option<Vec<Bound<'py, PyAny>>> {
    if let Ok(t) = obj.cast::<PyTuple>() {
        return Some(t.iter().collect());
    }
    if let Ok(l) = obj.cast::<PyList>() {
        // A list of numbers is one channel; a list of arrays/lists is several.
        let items: Vec<_> = l.iter().collect();
        if items
            .iter()
            .all(|i| i.cast::<PyUntypedArray>().is_ok() || i.cast::<PyList>().is_ok())
            && !items.is_empty()
        {
            return Some(items);
        }
    }
    None
}

/// Per-channel strided views over a list of 1-D arrays of one dtype.
pub fn planar<'a, T: Element + Sample>(
    name: &str,
    views: &'a [View<'a, T>],
) -> PyResult<(Vec<Channel<'a, T>>, usize)> {
    let mut chans = Vec::with_capacity(views.len());
    let len = views
        .first()
        .map(|v| v.shape.first().copied().unwrap_or(1))
        .unwrap_or(0);
    for (i, v) in views.iter().enumerate() {
        if v.shape.len() != 1 {
            return Err(shape_err(
                name,
                format!(
                    "{name}[{i}] must be 1-D (one channel), got {} dimensions",
                    v.shape.len()
                ),
            ));
        }
        if v.shape[0] != len {
            return Err(shape_err(name, format!(
                "{name}: every channel must hold the same number of samples: {name}[0] has {len}, {name}[{i}] has {}",
                v.shape[0]
            )));
        }
        chans.push(Channel {
            data: v.data,
            stride: v.strides[0],
        });
    }
    Ok((chans, len))
}

/// What to do with a borrowed block of frames, whatever its sample type.
pub trait FramesSink {
    /// What the sink returns.
    type Out;
    /// Consume one block.
    fn feed<S: Sample>(&mut self, frames: &Frames<'_, S>) -> PyResult<Self::Out>;
}

/// Borrow `x` as frames of `channels` channels and hand them to `sink`.
///
/// `x` is one array shaped `(n, channels)` (or `(n,)` when `channels == 1`), or a list or
/// tuple of `channels` 1-D arrays of one dtype and equal length; any supported dtype.
pub fn with_frames<K: FramesSink>(
    x: &Bound<'_, PyAny>,
    channels: usize,
    sink: &mut K,
) -> PyResult<K::Out> {
    if let Some(items) = as_sequence(x) {
        let arrays = items
            .iter()
            .map(|i| any_array("x", i))
            .collect::<PyResult<Vec<_>>>()?;
        macro_rules! go {
            ($v:ident) => {{
                let ros: Vec<_> = arrays
                    .into_iter()
                    .map(|a| match a {
                        AnyArray::$v(r) => Ok(r),
                        _ => Err(type_err("x", "x: every channel must have the same dtype")),
                    })
                    .collect::<PyResult<_>>()?;
                feed_planar(&ros, channels, sink)
            }};
        }
        return match arrays.first() {
            None => Err(shape_err("x", "x: an empty sequence holds no channel")),
            Some(AnyArray::I16(_)) => go!(I16),
            Some(AnyArray::U16(_)) => go!(U16),
            Some(AnyArray::I32(_)) => go!(I32),
            Some(AnyArray::U32(_)) => go!(U32),
            Some(AnyArray::F32(_)) => go!(F32),
            Some(AnyArray::F64(_)) => go!(F64),
        };
    }
    match any_array("x", x)? {
        AnyArray::I16(a) => feed_array(&a, channels, sink),
        AnyArray::U16(a) => feed_array(&a, channels, sink),
        AnyArray::I32(a) => feed_array(&a, channels, sink),
        AnyArray::U32(a) => feed_array(&a, channels, sink),
        AnyArray::F32(a) => feed_array(&a, channels, sink),
        AnyArray::F64(a) => feed_array(&a, channels, sink),
    }
}

fn channel_error(expected: usize, got: usize) -> PyErr {
    crate::error::to_py(CoreError::Shape {
        name: "x",
        what: "channels",
        expected,
        got,
    })
}

fn feed_array<T: Element + Sample, K: FramesSink>(
    a: &PyReadonlyArrayDyn<'_, T>,
    channels: usize,
    sink: &mut K,
) -> PyResult<K::Out> {
    let v = view(a).ok_or_else(|| shape_err("x", "x: unsupported memory layout"))?;
    let frames = match v.shape.len() {
        1 => Frames::strided(v.data, v.shape[0], 1, v.strides[0], 0),
        2 => Frames::strided(v.data, v.shape[0], v.shape[1], v.strides[0], v.strides[1]),
        d => {
            return Err(shape_err("x", format!(
                "x must be shaped (n, channels) = (n, {channels}) or (n,) for one channel, got {d} dimensions"
            )))
        }
    }
    .map_err(crate::error::to_py)?;
    if frames.channels() != channels {
        return Err(channel_error(channels, frames.channels()));
    }
    sink.feed(&frames)
}

fn feed_planar<T: Element + Sample, K: FramesSink>(
    ros: &[PyReadonlyArrayDyn<'_, T>],
    channels: usize,
    sink: &mut K,
) -> PyResult<K::Out> {
    let views: Vec<View<'_, T>> = ros
        .iter()
        .map(|r| view(r).ok_or_else(|| shape_err("x", "x: unsupported memory layout")))
        .collect::<PyResult<_>>()?;
    let (chans, len) = planar("x", &views)?;
    let frames = Frames::planar(&chans, len).map_err(crate::error::to_py)?;
    if frames.channels() != channels {
        return Err(channel_error(channels, frames.channels()));
    }
    sink.feed(&frames)
}

/// `obj` (an array or anything `numpy.asarray` takes) as a contiguous 1-D array of `T`
/// (`float64` or `complex128`), converted as numpy converts; every error names `name`.
/// Complex values where real ones are needed, and non-numeric dtypes, are refused
/// rather than cast.
pub fn vector<'py, T: Element>(
    name: &str,
    obj: &Bound<'py, PyAny>,
) -> PyResult<numpy::PyReadonlyArray1<'py, T>> {
    let py = obj.py();
    let np = py.import("numpy")?;
    let a = np.call_method1("asarray", (obj,)).map_err(|e| {
        type_err(
            name,
            format!("{name}: cannot convert to a numpy array: {e}"),
        )
    })?;
    let dtype = a.getattr("dtype")?;
    let kind: String = dtype.getattr("kind")?.extract()?;
    let want = T::get_dtype(py);
    let want_kind: String = want.getattr("kind")?.extract()?;
    let ok = if want_kind == "c" { "biufc" } else { "biuf" };
    if !ok.contains(kind.as_str()) {
        return Err(type_err(
            name,
            format!(
                "{name}: dtype {} is not supported here (give {} numbers)",
                dtype.str()?,
                want.str()?
            ),
        ));
    }
    let ndim: usize = a.getattr("ndim")?.extract()?;
    if ndim != 1 {
        return Err(shape_err(
            name,
            format!("{name} must be a 1-D array, got {ndim} dimensions"),
        ));
    }
    let c = np.call_method1("ascontiguousarray", (a, want))?;
    let c = c
        .cast_into::<numpy::PyArray1<T>>()
        .map_err(|_| type_err(name, format!("{name}: cannot convert to a 1-D array")))?;
    Ok(c.readonly())
}

/// A `ParameterTypeError` naming `name` when `obj` holds complex numbers (a Python or
/// numpy complex scalar, or an array of complex dtype), which a conversion to float
/// would silently cut to their real parts.
pub fn refuse_complex(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<()> {
    let kind = || -> PyResult<String> { obj.getattr("dtype")?.getattr("kind")?.extract() };
    if obj.is_instance_of::<pyo3::types::PyComplex>() || kind().is_ok_and(|k| k == "c") {
        return Err(type_err(
            name,
            format!(
                "{name}: complex values are not accepted (the imaginary part would be dropped); pass real numbers"
            ),
        ));
    }
    Ok(())
}
