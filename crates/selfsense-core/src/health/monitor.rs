//! The monitor: raw statistics, classification and the safe state.

use super::*;
use crate::demod::{Frames, Sample};
use crate::error::Result;
use num_complex::Complex64;

use super::stuck::Scan;

/// The monitor: configuration, hardware, state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HealthMonitor {
    pub(super) cfg: HealthConfig,
    pub(super) sensing: Sensing,
    pub(super) state: HealthState,
}

impl HealthMonitor {
    /// Validate the configuration and start with no history.
    pub fn new(cfg: HealthConfig, sensing: Sensing) -> Result<Self> {
        cfg.validate()?;
        Ok(HealthMonitor {
            cfg,
            sensing,
            state: HealthState::new(&sensing, &cfg),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &HealthConfig {
        &self.cfg
    }

    /// The state (for checkpoints).
    pub fn state(&self) -> &HealthState {
        &self.state
    }

    /// Replace the state (restore a checkpoint).
    pub fn set_state(&mut self, s: HealthState) {
        self.state = s;
    }

    /// Forget all history and leave the safe state.
    pub fn reset(&mut self) {
        self.state = HealthState::new(&self.sensing, &self.cfg);
    }

    /// Leave a latched safe state (it is re-entered at once if a safe-mask fault persists).
    pub fn clear_latch(&mut self) {
        if self.state.safe {
            self.state.safe = false;
            self.state.resume = true;
        }
    }

    /// The faults that fired in the last window itself (before the `clear_windows` hold).
    pub fn raw(&self) -> u16 {
        self.state.raw
    }

    /// `true` in the safe state.
    pub fn is_safe(&self) -> bool {
        self.state.safe
    }

    /// Accumulate the raw statistics of new samples (two channels) whose first sample has
    /// absolute index `start`: per channel the extremes, sum, rail count and the run of
    /// samples within `stuck_span`; the Vm sum before the window's centre; the residual
    /// against the tone model; and over the window's tail its tone-0 sums.
    pub fn observe<S: Sample>(&mut self, x: &Frames<'_, S>, start: u64) {
        let n = x.len();
        let (hw, cfg) = (&self.sensing, &self.cfg);
        let s = &mut self.state;
        let need = hw.stuck_len(cfg);
        let tail = hw.tail_len(cfg);
        let end = s.tail_from + tail; // one past the current window's last sample
        let at = |abs: u64| (abs.saturating_sub(start)).min(n as u64) as usize;
        let kc = at(end.saturating_sub(hw.window / 2)); // the window's centre
        let mut stuck = false;
        for c in 0..2 {
            let ch = x.channel(c);
            let mut st = Scan {
                lo: s.min[c],
                hi: s.max[c],
                sum: 0.0,
                clip: 0,
                rlo: s.run_lo[c],
                rhi: s.run_hi[c],
                rlen: s.run_len[c],
                stuck: false,
            };
            let rails = hw.rails[c].unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
            let span = cfg.stuck_span / hw.scale[c];
            // (split at the window's centre: the DC balance wants the Vm sum before it)
            let head = if ch.stride == 0 {
                let v = ch.data.first().map_or(0.0, |v| v.to_f64());
                st.scan(core::iter::repeat_n(v, kc), rails, span, need);
                let head = st.sum;
                st.scan(core::iter::repeat_n(v, n - kc), rails, span, need);
                head
            } else {
                let mut it = ch
                    .data
                    .iter()
                    .step_by(ch.stride)
                    .take(n)
                    .map(|v| v.to_f64());
                st.scan(it.by_ref().take(kc), rails, span, need);
                let head = st.sum;
                st.scan(it, rails, span, need);
                head
            };
            (s.min[c], s.max[c]) = (st.lo, st.hi);
            (s.run_lo[c], s.run_hi[c], s.run_len[c]) = (st.rlo, st.rhi, st.rlen);
            s.sum[c] += st.sum;
            s.clipped[c] += st.clip;
            stuck |= st.stuck;
            if c == 1 {
                s.dc_head += head;
            }
        }
        s.run_stuck |= stuck;
        s.dc_head_n += kc as u64;
        s.n += n as u64;
        let (k0, k1) = (at(s.tail_from), at(end));
        let r = self.residual(x, start);
        self.state.residual = self.state.residual.max(r);
        if k0 < k1 {
            self.tail_sums(x, start, k0, k1);
        }
    }

    /// The largest deviation of the Vm samples of `x` (first sample at absolute `start`)
    /// from the model: the previous window's tones at their absolute phase on a running
    /// baseline (updated). Four samples at a time (four independent rotators per tone;
    /// the baseline, a slow low-pass, steps once per four).
    fn residual<S: Sample>(&mut self, x: &Frames<'_, S>, start: u64) -> f64 {
        const L: usize = 4;
        let s = &mut self.state;
        if !s.modelled {
            return 0.0;
        }
        let mut rot = [[Complex64::new(0.0, 0.0); L]; MAX_TONES];
        let mut step = [Complex64::new(1.0, 0.0); MAX_TONES];
        let mut used = 0;
        for (k, &nu) in self.sensing.tones.iter().enumerate() {
            if nu == 0.0 {
                continue;
            }
            for (l, r) in rot[used].iter_mut().enumerate() {
                let (c, si) = crate::phase::unit_phasor(nu, start + l as u64);
                *r = s.model[k] * Complex64::new(c, si);
            }
            let (c, si) = crate::phase::unit_phasor(nu, L as u64);
            step[used] = Complex64::new(c, si);
            used += 1;
        }
        let (rot, step) = (&mut rot[..used], &step[..used]);
        // the baseline follows slow shifts (the HV drive's displacement current, a leak's
        // decaying offset); what it cannot follow within a few samples is a burst
        let alpha = 1.0 - libm::exp(-core::f64::consts::TAU * 0.25 * self.sensing.tones[0]);
        let ch = x.channel(1);
        let (mut base, mut worst) = (s.baseline, 0.0f64);
        if !base.is_finite() {
            base = s.last_mean[1];
        }
        let at = |i: usize| ch.data.get(i * ch.stride).map_or(0.0, |v| v.to_f64());
        let n = x.len();
        let mut i = 0;
        while i < n {
            let m = L.min(n - i);
            let mut t = [0.0; L];
            for (r, st) in rot.iter_mut().zip(step) {
                for l in 0..L {
                    t[l] += r[l].re;
                    r[l] *= *st;
                }
            }
            let mut dsum = 0.0;
            for (l, tl) in t.iter().enumerate().take(m) {
                let d = at(i + l) - tl - base;
                let a = libm::fabs(d);
                worst = if a > worst { a } else { worst };
                dsum += d;
            }
            base += alpha * dsum;
            i += m;
        }
        s.baseline = base;
        worst
    }

    /// Declare samples `[start, start + n)` (absolute indices) lost; returns the value per
    /// channel to fill them with (the last window's mean, sample units).
    pub fn lose(&mut self, start: u64, n: u64) -> [f64; 2] {
        self.state.gap_end = self.state.gap_end.max(start + n);
        // a run of equal samples cannot bridge the gap
        (self.state.run_lo, self.state.run_hi, self.state.run_len) =
            ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2], [0; 2]);
        self.state.last_mean
    }

    /// The transducer impedance `Zt = Va/Ia` from the tone-0 phasors, Ω (NaN if undefined).
    pub fn impedance(&self, vnet: Complex64, vm: Complex64) -> Complex64 {
        let h = &self.sensing;
        let (va, ia) = crate::solve::phasor::transducer_va_ia(
            vnet,
            vm,
            1.0 / h.circuit.rm,
            h.omega * h.circuit.ct,
            h.zsup,
        );
        let z = va / ia;
        if z.re.is_finite() && z.im.is_finite() {
            z
        } else {
            Complex64::new(f64::NAN, f64::NAN)
        }
    }

    /// Classify one window: the raw faults, held `clear_windows`, and the safe state's
    /// bit. Resets the raw statistics and updates the history.
    pub fn classify(&mut self, w: &WindowView) -> u16 {
        // against the larger of the model's and this window's own amplitude: a fault that
        // changes the tone (a short) is a new state for the next window, not a burst
        let amp = |z: &[Complex64; MAX_TONES]| z.iter().map(|z| z.norm()).sum::<f64>();
        let amplitude = amp(&self.state.model).max(amp(&w.vm_tones));
        let raw = self.sample_faults(w, amplitude);
        // a window with a sample-level fault has untrustworthy phasors (a mid-window HV
        // step alone can double the apparent Ca): the whole window is judged only when
        // clean, its tail whenever the tail itself is
        let trusted = raw & faults::SAMPLE_LEVEL == 0;
        let (mut net, mut g_ac, mut judged) = (0u16, f64::NAN, trusted);
        if trusted {
            let fit = w.g.is_finite().then_some((w.g, w.ca));
            (net, g_ac) = self.network_faults(w.vnet, w.vm, fit);
        }
        let mut dc_q = f64::NAN;
        if let Some((vnet, vm)) = self.tail_phasors(raw) {
            judged = true;
            dc_q = self.tail_leak(w);
            let (f, g) = self.network_faults(vnet, vm, None);
            net |= f;
            if f & faults::BREAKDOWN != 0 && (g_ac.is_nan() || g > g_ac) {
                g_ac = g;
            }
        }
        let leak = self.dc_balance(w, trusted, net != 0);
        if !dc_q.is_finite() {
            dc_q = self.state.leak_q;
        }
        let net = if judged {
            self.name_loss(net, g_ac, w, dc_q)
        } else {
            net
        };
        let raw = raw | net | leak;
        let raw = raw | self.history_faults(w, raw);
        self.state.raw = raw;
        // hold each bit `clear_windows` windows after it last fired
        let mut out = 0u16;
        for b in 0..16 {
            let q = &mut self.state.quiet[b];
            *q = if raw & (1 << b) != 0 {
                0
            } else {
                q.saturating_add(1)
            };
            if *q < self.cfg.clear_windows {
                out |= 1 << b;
            }
        }
        let tail = self.sensing.tail_len(&self.cfg);
        let next_end = w.start + self.sensing.hop + self.sensing.window;
        let s = &mut self.state;
        // the mean of this window's new samples fills a later gap; its tones model the
        // next window's samples
        if s.n > 0 {
            s.last_mean = [s.sum[0] / s.n as f64, s.sum[1] / s.n as f64];
        }
        // (a window over lost samples demodulated a fill: keep the model before it)
        if raw & faults::LOST_SAMPLES == 0 {
            s.model = w.vm_tones;
            let amplitude: f64 = w.vm_tones.iter().map(|z| z.norm()).sum();
            s.modelled = amplitude.is_finite() && amplitude > 0.0;
        }
        s.residual = 0.0;
        (s.min, s.max, s.sum, s.clipped, s.n) = (
            [f64::INFINITY; 2],
            [f64::NEG_INFINITY; 2],
            [0.0; 2],
            [0; 2],
            0,
        );
        s.tail_from = next_end.saturating_sub(tail);
        (s.tail_gram, s.tail_rhs, s.tail_sq) = ([0.0; 10], [[0.0; 4]; 2], [0.0; 2]);
        (s.tail_n, s.tail_clipped) = (0, 0);
        (s.run_stuck, s.dc_head, s.dc_head_n) = (false, 0.0, 0);
        self.update_safe(out, w);
        out | if self.state.safe {
            faults::SAFE_STATE
        } else {
            0
        }
    }

    /// Enter, ramp, and leave the safe state.
    fn update_safe(&mut self, held: u16, w: &WindowView) {
        let (cfg, s) = (&self.cfg, &mut self.state);
        let trip = held & cfg.safe_mask != 0;
        if !s.safe && trip {
            s.safe = true;
            s.resume = false;
            s.safe_command = if w.command.is_finite() {
                w.command
            } else {
                0.0
            };
        } else if s.safe && !trip && !cfg.latch {
            s.safe = false;
            s.resume = true;
        }
        if s.safe {
            let step = cfg.ramp_rate * w.dt;
            let c = s.safe_command;
            s.safe_command = if c > 0.0 {
                (c - step).max(0.0)
            } else {
                (c + step).min(0.0)
            };
        }
    }

    /// The safe state's command for this window, V (`None` outside the safe state).
    pub fn safe_command(&self) -> Option<f64> {
        self.state.safe.then_some(self.state.safe_command)
    }

    /// Take the pending bumpless resume: `Some(command)` once after the safe state ends.
    pub fn take_resume(&mut self) -> Option<f64> {
        core::mem::take(&mut self.state.resume).then_some(self.state.safe_command)
    }

    /// Put a resume back (the controller could not take it this window).
    pub fn defer_resume(&mut self) {
        self.state.resume = true;
    }
}
