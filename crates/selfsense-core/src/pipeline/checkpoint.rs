//! The pipeline's checkpoint: [`PipelineState`] and its byte form, the detectors', the
//! filter's and the controller's checkpoints nested as sections (the envelope is
//! [`crate::state`]'s).

use crate::error::{CoreError, Result};
use crate::health::checkpoint::{put_health, read_health};
use crate::pipeline::WindowRecord;
use crate::state::{
    invalid, kind, one, sections, tag, Checkpoint, DetectorState, LowPass1State, PidState, Words,
    Writer,
};
use alloc::vec::Vec;

/// A [`Pipeline`](crate::pipeline::Pipeline)'s state: every component's, plus the loop's.
#[derive(Debug, Clone, PartialEq)]
pub struct PipelineState {
    /// Fingerprint of the whole configuration (detectors, chains, solvers, calibration,
    /// filter, controller).
    pub fingerprint: u64,
    /// One per sensing tone, tone 0 first.
    pub detectors: Vec<DetectorState>,
    /// The low-pass's, if the pipeline has one.
    pub filter: Option<LowPass1State>,
    /// The controller's, if the pipeline has one.
    pub pid: Option<PidState>,
    /// The setpoint (NaN: never set).
    pub setpoint: f64,
    /// The HV command set for pipelines without a controller, V (NaN: unknown).
    pub drive: f64,
    /// The health monitor's, if the pipeline has one.
    pub health: Option<crate::health::HealthState>,
    /// The last window's record (a report, restored as it was, NaNs included).
    pub last: WindowRecord,
}

impl Checkpoint for PipelineState {
    fn to_bytes(&self) -> Vec<u8> {
        let mut w = Writer::new(kind::PIPELINE);
        w.begin(tag::BODY);
        w.u64(self.fingerprint);
        w.u64(self.detectors.len() as u64);
        w.f64(self.setpoint);
        w.f64(self.drive);
        for v in self.last.to_array() {
            w.f64(v);
        }
        w.end();
        if let Some(h) = &self.health {
            w.begin(tag::HEALTH);
            put_health(&mut w, h);
            w.end();
        }
        for d in &self.detectors {
            w.section(tag::DETECTOR, &d.to_bytes());
        }
        if let Some(f) = &self.filter {
            w.section(tag::FILTER, &f.to_bytes());
        }
        if let Some(p) = &self.pid {
            w.section(tag::PID, &p.to_bytes());
        }
        w.finish()
    }

    fn from_bytes(b: &[u8]) -> Result<Self> {
        let secs = sections(b, kind::PIPELINE)?;
        let mut r = Words(one(&secs, tag::BODY)?.ok_or(invalid("missing the body section"))?);
        let fingerprint = r.u64()?;
        let tones = r.u64()?;
        let setpoint = r.f64()?;
        let drive = r.f64()?;
        let mut a = [0.0; WindowRecord::FIELDS.len()];
        for v in a.iter_mut() {
            *v = r.f64()?;
        }
        r.done()?;
        let detectors = secs
            .iter()
            .filter(|(t, _)| *t == tag::DETECTOR)
            .map(|(_, s)| DetectorState::from_bytes(s))
            .collect::<Result<Vec<_>>>()?;
        if detectors.len() as u64 != tones {
            return Err(invalid(
                "the number of detector sections differs from the tone count",
            ));
        }
        let filter = one(&secs, tag::FILTER)?
            .map(LowPass1State::from_bytes)
            .transpose()?;
        let pid = one(&secs, tag::PID)?
            .map(PidState::from_bytes)
            .transpose()?;
        let health = one(&secs, tag::HEALTH)?
            .map(|b| {
                let mut r = Words(b);
                let h = read_health(&mut r)?;
                r.done()?;
                Ok::<_, CoreError>(h)
            })
            .transpose()?;
        Ok(PipelineState {
            fingerprint,
            detectors,
            filter,
            pid,
            setpoint,
            drive,
            health,
            last: WindowRecord::from_array(a),
        })
    }
}

crate::state::resumable!(crate::pipeline::Pipeline => PipelineState);
