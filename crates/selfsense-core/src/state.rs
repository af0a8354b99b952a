//! Checkpoints: the saved state of every streaming object, and its restore.
//!
//! This module holds what every checkpoint shares: the byte envelope (magic, version,
//! kind, sections, checksum), its reader and writer, the configuration [`Fingerprint`]
//! and the [`Checkpoint`] / [`Resumable`] traits. Each component's state struct and its
//! byte form live beside the component and are named here.
//!
//! Each streaming object has a plain-data state struct and a pair of methods,
//! `state()` (take a snapshot) and `restore(&State)` (resume from one):
//!
//! | object | state | holds |
//! |---|---|---|
//! | [`PhaseDetector`](crate::demod::PhaseDetector) | [`DetectorState`] | sample and window counters, every window accumulator (`[re, im]` or Goertzel `[s1, s2]`) |
//! | [`Pid`](crate::control::Pid) | [`PidState`] | integral, filtered derivative, previous error, last output, mode |
//! | [`LowPass1`](crate::control::LowPass1) | [`LowPass1State`] | output, primed flag |
//! | [`Biquad`](crate::control::Biquad) | [`BiquadState`] | the two delay registers |
//! | [`Pipeline`](crate::pipeline::Pipeline) | [`PipelineState`] | one detector state per tone, filter, controller, setpoint, last record |
//!
//! Restoring a snapshot into an object of the same configuration and feeding it the rest
//! of a stream gives results bit-identical to an uninterrupted run. The configuration
//! itself is not saved: the object is rebuilt from it (the process that resumes knows its
//! configuration) and the state carries a 64-bit fingerprint of it (FNV-1a over the bit
//! patterns of every parameter and derived table, [`Fingerprint::finish`]). `restore` refuses,
//! with [`CoreError::InvalidState`] and without changing anything, a state of a different
//! configuration, one with non-finite values where the object keeps finite ones, or
//! counters that are inconsistent with each other; it never panics.
//!
//! # Byte format (`alloc`)
//!
//! [`to_bytes`](Checkpoint::to_bytes) / [`from_bytes`](Checkpoint::from_bytes) write and
//! read a versioned flat representation, all little-endian:
//!
//! ```text
//! magic "SSCK" | version u16 | kind u8 | 0 u8 | payload ... | FNV-1a-64 of all before, u64
//! ```
//!
//! A payload is a sequence of sections `tag u8 | length u32 | body`, so a later version
//! can add a component (a new tag) without changing the existing ones; a reader refuses a
//! tag it does not know (the state would resume incompletely), a missing section, a
//! version newer than [`STATE_VERSION`], a wrong kind and a checksum mismatch. Bodies are
//! sequences of `u64`/`f64` words (`f64` as its IEEE bits, so NaN payloads and signed
//! zeros survive).
use crate::error::{CoreError, Result};
#[cfg(feature = "alloc")]
use alloc::vec::Vec;

// Each component's state and its byte form live beside the component; the paths here are
// the public ones.
pub use crate::control::checkpoint::{BiquadState, LowPass1State, PidState};
#[cfg(feature = "alloc")]
pub use crate::demod::checkpoint::DetectorState;
#[cfg(feature = "alloc")]
pub use crate::pipeline::checkpoint::PipelineState;

/// Format version written by this build (and the newest it reads).
pub const STATE_VERSION: u16 = 1;

/// Leading bytes of every checkpoint.
pub const MAGIC: [u8; 4] = *b"SSCK";

pub(crate) fn invalid(reason: &'static str) -> CoreError {
    CoreError::InvalidState {
        name: "state",
        reason,
    }
}

/// FNV-1a, 64 bits: the checkpoint checksum (over bytes) and, word by word with a final
/// mix, the configuration fingerprint.
#[derive(Debug, Clone, Copy)]
pub struct Fingerprint(u64);

impl Default for Fingerprint {
    fn default() -> Self {
        Self::new()
    }
}

impl Fingerprint {
    /// The empty hash.
    pub const fn new() -> Self {
        Fingerprint(0xcbf2_9ce4_8422_2325)
    }

    /// Mix in bytes.
    pub fn bytes(mut self, b: &[u8]) -> Self {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
        self
    }

