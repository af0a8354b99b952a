//! # selfsense-ffi
//!
//! A C ABI over the fused real-time pipeline ([`selfsense_core::pipeline::Pipeline`]): ADC
//! codes of the two channels (Vnet, Vm) in, one record per window out (phasors, Ca, Rs,
//! Rp, the calibrated and filtered variable, the PID command). The C declarations are in
//! `include/selfsense.h` (C99, usable from C++ and Arduino/Teensyduino sketches); build the
//! `staticlib` and link `libselfsense_ffi.a` (`docs/c-abi.md`).
//!
//! * Every function checks its pointers and returns a status code ([`SS_OK`] or a negative
//!   `SS_ERR_*`); nothing unwinds across the boundary (on hosts a panic, which the core
//!   never raises by design, is caught and returned as [`SS_ERR_INTERNAL`]).
//! * Errors name the parameter at fault: [`ss_pipeline_new`] writes the message to a
//!   caller's buffer, [`ss_pipeline_last_error`] returns the last failing call's message
//!   on a handle. No global state: handles are independent.
//! * Allocation happens in [`ss_pipeline_new`] only; processing never allocates.
//! * Bare metal (`target_os = "none"`): `#![no_std]`; the `runtime` feature adds the heap
//!   (the C library's `malloc`/`free`) and a panic handler (`abort()`) a staticlib needs.
//!   Without it the rlib links into a Rust binary that brings its own.
//!
//! Units are SI throughout: hertz, seconds, volts, ohms, farads.
#![cfg_attr(target_os = "none", no_std)]
#![deny(unsafe_op_in_unsafe_fn)]
#![warn(missing_docs)]

extern crate alloc;

mod message;
#[cfg(all(feature = "runtime", target_os = "none"))]
mod runtime;

use alloc::alloc::{alloc as raw_alloc, dealloc as raw_dealloc, Layout};
use alloc::boxed::Box;
use alloc::vec::Vec;
use core::ffi::{c_char, c_int};
use core::fmt;
use core::mem::{align_of, size_of};
use selfsense_core::circuit::{Circuit, Supply};
use selfsense_core::control::PidConfig;
use selfsense_core::demod::{Algorithm, DetectorConfig, Frames, WindowKind};
use selfsense_core::error::UnknownOption;
use selfsense_core::pipeline::{Pipeline, PipelineConfig, WindowRecord};
use selfsense_core::solve::{Method, Unknown};
use selfsense_core::CoreError;

/// Version of this ABI (the header's `SS_ABI_VERSION`): raised whenever a declaration of
/// `selfsense.h` changes incompatibly.
pub const SS_ABI_VERSION: u32 = 1;

/// Success.
pub const SS_OK: c_int = 0;
/// A required pointer argument is NULL.
pub const SS_ERR_NULL: c_int = -1;
/// A configuration value is out of range (the message names it).
pub const SS_ERR_CONFIG: c_int = -2;
/// The record buffer cannot hold every window the block completes; nothing was processed.
pub const SS_ERR_CAPACITY: c_int = -3;
/// Bad input to processing: a misaligned, oversized or overlapping buffer, or samples the
/// demodulator rejects; the pipeline is left as it was.
pub const SS_ERR_INPUT: c_int = -4;
/// Memory for the pipeline could not be allocated.
pub const SS_ERR_ALLOC: c_int = -5;
/// A valid option this build of the core does not have (e.g. a newer algorithm).
pub const SS_ERR_UNSUPPORTED: c_int = -6;
/// An internal error (a caught panic): please report it.
pub const SS_ERR_INTERNAL: c_int = -7;

/// Table-driven I/Q demodulation (the core's `"iq"`, the fast path).
pub const SS_ALGORITHM_IQ: u32 = 0;
/// Goertzel's recursion (the core's `"goertzel"`).
pub const SS_ALGORITHM_GOERTZEL: u32 = 1;
/// I/Q demodulation in `f32` (the core's `"iq_f32"`, where the build has it).
pub const SS_ALGORITHM_IQ_F32: u32 = 2;
/// I/Q demodulation in Q15 fixed point (the core's `"iq_q15"`, where the build has it).
pub const SS_ALGORITHM_IQ_Q15: u32 = 3;

