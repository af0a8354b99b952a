//! The monitor's state in a checkpoint: its words, in field order (the pipeline's
//! checkpoint holds them as a section).

use crate::error::Result;
use crate::state::{invalid, Words, Writer};

/// The health monitor's state as words, in field order.
pub(crate) fn put_health(w: &mut Writer, h: &crate::health::HealthState) {
    for v in h.min.iter().chain(&h.max).chain(&h.sum) {
        w.f64(*v);
    }
    for v in h.clipped {
        w.u64(v);
    }
    w.u64(h.n);
    for v in h.last_mean {
        w.f64(v);
    }
    for z in h.model {
        w.f64(z.re);
        w.f64(z.im);
    }
    w.u64(h.modelled as u64);
    w.f64(h.residual);
    w.f64(h.baseline);
    w.u64(h.gap_end);
    for q in h.quiet {
        w.u64(q as u64);
    }
    w.f64(h.prev_ca);
    w.f64(h.jump_mean);
    w.u64(h.jump_n as u64);
    w.f64(h.rs_sum);
    w.u64(h.rs_n as u64);
    w.f64(h.zero_time);
    w.f64(h.ca0_sum);
    w.u64(h.ca0_n as u64);
    w.u64(h.safe as u64);
    w.f64(h.safe_command);
    w.u64(h.resume as u64);
    w.u64(h.raw as u64);
    // the fast-detection state (tail phasors, stuck runs, DC balance)
    w.u64(h.tail_from);
    for v in h
        .tail_gram
        .iter()
        .chain(h.tail_rhs.iter().flatten())
        .chain(&h.tail_sq)
    {
        w.f64(*v);
    }
    w.u64(h.tail_n);
    w.u64(h.tail_clipped);
    for v in h.run_lo.iter().chain(&h.run_hi) {
        w.f64(*v);
    }
    for v in h.run_len {
        w.u64(v);
    }
    w.u64(h.run_stuck as u64);
    w.f64(h.dc_head);
    w.u64(h.dc_head_n);
    w.f64(h.dc_prev);
    w.u64(h.dc_prev_n);
    w.f64(h.q_prev);
    w.f64(h.ca_prev);
    for v in h.leaked {
        w.f64(v);
    }
    w.u64(h.leaked_at as u64);
    w.u64(h.leaked_n as u64);
    w.f64(h.leak_g);
    w.f64(h.leak_q);
    w.u64(h.loss as u64);
}

/// The inverse of [`put_health`]; counters out of their range and flags other than 0/1
/// are refused.
pub(crate) fn read_health(r: &mut Words<'_>) -> Result<crate::health::HealthState> {
    let u32_ = |v: u64| u32::try_from(v).map_err(|_| invalid("a health counter is out of range"));
    let flag = |v: u64| match v {
        0 => Ok(false),
        1 => Ok(true),
        _ => Err(invalid("a health flag is neither 0 nor 1")),
    };
    let f2 = |r: &mut Words<'_>| -> Result<[f64; 2]> { Ok([r.f64()?, r.f64()?]) };
    let min = f2(r)?;
    let max = f2(r)?;
    let sum = f2(r)?;
    let clipped = [r.u64()?, r.u64()?];
    let n = r.u64()?;
    let last_mean = f2(r)?;
    let mut model = [num_complex::Complex64::new(0.0, 0.0); crate::health::MAX_TONES];
    for z in model.iter_mut() {
        *z = num_complex::Complex64::new(r.f64()?, r.f64()?);
    }
    let modelled = flag(r.u64()?)?;
    let residual = r.f64()?;
    let baseline = r.f64()?;
    let gap_end = r.u64()?;
    let mut quiet = [0u32; 16];
    for q in quiet.iter_mut() {
        *q = u32_(r.u64()?)?;
    }
    let prev_ca = r.f64()?;
    let jump_mean = r.f64()?;
    let jump_n = u32_(r.u64()?)?;
    let rs_sum = r.f64()?;
    let rs_n = u32_(r.u64()?)?;
    let zero_time = r.f64()?;
    let ca0_sum = r.f64()?;
    let ca0_n = u32_(r.u64()?)?;
    let safe = flag(r.u64()?)?;
    let safe_command = r.f64()?;
    let resume = flag(r.u64()?)?;
    let raw = u16::try_from(r.u64()?).map_err(|_| invalid("the fault word is out of range"))?;
    let tail_from = r.u64()?;
    let mut tail_gram = [0.0; 10];
    for v in tail_gram.iter_mut() {
        *v = r.f64()?;
    }
    let mut tail_rhs = [[0.0; 4]; 2];
    for v in tail_rhs.iter_mut().flatten() {
        *v = r.f64()?;
    }
    let tail_sq = f2(r)?;
    let tail_n = r.u64()?;
    let tail_clipped = r.u64()?;
    let run_lo = f2(r)?;
    let run_hi = f2(r)?;
    let run_len = [r.u64()?, r.u64()?];
    let run_stuck = flag(r.u64()?)?;
    let dc_head = r.f64()?;
    let dc_head_n = r.u64()?;
    let dc_prev = r.f64()?;
    let dc_prev_n = r.u64()?;
    let q_prev = r.f64()?;
    let ca_prev = r.f64()?;
    let mut leaked = [0.0; crate::health::MAX_LEAK_WINDOWS];
    for v in leaked.iter_mut() {
        *v = r.f64()?;
    }
    let m = crate::health::MAX_LEAK_WINDOWS as u64;
    let slot = |v: u64| match v {
        v if v < m => Ok(v as u32),
        _ => Err(invalid("a health ring index is out of range")),
    };
    let leaked_at = slot(r.u64()?)?;
    let leaked_n = u32_(r.u64()?)?.min(m as u32);
    let leak_g = r.f64()?;
    let leak_q = r.f64()?;
    let loss = u16::try_from(r.u64()?).map_err(|_| invalid("the loss name is out of range"))?;
    Ok(crate::health::HealthState {
        tail_from,
        tail_gram,
        tail_rhs,
        tail_sq,
        tail_n,
        tail_clipped,
        run_lo,
        run_hi,
        run_len,
        run_stuck,
        dc_head,
        dc_head_n,
        dc_prev,
        dc_prev_n,
        q_prev,
        ca_prev,
        leaked,
        leaked_at,
        leaked_n,
        leak_g,
        leak_q,
        loss,
        min,
        max,
        sum,
        clipped,
        n,
        last_mean,
        model,
        modelled,
        residual,
        baseline,
        gap_end,
        quiet,
        prev_ca,
        jump_mean,
        jump_n,
        rs_sum,
        rs_n,
        zero_time,
        ca0_sum,
        ca0_n,
        safe,
        safe_command,
        resume,
        raw,
    })
}