    /// Mix in an integer (one word at a time: fingerprints hash whole tables).
    pub fn u64(mut self, v: u64) -> Self {
        self.0 ^= v;
        self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        self
    }

    /// Mix in a float by its bit pattern.
    pub fn f64(self, v: f64) -> Self {
        self.u64(v.to_bits())
    }

    /// Mix in floats.
    pub fn f64s(self, v: &[f64]) -> Self {
        v.iter().fold(self, |h, &x| h.f64(x))
    }

    /// Mix in a tag naming what follows (keeps adjacent fields from aliasing).
    pub fn tag(self, t: &str) -> Self {
        self.bytes(t.as_bytes()).u64(t.len() as u64)
    }

    /// The hash value (bytes: FNV-1a; words: finished with the splitmix64 mixer, so a
    /// change in any bit of any word moves every bit of the value).
    pub fn value(self) -> u64 {
        self.0
    }

    /// The fingerprint value: [`Fingerprint::value`] through the splitmix64 finaliser.
    pub fn finish(self) -> u64 {
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}

/// Check that a value the object keeps finite is finite.
pub(crate) fn finite(v: f64, reason: &'static str) -> Result<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(invalid(reason))
    }
}

/// Kinds of checkpoint, the byte after the version.
#[cfg(feature = "alloc")]
pub(crate) mod kind {
    pub const DETECTOR: u8 = 1;
    pub const PID: u8 = 2;
    pub const LOWPASS1: u8 = 3;
    pub const BIQUAD: u8 = 4;
    pub const PIPELINE: u8 = 5;
}

/// Section tags.
#[cfg(feature = "alloc")]
pub(crate) mod tag {
    /// The object's own fields (every kind has exactly one).
    pub const BODY: u8 = 1;
    /// A nested checkpoint of a component (pipeline: detectors, filter, controller).
    pub const DETECTOR: u8 = 2;
    pub const FILTER: u8 = 3;
    pub const PID: u8 = 4;
    /// The health monitor's state (pipeline).
    pub const HEALTH: u8 = 5;
}

/// Writes sections of words.
#[cfg(feature = "alloc")]
pub(crate) struct Writer {
    buf: Vec<u8>,
    open: usize,
}

#[cfg(feature = "alloc")]
impl Writer {
    pub(crate) fn new(kind: u8) -> Self {
        let mut buf = Vec::with_capacity(128);
        buf.extend_from_slice(&MAGIC);
        buf.extend_from_slice(&STATE_VERSION.to_le_bytes());
        buf.push(kind);
        buf.push(0);
        Writer { buf, open: 0 }
    }

    pub(crate) fn begin(&mut self, tag: u8) {
        self.buf.push(tag);
        self.open = self.buf.len();
        self.buf.extend_from_slice(&[0; 4]);
    }

    pub(crate) fn end(&mut self) {
        let len = (self.buf.len() - self.open - 4) as u32;
        self.buf[self.open..self.open + 4].copy_from_slice(&len.to_le_bytes());
    }

    pub(crate) fn section(&mut self, tag: u8, body: &[u8]) {
        self.begin(tag);
        self.buf.extend_from_slice(body);
        self.end();
    }

    pub(crate) fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub(crate) fn f64(&mut self, v: f64) {
        self.u64(v.to_bits())
    }

    pub(crate) fn finish(mut self) -> Vec<u8> {
        let sum = Fingerprint::new().bytes(&self.buf).value();
        self.u64(sum);
        self.buf
    }
}

/// Reads words from a section body.
#[cfg(feature = "alloc")]
pub(crate) struct Words<'a>(pub(crate) &'a [u8]);

#[cfg(feature = "alloc")]
impl Words<'_> {
    pub(crate) fn u64(&mut self) -> Result<u64> {
        let Some((w, rest)) = self.0.split_first_chunk::<8>() else {
            return Err(invalid("a section is shorter than its contents"));
        };
        self.0 = rest;
        Ok(u64::from_le_bytes(*w))
    }

    pub(crate) fn f64(&mut self) -> Result<f64> {
        self.u64().map(f64::from_bits)
    }

    pub(crate) fn flag(&mut self) -> Result<bool> {
        match self.u64()? {
            0 => Ok(false),
            1 => Ok(true),
            _ => Err(invalid("a flag is neither 0 nor 1")),
        }
    }

    pub(crate) fn done(&self) -> Result<()> {
        if self.0.is_empty() {
            Ok(())
        } else {
            Err(invalid("a section is longer than its contents"))
        }
    }
}