/// Rectangular window.
pub const SS_WINDOW_RECT: u32 = 0;
/// Hann window.
pub const SS_WINDOW_HANN: u32 = 1;
/// Hamming window.
pub const SS_WINDOW_HAMMING: u32 = 2;
/// Blackman window.
pub const SS_WINDOW_BLACKMAN: u32 = 3;
/// Blackman-Harris (4-term) window.
pub const SS_WINDOW_BLACKMAN_HARRIS: u32 = 4;
/// Flat-top window.
pub const SS_WINDOW_FLATTOP: u32 = 5;
/// Kaiser window of shape [`SsConfig::window_beta`].
pub const SS_WINDOW_KAISER: u32 = 6;

/// Phasor solve for Ca and Rs (lossless dielectric): the firmware's solve.
pub const SS_METHOD_PHASOR_RS: u32 = 0;
/// Phasor solve for Ca and Rp (the circuit's Rs known).
pub const SS_METHOD_PHASOR_RP: u32 = 1;
/// The corrected A1 equations with the exact supply impedance.
pub const SS_METHOD_A1_EXACT: u32 = 2;
/// The A1 approximation (A1-3 and A1-7 corrected).
pub const SS_METHOD_A1: u32 = 3;
/// The A1 equations exactly as printed.
pub const SS_METHOD_A1_PRINTED: u32 = 4;

/// The sensing network (`ss_circuit`). SI units.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SsCircuit {
    /// Measuring resistor Rm, Ω.
    pub rm: f64,
    /// Transient-suppression capacitor Ct, F.
    pub ct: f64,
    /// Electrode series resistance Rs, Ω.
    pub rs: f64,
    /// Dielectric parallel resistance Rp, Ω (`INFINITY`: lossless).
    pub rp: f64,
}

/// The HV supply's output network (`ss_supply`). SI units.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SsSupply {
    /// Series resistance in front of the output filter capacitor Rps, Ω.
    pub rps: f64,
    /// Parallel (bleeder) resistance Rpp, Ω (`INFINITY`: none).
    pub rpp: f64,
    /// Output filter capacitor Cf, F.
    pub cf: f64,
    /// Output resistance of the HV source, Ω (`INFINITY`: none).
    pub r_source: f64,
}

/// Everything a pipeline is built from (`ss_config`); fill it with [`ss_config_default`]
/// and change what differs. SI units.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SsConfig {
    /// ADC sample rate, Hz.
    pub fs: f64,
    /// Sensing frequency, Hz (`0 < f < fs/2`).
    pub f: f64,
    /// Demodulation window, samples (`2 <= window_length <= 2^24`).
    pub window_length: u32,
    /// Samples between window starts (`1 <= hop <= window_length`); one update per hop.
    pub hop: u32,
    /// An `SS_ALGORITHM_*` value.
    pub algorithm: u32,
    /// An `SS_WINDOW_*` value.
    pub window: u32,
    /// Kaiser shape parameter β (`0 <= β <= 100`), used by [`SS_WINDOW_KAISER`] only.
    pub window_beta: f64,
    /// The sensing network (default: the seed board's).
    pub circuit: SsCircuit,
    /// The HV supply (default: the seed board's).
    pub supply: SsSupply,
    /// An `SS_METHOD_*` value.
    pub method: u32,
    /// Nonzero: run the PID controller (`kp` … `out_max`) on the filtered Ca.
    pub has_pid: i32,
    /// Corner of the first-order low-pass on Ca, Hz (`<= 0` or NaN: no filter).
    pub filter_cutoff: f64,
    /// Proportional gain, V/F.
    pub kp: f64,
    /// Integral gain, V/(F·s).
    pub ki: f64,
    /// Derivative gain, V·s/F.
    pub kd: f64,
    /// Lower limit of the command, V (may be `-INFINITY`).
    pub out_min: f64,
    /// Upper limit of the command, V (may be `INFINITY`).
    pub out_max: f64,
    /// Initial setpoint, F (NaN: none yet, the controller holds until one is set).
    pub setpoint: f64,
}

