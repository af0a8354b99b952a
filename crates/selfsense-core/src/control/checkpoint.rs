//! The controller's and the filters' checkpoints: [`PidState`], [`LowPass1State`],
//! [`BiquadState`] and their byte forms (the envelope is [`crate::state`]'s).

use crate::control::PidOutput;
#[cfg(feature = "alloc")]
use crate::error::Result;
#[cfg(feature = "alloc")]
use crate::state::{invalid, kind, read_single, write_single, Checkpoint, Words, Writer};
#[cfg(feature = "alloc")]
use alloc::vec::Vec;

/// A [`Pid`](crate::control::Pid)'s state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidState {
    /// Fingerprint of the controller's configuration.
    pub fingerprint: u64,
    /// Integral term, output units.
    pub integral: f64,
    /// Filtered derivative term, output units.
    pub deriv: f64,
    /// Previous derivative error `c·r − y`.
    pub prev_ed: f64,
    /// Whether the derivative has been primed (a step has run since the reset).
    pub primed: bool,
    /// The last step's output.
    pub last: PidOutput,
    /// Whether a step has produced an output (slew limiting starts from it).
    pub has_output: bool,
    /// Manual-mode output (`None`: automatic).
    pub manual: Option<f64>,
}

/// A [`LowPass1`](crate::control::LowPass1)'s state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowPass1State {
    /// Fingerprint of the filter's cutoff and step.
    pub fingerprint: u64,
    /// Output.
    pub y: f64,
    /// Whether the output has been initialised.
    pub primed: bool,
}

/// A [`Biquad`](crate::control::Biquad)'s state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BiquadState {
    /// Fingerprint of the coefficients.
    pub fingerprint: u64,
    /// Transposed direct form II registers.
    pub s: [f64; 2],
}

#[cfg(feature = "alloc")]
fn put_pid(w: &mut Writer, s: &PidState) {
    w.u64(s.fingerprint);
    for v in [s.integral, s.deriv, s.prev_ed] {
        w.f64(v);
    }
    w.u64(s.primed as u64);
    let o = s.last;
    for v in [o.u, o.p, o.i, o.d, o.ff] {
        w.f64(v);
    }
    w.u64(o.flags as u64);
    w.u64(s.has_output as u64);
    w.u64(s.manual.is_some() as u64);
    w.f64(s.manual.unwrap_or(0.0));
}

#[cfg(feature = "alloc")]
fn get_pid(r: &mut Words<'_>) -> Result<PidState> {
    let fingerprint = r.u64()?;
    let (integral, deriv, prev_ed) = (r.f64()?, r.f64()?, r.f64()?);
    let primed = r.flag()?;
    let (u, p, i, d, ff) = (r.f64()?, r.f64()?, r.f64()?, r.f64()?, r.f64()?);
    let flags = u8::try_from(r.u64()?).map_err(|_| invalid("PID flags out of range"))?;
    let has_output = r.flag()?;
    let manual = r.flag()?;
    let um = r.f64()?;
    Ok(PidState {
        fingerprint,
        integral,
        deriv,
        prev_ed,
        primed,
        last: PidOutput {
            u,
            p,
            i,
            d,
            ff,
            flags,
        },
        has_output,
        manual: manual.then_some(um),
    })
}

#[cfg(feature = "alloc")]
impl Checkpoint for PidState {
    fn to_bytes(&self) -> Vec<u8> {
        write_single(kind::PID, |w| put_pid(w, self))
    }

    fn from_bytes(b: &[u8]) -> Result<Self> {
        read_single(b, kind::PID, get_pid)
    }
}

#[cfg(feature = "alloc")]
impl Checkpoint for LowPass1State {
    fn to_bytes(&self) -> Vec<u8> {
        write_single(kind::LOWPASS1, |w| {
            w.u64(self.fingerprint);
            w.f64(self.y);
            w.u64(self.primed as u64);
        })
    }

    fn from_bytes(b: &[u8]) -> Result<Self> {
        read_single(b, kind::LOWPASS1, |r| {
            Ok(LowPass1State {
                fingerprint: r.u64()?,
                y: r.f64()?,
                primed: r.flag()?,
            })
        })
    }
}

#[cfg(feature = "alloc")]
impl Checkpoint for BiquadState {
    fn to_bytes(&self) -> Vec<u8> {
        write_single(kind::BIQUAD, |w| {
            w.u64(self.fingerprint);
            w.f64(self.s[0]);
            w.f64(self.s[1]);
        })
    }

    fn from_bytes(b: &[u8]) -> Result<Self> {
        read_single(b, kind::BIQUAD, |r| {
            Ok(BiquadState {
                fingerprint: r.u64()?,
                s: [r.f64()?, r.f64()?],
            })
        })
    }
}

crate::state::resumable!(
    crate::control::Pid => PidState,
    crate::control::LowPass1 => LowPass1State,
    crate::control::Biquad => BiquadState,
);
