//! The detector's checkpoint: [`DetectorState`] and its byte form (the envelope is
//! [`crate::state`]'s).

use crate::error::Result;
use crate::state::{invalid, kind, read_single, write_single, Checkpoint};
use alloc::vec::Vec;

/// A [`PhaseDetector`](crate::demod::PhaseDetector)'s stream position and accumulators.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectorState {
    /// Fingerprint of the detector's configuration and tables.
    pub fingerprint: u64,
    /// Samples (frames) consumed so far.
    pub samples_seen: u64,
    /// Windows emitted so far.
    pub windows_emitted: u64,
    /// `slots × channels` accumulators, slot-major (`[re, im]` or `[s1, s2]`).
    pub accumulators: Vec<[f64; 2]>,
}

impl Checkpoint for DetectorState {
    fn to_bytes(&self) -> Vec<u8> {
        write_single(kind::DETECTOR, |w| {
            w.u64(self.fingerprint);
            w.u64(self.samples_seen);
            w.u64(self.windows_emitted);
            w.u64(self.accumulators.len() as u64);
            for a in &self.accumulators {
                w.f64(a[0]);
                w.f64(a[1]);
            }
        })
    }

    fn from_bytes(b: &[u8]) -> Result<Self> {
        read_single(b, kind::DETECTOR, |r| {
            let fingerprint = r.u64()?;
            let samples_seen = r.u64()?;
            let windows_emitted = r.u64()?;
            let n = r.u64()?;
            if n > (r.0.len() / 16) as u64 {
                return Err(invalid("accumulator count exceeds the section"));
            }
            let mut accumulators = Vec::with_capacity(n as usize);
            for _ in 0..n {
                accumulators.push([r.f64()?, r.f64()?]);
            }
            Ok(DetectorState {
                fingerprint,
                samples_seen,
                windows_emitted,
                accumulators,
            })
        })
    }
}

crate::state::resumable!(crate::demod::PhaseDetector => DetectorState);