/// One window's record (`ss_record`): [`WindowRecord`] itself, thirteen `double`s.
pub type SsRecord = WindowRecord;

const _: () = assert!(size_of::<WindowRecord>() == 13 * 8 && align_of::<WindowRecord>() == 8);
const _: () = assert!(size_of::<SsCircuit>() == 32 && size_of::<SsSupply>() == 32);
const _: () = assert!(size_of::<SsConfig>() == 168 && align_of::<SsConfig>() == 8);

/// Why a call failed: the status code and the message, formatted only when asked for.
#[derive(Debug, Clone, Copy)]
enum Error {
    /// A required pointer is NULL.
    Null(&'static str),
    /// An enumeration field holds a value the header does not define.
    NotAnOption {
        name: &'static str,
        value: u32,
        allowed: &'static str,
    },
    /// A defined option the core does not parse (not in this build).
    Unsupported {
        requested: &'static str,
        why: UnknownOption,
    },
    /// The core rejected the configuration.
    Config(CoreError),
    /// The core rejected the samples.
    Input(CoreError),
    /// A pointer not aligned for its type.
    Misaligned { name: &'static str, align: usize },
    /// A count whose buffer could not exist in memory.
    TooLarge { name: &'static str, value: usize },
    /// The sample and record buffers share memory.
    Overlap,
    /// The record buffer is too small for the block.
    Capacity { needed: usize, capacity: usize },
    /// An allocation failed.
    Alloc { bytes: usize },
    /// A caught panic.
    Internal,
}

impl Error {
    fn status(&self) -> c_int {
        match self {
            Error::Null(_) => SS_ERR_NULL,
            Error::NotAnOption { .. } | Error::Config(_) => SS_ERR_CONFIG,
            Error::Unsupported { .. } => SS_ERR_UNSUPPORTED,
            Error::Input(_) | Error::Misaligned { .. } | Error::TooLarge { .. } => SS_ERR_INPUT,
            Error::Overlap => SS_ERR_INPUT,
            Error::Capacity { .. } => SS_ERR_CAPACITY,
            Error::Alloc { .. } => SS_ERR_ALLOC,
            Error::Internal => SS_ERR_INTERNAL,
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Error::Null(name) => write!(f, "{name} is NULL"),
            Error::NotAnOption {
                name,
                value,
                allowed,
            } => write!(f, "{name} = {value} is not one of {allowed}"),
            Error::Unsupported { requested, why } => write!(
                f,
                "{} = '{requested}' is not in this build of selfsense-core: {why}",
                why.name
            ),
            Error::Config(e) | Error::Input(e) => write!(f, "{e}"),
            Error::Misaligned { name, align } => {
                write!(f, "{name} is not aligned to {align} bytes")
            }
            Error::TooLarge { name, value } => {
                write!(f, "{name} = {value} is larger than a buffer can be")
            }
            Error::Overlap => write!(f, "codes and out overlap in memory"),
            Error::Capacity { needed, capacity } => write!(
                f,
                "capacity = {capacity} records is too small: the block completes {needed} \
                 windows (ss_pipeline_outputs_for); nothing was processed"
            ),
            Error::Alloc { bytes } => write!(
                f,
                "could not allocate {bytes} bytes for the pipeline (a smaller window_length \
                 or a larger hop needs less)"
            ),
            Error::Internal => write!(f, "internal error in selfsense-ffi: please report it"),
        }
    }
}

/// Run `f`, catching a panic where unwinding exists (hosts): `None` if it panicked. On bare
/// metal a panic aborts (the `runtime` feature's handler, or the binary's own).
#[cfg(not(target_os = "none"))]
fn guard<R>(f: impl FnOnce() -> R) -> Option<R> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).ok()
}

/// Run `f` (bare metal: a panic aborts).
#[cfg(target_os = "none")]
fn guard<R>(f: impl FnOnce() -> R) -> Option<R> {
    Some(f())
}

/// The pipeline behind an `ss_pipeline *` handle.
pub struct SsPipeline {
    pipe: Pipeline,
    /// The last failing call's error on this handle (`None` after a success).
    error: Option<Error>,
}

impl SsConfig {
    /// The defaults of [`ss_config_default`].
    fn defaults(fs: f64, f: f64, window_length: u32) -> Self {
        let (c, s) = (Circuit::SEED, Supply::SEED);
        SsConfig {
            fs,
            f,
            window_length,
            hop: window_length,
            algorithm: SS_ALGORITHM_IQ,
            window: SS_WINDOW_RECT,
            window_beta: 0.0,
            circuit: SsCircuit {
                rm: c.rm,
                ct: c.ct,
                rs: c.rs,
                rp: c.rp,
            },
            supply: SsSupply {
                rps: s.rps,
                rpp: s.rpp,
                cf: s.cf,
                r_source: s.r_source,
            },
            method: SS_METHOD_PHASOR_RS,
            has_pid: 0,
            filter_cutoff: 0.0,
            kp: 0.0,
            ki: 0.0,
            kd: 0.0,
            out_min: f64::NEG_INFINITY,
            out_max: f64::INFINITY,
            setpoint: f64::NAN,
        }
    }

