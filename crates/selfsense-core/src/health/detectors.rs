//! Faults from the raw samples, the impedance and the history.

use super::*;
use num_complex::Complex64;

impl HealthMonitor {
    /// Faults seen in the raw samples; `amplitude`: the Vm tones' summed amplitude the
    /// residual is judged against, sample units.
    pub(super) fn sample_faults(&self, w: &WindowView, amplitude: f64) -> u16 {
        let (s, cfg, hw) = (&self.state, &self.cfg, &self.sensing);
        let mut f = 0;
        if s.gap_end > w.start {
            f |= faults::LOST_SAMPLES;
        }
        if s.n == 0 {
            return f;
        }
        for c in 0..2 {
            if hw.rails[c].is_some() && s.clipped[c] as f64 >= cfg.clip_fraction * s.n as f64 {
                f |= faults::CLIPPED;
            }
            if (s.max[c] - s.min[c]) * hw.scale[c] <= cfg.stuck_span {
                f |= faults::STUCK;
            }
        }
        if s.run_stuck {
            f |= faults::STUCK;
        }
        if s.modelled
            && f & (faults::STUCK | faults::CLIPPED) == 0
            && s.residual > cfg.transient_crest * amplitude
        {
            f |= faults::HV_TRANSIENT;
        }
        f
    }

    /// Faults of the transducer seen through its impedance at tone 0, from the (Vnet, Vm)
    /// phasors at the chain input (V) or the multi-tone fit's `(G, Ca)`; with the
    /// dielectric's conductance G, S (NaN if not formed).
    pub(super) fn network_faults(
        &self,
        vnet: Complex64,
        vm: Complex64,
        fit: Option<(f64, f64)>,
    ) -> (u16, f64) {
        let (cfg, hw) = (&self.cfg, &self.sensing);
        let zt = self.impedance(vnet, vm);
        if !(zt.re.is_finite() && zt.im.is_finite()) {
            return (0, f64::NAN);
        }
        let mag = zt.norm();
        if mag < cfg.short_impedance {
            return (faults::SHORT, f64::NAN);
        }
        if 1.0 / mag < hw.omega * cfg.open_ca {
            return (faults::OPEN, f64::NAN);
        }
        // the dielectric's admittance G + jωCa: the fit's, or Zt less the known Rs
        let (g, b) = match fit {
            Some((g, ca)) => (g, hw.omega * ca),
            None => {
                let y = (zt - hw.circuit.rs).inv();
                (y.re, y.im)
            }
        };
        let bound = cfg.max_tan_delta * b;
        if g > 0.0 && (bound.is_nan() || g > bound) {
            return (faults::BREAKDOWN, g);
        }
        (0, g)
    }

    /// Faults seen against the history (jumps, baselines); updates the history with
    /// windows that are otherwise clean.
    pub(super) fn history_faults(&mut self, w: &WindowView, raw: u16) -> u16 {
        let (cfg, s) = (&self.cfg, &mut self.state);
        let mut f = 0;
        let clean = raw == 0 && w.ca.is_finite();
        let base = cfg.baseline_windows;
        // capacitance jumps against their running mean
        if clean && s.prev_ca.is_finite() {
            let d = libm::fabs(w.ca - s.prev_ca);
            if s.jump_n >= base
                && d > cfg.jump_factor * s.jump_mean + cfg.jump_floor * libm::fabs(w.ca)
            {
                f |= faults::BREAKDOWN;
            } else {
                let n = (s.jump_n + 1).min(base) as f64;
                s.jump_mean += (d - s.jump_mean) / n;
                s.jump_n = s.jump_n.saturating_add(1);
            }
        }
        s.prev_ca = if raw & faults::SAMPLE_LEVEL == 0 {
            w.ca
        } else {
            f64::NAN
        };
        // electrode resistance against its baseline
        if clean && w.rs.is_finite() {
            if s.rs_n < base {
                s.rs_sum += w.rs;
                s.rs_n += 1;
            } else {
                let rise = w.rs - s.rs_sum / s.rs_n as f64;
                let sig = if w.rs_sigma.is_finite() {
                    4.0 * w.rs_sigma
                } else {
                    0.0
                };
                if rise > cfg.rs_rise && rise > sig {
                    f |= faults::ELECTRODE;
                }
            }
        }
        // capacitance at 0 V command against its 0 V baseline
        if w.command.is_finite() && libm::fabs(w.command) <= cfg.zero_command {
            s.zero_time += w.dt;
        } else {
            s.zero_time = 0.0;
        }
        if clean && s.zero_time >= cfg.drift_settle {
            if s.ca0_n < base {
                s.ca0_sum += w.ca;
                s.ca0_n += 1;
            } else {
                let ca0 = s.ca0_sum / s.ca0_n as f64;
                if libm::fabs(w.ca / ca0 - 1.0) > cfg.drift_fraction {
                    f |= faults::DRIFT;
                }
            }
        }
        f
    }
}