/// Split a checkpoint into its sections after checking magic, version, kind and checksum.
#[cfg(feature = "alloc")]
pub(crate) fn sections(b: &[u8], want: u8) -> Result<Vec<(u8, &[u8])>> {
    if b.len() < 16 || b[..4] != MAGIC {
        return Err(invalid("not a selfsense checkpoint (no 'SSCK' header)"));
    }
    let (body, sum) = b.split_at(b.len() - 8);
    let mut s8 = [0u8; 8];
    s8.copy_from_slice(sum);
    if Fingerprint::new().bytes(body).value() != u64::from_le_bytes(s8) {
        return Err(invalid("corrupted (checksum mismatch)"));
    }
    let version = u16::from_le_bytes([b[4], b[5]]);
    if version == 0 || version > STATE_VERSION {
        return Err(invalid(
            "format version not readable by this build (written by a newer selfsense?)",
        ));
    }
    if b[6] != want {
        return Err(invalid("it holds the state of another kind of object"));
    }
    let mut rest = &body[8..];
    let mut out = Vec::new();
    while !rest.is_empty() {
        if rest.len() < 5 {
            return Err(invalid("truncated section header"));
        }
        let t = rest[0];
        let len = u32::from_le_bytes([rest[1], rest[2], rest[3], rest[4]]) as usize;
        let Some(sec) = rest.get(5..5 + len) else {
            return Err(invalid("truncated section"));
        };
        if !(tag::BODY..=tag::HEALTH).contains(&t) {
            return Err(invalid(
                "unknown section (written by a newer selfsense? it would resume incompletely)",
            ));
        }
        out.push((t, sec));
        rest = &rest[5 + len..];
    }
    Ok(out)
}

/// The one section with tag `t`.
#[cfg(feature = "alloc")]
pub(crate) fn one<'a>(secs: &[(u8, &'a [u8])], t: u8) -> Result<Option<&'a [u8]>> {
    let mut it = secs.iter().filter(|(k, _)| *k == t);
    let first = it.next().map(|(_, s)| *s);
    if it.next().is_some() {
        return Err(invalid("a section appears twice"));
    }
    Ok(first)
}

/// A state that has a byte form.
#[cfg(feature = "alloc")]
pub trait Checkpoint: Sized {
    /// Write the state as a checkpoint.
    fn to_bytes(&self) -> Vec<u8>;
    /// Read a checkpoint written by [`Checkpoint::to_bytes`] (of this or an older format
    /// version); the checks are described in the [module docs](self).
    fn from_bytes(b: &[u8]) -> Result<Self>;
}

/// A streaming object whose state can be saved and resumed: the generic form of the
/// `state()` / `restore()` methods of the detector, the controller, the filters and the
/// pipeline (for code that handles any of them, e.g. the Python binding).
#[cfg(feature = "alloc")]
pub trait Resumable {
    /// The object's state.
    type State: Checkpoint;
    /// The state now (the object's `state()`).
    fn save(&self) -> Self::State;
    /// Resume from `s` (the object's `restore()`): checked first, unchanged on error.
    fn resume(&mut self, s: &Self::State) -> Result<()>;
}

/// [`Resumable`] for objects whose `state()` / `restore()` methods it forwards to.
macro_rules! resumable {
    ($($t:ty => $s:ty),* $(,)?) => {$(
        #[cfg(feature = "alloc")]
        impl $crate::state::Resumable for $t {
            type State = $s;
            fn save(&self) -> $s {
                <$t>::state(self)
            }
            fn resume(&mut self, s: &$s) -> $crate::error::Result<()> {
                <$t>::restore(self, s)
            }
        }
    )*};
}
pub(crate) use resumable;

/// A checkpoint of kind `k` with one section, the body `put` writes.
#[cfg(feature = "alloc")]
pub(crate) fn write_single(k: u8, put: impl FnOnce(&mut Writer)) -> Vec<u8> {
    let mut w = Writer::new(k);
    w.begin(tag::BODY);
    put(&mut w);
    w.end();
    w.finish()
}