    /// The core's configuration (option values mapped; ranges are the core's to check).
    fn to_core(self) -> Result<PipelineConfig, Error> {
        let algorithm = match self.algorithm {
            SS_ALGORITHM_IQ => "iq",
            SS_ALGORITHM_GOERTZEL => "goertzel",
            SS_ALGORITHM_IQ_F32 => "iq_f32",
            SS_ALGORITHM_IQ_Q15 => "iq_q15",
            value => {
                return Err(Error::NotAnOption {
                    name: "algorithm",
                    value,
                    allowed: "SS_ALGORITHM_IQ (0), SS_ALGORITHM_GOERTZEL (1), \
                              SS_ALGORITHM_IQ_F32 (2), SS_ALGORITHM_IQ_Q15 (3)",
                })
            }
        };
        let algorithm = algorithm
            .parse::<Algorithm>()
            .map_err(|why| Error::Unsupported {
                requested: algorithm,
                why,
            })?;
        let window = match self.window {
            SS_WINDOW_RECT => WindowKind::Rectangular,
            SS_WINDOW_HANN => WindowKind::Hann,
            SS_WINDOW_HAMMING => WindowKind::Hamming,
            SS_WINDOW_BLACKMAN => WindowKind::Blackman,
            SS_WINDOW_BLACKMAN_HARRIS => WindowKind::BlackmanHarris,
            SS_WINDOW_FLATTOP => WindowKind::FlatTop,
            SS_WINDOW_KAISER => WindowKind::Kaiser(self.window_beta),
            value => {
                return Err(Error::NotAnOption {
                    name: "window",
                    value,
                    allowed: "SS_WINDOW_RECT (0) ... SS_WINDOW_KAISER (6)",
                })
            }
        };
        let method = match self.method {
            SS_METHOD_PHASOR_RS => Method::Phasor(Unknown::Rs),
            SS_METHOD_PHASOR_RP => Method::Phasor(Unknown::Rp),
            SS_METHOD_A1_EXACT => Method::A1Exact,
            SS_METHOD_A1 => Method::A1,
            SS_METHOD_A1_PRINTED => Method::A1Printed,
            value => {
                return Err(Error::NotAnOption {
                    name: "method",
                    value,
                    allowed: "SS_METHOD_PHASOR_RS (0) ... SS_METHOD_A1_PRINTED (4)",
                })
            }
        };
        let (window_len, hop) = (self.window_length as usize, self.hop as usize);
        let pid = (self.has_pid != 0).then(|| PidConfig {
            out_min: self.out_min,
            out_max: self.out_max,
            // the pipeline's update period, computed as the pipeline computes it
            ..PidConfig::new(self.kp, self.ki, self.kd, hop as f64 / self.fs)
        });
        let (c, s) = (self.circuit, self.supply);
        Ok(PipelineConfig {
            detector: DetectorConfig {
                f: self.f,
                fs: self.fs,
                window_len,
                hop,
                channels: 2,
                algorithm,
                window,
            },
            chain_vnet: None,
            chain_vm: None,
            circuit: Circuit {
                rm: c.rm,
                ct: c.ct,
                rs: c.rs,
                rp: c.rp,
            },
            supply: Supply {
                rps: s.rps,
                rpp: s.rpp,
                cf: s.cf,
                r_source: s.r_source,
            },
            method,
            calibration: None,
            filter_cutoff: (self.filter_cutoff > 0.0).then_some(self.filter_cutoff),
            pid,
            extra_tones: Vec::new(),
        })
    }
}

/// Bytes the core's detector allocates for `d`, estimated from above: the I/Q tables (two
/// channels, `4 N` doubles) with the window weights alive while they are built (`N`), and
/// the per-window accumulators with their rollback copy (`16` doubles per concurrent
/// window). `None` when the count overflows `usize`.
fn estimated_bytes(d: &DetectorConfig) -> Option<usize> {
    let tables = d.window_len.checked_mul(5 * 8)?;
    let slots = d.window_len.div_ceil(d.hop);
    tables.checked_add(slots.checked_mul(16 * 8)?)
}

/// Allocate (and free) the pipeline's estimated size once before building it: where the
/// heap is too small this returns [`Error::Alloc`] instead of the core's allocation
/// failure, which aborts.
fn probe(d: &DetectorConfig) -> Result<(), Error> {
    let bytes = estimated_bytes(d).ok_or(Error::Alloc { bytes: usize::MAX })?;
    let layout = Layout::from_size_align(bytes.max(1), 8).map_err(|_| Error::Alloc { bytes })?;
    // SAFETY: a non-zero-size layout; the block is freed with the same layout
    unsafe {
        // black_box: the optimiser may otherwise drop an allocation nothing uses (and
        // assume it succeeded)
        let p = core::hint::black_box(raw_alloc(layout));
        if p.is_null() {
            return Err(Error::Alloc { bytes });
        }
        raw_dealloc(p, layout);
    }
    Ok(())
}

/// Validate `cfg`, build its pipeline and put it in a new heap handle.
fn build(cfg: &SsConfig) -> Result<*mut SsPipeline, Error> {
    let core = cfg.to_core()?;
    core.detector.validate().map_err(Error::Config)?;
    probe(&core.detector)?;
    let mut pipe = Pipeline::new(&core).map_err(Error::Config)?;
    pipe.set_setpoint(cfg.setpoint);
    let layout = Layout::new::<SsPipeline>();
    // SAFETY: SsPipeline is not zero-sized; the handle is released by `ss_pipeline_free`
    // as a Box, which owns exactly this layout from the global allocator
    let h = unsafe { raw_alloc(layout) }.cast::<SsPipeline>();
    if h.is_null() {
        return Err(Error::Alloc {
            bytes: layout.size(),
        });
    }
    // SAFETY: `h` is valid for writes and aligned (fresh allocation of its layout)
    unsafe { h.write(SsPipeline { pipe, error: None }) };
    Ok(h)
}

/// The version of the ABI this library implements (compare with the header's
/// `SS_ABI_VERSION`).
#[no_mangle]
pub extern "C" fn ss_abi_version() -> u32 {
    SS_ABI_VERSION
}

/// Fill `*cfg` with the defaults: `hop = window_length`, I/Q demodulation, rectangular
/// window, the seed board's circuit and supply, the phasor solve for Ca and Rs, no filter,
/// no controller (gains 0, limits ±∞), setpoint NaN. A NULL `cfg` is ignored.
///
/// # Safety
/// `cfg` is NULL or points to writable memory for one `ss_config`.
#[no_mangle]
pub unsafe extern "C" fn ss_config_default(
    cfg: *mut SsConfig,
    fs: f64,
    f: f64,
    window_length: u32,
) {
    if !cfg.is_null() && cfg.is_aligned() {
        // SAFETY: non-null and aligned; writable by the caller's contract
        unsafe { cfg.write(SsConfig::defaults(fs, f, window_length)) };
    }
}

/// Build a pipeline from `*cfg` into `*out` (NULL on failure). On failure the message,
/// naming the parameter at fault, goes to `msg` (`msg_len` bytes, NUL-terminated, cut to
/// fit; `msg` may be NULL); on success `msg` gets the empty string.
///
/// Returns [`SS_OK`], [`SS_ERR_NULL`], [`SS_ERR_CONFIG`], [`SS_ERR_UNSUPPORTED`],
/// [`SS_ERR_ALLOC`], [`SS_ERR_INPUT`] (a misaligned `cfg` or `out`) or [`SS_ERR_INTERNAL`].
///
/// # Safety
/// `cfg` is NULL or points to a readable `ss_config`; `out` is NULL or writable for one
/// pointer; `msg` is NULL or writable for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn ss_pipeline_new(
    cfg: *const SsConfig,
    out: *mut *mut SsPipeline,
    msg: *mut c_char,
    msg_len: usize,
) -> c_int {
    let r = guard(|| {
        if out.is_null() {
            return Err(Error::Null("out"));
        }
        if !out.is_aligned() {
            return Err(Error::Misaligned {
                name: "out",
                align: align_of::<*mut SsPipeline>(),
            });
        }
        // SAFETY: non-null, aligned, writable by the caller's contract
        unsafe { out.write(core::ptr::null_mut()) };
        if cfg.is_null() {
            return Err(Error::Null("cfg"));
        }
        if !cfg.is_aligned() {
            return Err(Error::Misaligned {
                name: "cfg",
                align: align_of::<SsConfig>(),
            });
        }
        // SAFETY: non-null, aligned, readable by the caller's contract; every bit pattern
        // is a valid SsConfig (integers and floats only)
        let c = unsafe { cfg.read() };
        let h = build(&c)?;
        // SAFETY: as above
        unsafe { out.write(h) };
        Ok(())
    })
    .unwrap_or(Err(Error::Internal));
    let e = r.err();
    // SAFETY: the caller's contract on `msg`
    unsafe { message::write_c(e.as_ref().map(|e| e as &dyn fmt::Display), msg, msg_len) };
    e.map_or(SS_OK, |e| e.status())
}

/// Free a pipeline (NULL is ignored).
///
/// # Safety
/// `p` is NULL or a handle from [`ss_pipeline_new`] not freed yet; it is invalid after.
#[no_mangle]
pub unsafe extern "C" fn ss_pipeline_free(p: *mut SsPipeline) {
    if !p.is_null() {
        // SAFETY: the handle was allocated as a Box's layout in `build` (caller's contract)
        let _ = guard(|| drop(unsafe { Box::from_raw(p) }));
    }
}

/// The windows the pipeline checks and runs for one block ([`ss_pipeline_process_i16`]).
///
/// # Safety
/// As [`ss_pipeline_process_i16`]; `written` is non-null, aligned and writable.
unsafe fn process(
    pipe: &mut Pipeline,
    codes: *const i16,
    pairs: usize,
    out: *mut SsRecord,
    capacity: usize,
) -> Result<usize, Error> {
    if pairs > 0 && codes.is_null() {
        return Err(Error::Null("codes"));
    }
    if capacity > 0 && out.is_null() {
        return Err(Error::Null("out"));
    }
    if pairs > isize::MAX as usize / (2 * size_of::<i16>()) {
        return Err(Error::TooLarge {
            name: "pairs",
            value: pairs,
        });
    }
    if capacity > isize::MAX as usize / size_of::<SsRecord>() {
        return Err(Error::TooLarge {
            name: "capacity",
            value: capacity,
        });
    }
    if pairs > 0 && !codes.is_aligned() {
        return Err(Error::Misaligned {
            name: "codes",
            align: align_of::<i16>(),
        });
    }
    if capacity > 0 && !out.is_aligned() {
        return Err(Error::Misaligned {
            name: "out",
            align: align_of::<SsRecord>(),
        });
    }
    let needed = pipe.windows_for(pairs);
    if needed > capacity {
        return Err(Error::Capacity { needed, capacity });
    }
    // only the records this block writes are borrowed
    let (c0, c1) = (
        codes as usize,
        codes as usize + pairs * 2 * size_of::<i16>(),
    );
    let (o0, o1) = (out as usize, out as usize + needed * size_of::<SsRecord>());
    if pairs > 0 && needed > 0 && c0 < o1 && o0 < c1 {
        return Err(Error::Overlap);
    }
    let x: &[i16] = if pairs == 0 {
        &[]
    } else {
        // SAFETY: non-null, aligned, `2 pairs` readable values (caller's contract), the
        // size checked against isize::MAX above
        unsafe { core::slice::from_raw_parts(codes, 2 * pairs) }
    };
    let records: &mut [SsRecord] = if needed == 0 {
        &mut []
    } else {
        // SAFETY: non-null, aligned, `needed <= capacity` writable records not overlapping
        // `x`; every bit pattern is a valid record (floats only)
        unsafe { core::slice::from_raw_parts_mut(out, needed) }
    };
    let frames = Frames::interleaved(x, 2).map_err(Error::Input)?;
    pipe.process(&frames, records).map_err(Error::Input)
}