/// Read a single-section checkpoint of kind `k`: its body by `get`, which must use all
/// of it.
#[cfg(feature = "alloc")]
pub(crate) fn read_single<T>(
    b: &[u8],
    k: u8,
    get: impl FnOnce(&mut Words<'_>) -> Result<T>,
) -> Result<T> {
    let secs = sections(b, k)?;
    if secs.len() != 1 {
        return Err(invalid("unexpected sections for this kind of object"));
    }
    let mut r = Words(one(&secs, tag::BODY)?.ok_or(invalid("missing the body section"))?);
    let s = get(&mut r)?;
    r.done()?;
    Ok(s)
}

#[cfg(all(test, feature = "alloc"))]
mod tests {
    use super::*;
    use crate::control::PidOutput;

    fn det() -> DetectorState {
        DetectorState {
            fingerprint: 7,
            samples_seen: 1234,
            windows_emitted: 3,
            accumulators: alloc::vec![[1.5, -0.0], [f64::MIN_POSITIVE, 3.0]],
        }
    }

    #[test]
    fn round_trips_are_exact() {
        let d = det();
        assert_eq!(DetectorState::from_bytes(&d.to_bytes()).unwrap(), d);
        let p = PidState {
            fingerprint: 9,
            integral: 0.25,
            deriv: -1e-300,
            prev_ed: 3.0,
            primed: true,
            last: PidOutput {
                u: 1.0,
                p: 2.0,
                i: 3.0,
                d: 4.0,
                ff: 5.0,
                flags: 17,
            },
            has_output: true,
            manual: Some(0.5),
        };
        assert_eq!(PidState::from_bytes(&p.to_bytes()).unwrap(), p);
        let l = LowPass1State {
            fingerprint: 1,
            y: 2.0,
            primed: true,
        };
        assert_eq!(LowPass1State::from_bytes(&l.to_bytes()).unwrap(), l);
        let q = BiquadState {
            fingerprint: 2,
            s: [1.0, -2.0],
        };
        assert_eq!(BiquadState::from_bytes(&q.to_bytes()).unwrap(), q);
    }

    #[test]
    fn every_damaged_byte_is_refused() {
        let b = det().to_bytes();
        for i in 0..b.len() {
            for bit in [0x01u8, 0x80] {
                let mut c = b.clone();
                c[i] ^= bit;
                let e = DetectorState::from_bytes(&c).unwrap_err();
                assert_eq!(e.parameter(), "state", "byte {i}");
            }
        }
        for n in 0..b.len() {
            assert!(DetectorState::from_bytes(&b[..n]).is_err(), "prefix {n}");
        }
        let mut longer = b.clone();
        longer.push(0);
        assert!(DetectorState::from_bytes(&longer).is_err());
    }

    /// Re-sign a hand-edited checkpoint (to reach the checks behind the checksum).
    fn resign(mut b: Vec<u8>) -> Vec<u8> {
        let n = b.len() - 8;
        let sum = Fingerprint::new().bytes(&b[..n]).value();
        b[n..].copy_from_slice(&sum.to_le_bytes());
        b
    }

    #[test]
    fn version_kind_and_sections_are_checked() {
        let b = det().to_bytes();
        let msg = |b: &[u8]| match DetectorState::from_bytes(b).unwrap_err() {
            CoreError::InvalidState { reason, .. } => reason,
            e => panic!("{e:?}"),
        };
        let mut v = b.clone();
        v[4] = 2; // version 2
        assert!(msg(&resign(v)).contains("version"));
        let mut k = b.clone();
        k[6] = kind::PID;
        assert!(msg(&resign(k)).contains("another kind"));
        assert!(PidState::from_bytes(&b).is_err());
        let mut t = b.clone();
        t[8] = 99; // unknown section tag
        assert!(msg(&resign(t)).contains("unknown section"));
        assert!(msg(b"not a checkpoint at all").contains("SSCK"));
    }
}

/// Resume tests: a stream split at any point and resumed from a checkpoint in a fresh
/// object gives bit-identical outputs to the uninterrupted run.
#[cfg(all(test, feature = "alloc"))]
mod resume_tests;