/// Feed `pairs` interleaved (Vnet, Vm) ADC code pairs (`codes[2k]` Vnet, `codes[2k + 1]`
/// Vm) to the pipeline; every window the block completes runs the whole chain and its
/// record goes to `out[i]`. `*written` gets the number of records (0 on failure).
///
/// `capacity` is the room in `out`, in records; when it is below
/// [`ss_pipeline_outputs_for`]`(p, pairs)` nothing is processed and [`SS_ERR_CAPACITY`]
/// returns. Any failure leaves the pipeline as it was before the call (`out` may have been
/// written in part); [`ss_pipeline_last_error`] says why.
///
/// Returns [`SS_OK`], [`SS_ERR_NULL`], [`SS_ERR_CAPACITY`], [`SS_ERR_INPUT`] or
/// [`SS_ERR_INTERNAL`].
///
/// # Safety
/// `p` is NULL or a live handle; `codes` is NULL or readable for `2 pairs` values (NULL
/// only with `pairs == 0`); `out` is NULL or writable for `capacity` records (NULL only
/// with `capacity == 0`); `written` is NULL or writable. No other thread uses `p` during
/// the call.
#[no_mangle]
pub unsafe extern "C" fn ss_pipeline_process_i16(
    p: *mut SsPipeline,
    codes: *const i16,
    pairs: usize,
    out: *mut SsRecord,
    capacity: usize,
    written: *mut usize,
) -> c_int {
    if p.is_null() {
        if !written.is_null() && written.is_aligned() {
            // SAFETY: non-null, aligned, writable (caller's contract)
            unsafe { written.write(0) };
        }
        return SS_ERR_NULL;
    }
    // SAFETY: a live handle (caller's contract), used by this call only
    let h = unsafe { &mut *p };
    let r = if written.is_null() {
        Err(Error::Null("written"))
    } else if !written.is_aligned() {
        Err(Error::Misaligned {
            name: "written",
            align: align_of::<usize>(),
        })
    } else {
        // SAFETY: non-null, aligned, writable (caller's contract)
        unsafe { written.write(0) };
        // SAFETY: the caller's contract on the buffers
        guard(|| unsafe { process(&mut h.pipe, codes, pairs, out, capacity) })
            .unwrap_or(Err(Error::Internal))
    };
    match r {
        Ok(m) => {
            h.error = None;
            // SAFETY: checked above (the Ok path has a valid `written`)
            unsafe { written.write(m) };
            SS_OK
        }
        Err(e) => {
            h.error = Some(e);
            e.status()
        }
    }
}

/// The number of records feeding `pairs` more code pairs completes (the capacity
/// [`ss_pipeline_process_i16`] needs); 0 for a NULL `p`.
///
/// # Safety
/// `p` is NULL or a live handle.
#[no_mangle]
pub unsafe extern "C" fn ss_pipeline_outputs_for(p: *const SsPipeline, pairs: usize) -> usize {
    // SAFETY: a live handle (caller's contract)
    match unsafe { p.as_ref() } {
        Some(h) => h.pipe.windows_for(pairs),
        None => 0,
    }
}

/// Set the reference the controller tracks, F (NaN: the controller holds its command).
/// Returns [`SS_OK`] or [`SS_ERR_NULL`].
///
/// # Safety
/// `p` is NULL or a live handle not in use by another thread.
#[no_mangle]
pub unsafe extern "C" fn ss_pipeline_set_setpoint(p: *mut SsPipeline, setpoint: f64) -> c_int {
    // SAFETY: a live handle (caller's contract)
    match unsafe { p.as_mut() } {
        Some(h) => {
            h.pipe.set_setpoint(setpoint);
            SS_OK
        }
        None => SS_ERR_NULL,
    }
}

/// Copy the last window's record to `*out` (before any window: NaN Ca and command).
/// Returns [`SS_OK`] or [`SS_ERR_NULL`] ([`SS_ERR_INPUT`] for a misaligned `out`).
///
/// # Safety
/// `p` is NULL or a live handle; `out` is NULL or writable for one record.
#[no_mangle]
pub unsafe extern "C" fn ss_pipeline_last(p: *const SsPipeline, out: *mut SsRecord) -> c_int {
    // SAFETY: a live handle (caller's contract)
    let Some(h) = (unsafe { p.as_ref() }) else {
        return SS_ERR_NULL;
    };
    if out.is_null() {
        return SS_ERR_NULL;
    }
    if !out.is_aligned() {
        return SS_ERR_INPUT;
    }
    // SAFETY: non-null, aligned, writable (caller's contract)
    unsafe { out.write(*h.pipe.last()) };
    SS_OK
}

/// Forget the stream and the loop state (the next code pair is sample 0 again; the
/// setpoint is kept). Returns [`SS_OK`] or [`SS_ERR_NULL`].
///
/// # Safety
/// `p` is NULL or a live handle not in use by another thread.
#[no_mangle]
pub unsafe extern "C" fn ss_pipeline_reset(p: *mut SsPipeline) -> c_int {
    // SAFETY: a live handle (caller's contract)
    match unsafe { p.as_mut() } {
        Some(h) => {
            h.pipe.reset();
            h.error = None;
            SS_OK
        }
        None => SS_ERR_NULL,
    }
}

/// The message of the last failing call on `p` (the empty string after a success), naming
/// the parameter at fault: written to `buf` (`len` bytes, NUL-terminated, cut to fit; `buf`
/// may be NULL with `len == 0`). Returns the full message's length in bytes, as
/// `snprintf` does (a result `>= len` means it was cut); 0 for a NULL `p`.
///
/// # Safety
/// `p` is NULL or a live handle; `buf` is NULL or writable for `len` bytes.
#[no_mangle]
pub unsafe extern "C" fn ss_pipeline_last_error(
    p: *const SsPipeline,
    buf: *mut c_char,
    len: usize,
) -> usize {
    // SAFETY: a live handle (caller's contract)
    let e = unsafe { p.as_ref() }.and_then(|h| h.error);
    // SAFETY: the caller's contract on `buf`
    unsafe { message::write_c(e.as_ref().map(|e| e as &dyn fmt::Display), buf, len) }
}

/// A static, NUL-terminated description of a status code ("unknown status" for codes the
/// ABI does not define). Never NULL.
#[no_mangle]
pub extern "C" fn ss_status_message(status: c_int) -> *const c_char {
    let s: &'static core::ffi::CStr = match status {
        SS_OK => c"ok",
        SS_ERR_NULL => c"a required pointer argument is NULL",
        SS_ERR_CONFIG => c"invalid configuration value (the message names it)",
        SS_ERR_CAPACITY => {
            c"the record buffer is too small for the windows the block completes (ss_pipeline_outputs_for)"
        }
        SS_ERR_INPUT => {
            c"bad input: misaligned, oversized or overlapping buffers, or samples the demodulator rejects"
        }
        SS_ERR_ALLOC => c"memory allocation failed",
        SS_ERR_UNSUPPORTED => c"option not available in this build of selfsense-core",
        SS_ERR_INTERNAL => c"internal error (please report it)",
        _ => c"unknown status",
    };
    s.as_ptr()
}

#[cfg(test)]
mod tests;
