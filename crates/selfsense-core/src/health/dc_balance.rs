//! The junction's DC balance: the charge leaked through the dielectric.

use super::*;

impl HealthMonitor {
    /// The DC balance of the junction: the mean Vm from the previous window's centre to
    /// this one's, over Rm, is the transducer's DC current into the junction; its charge
    /// over the period less the change of Ca·V between the two centres (Ca solved, V the
    /// HV command) is what leaked through the dielectric. Returns [`faults::LEAK`] when
    /// the leaked charge of the last `n` windows (any `n` up to `leak_windows`) exceeds
    /// `(leak_conductance` × |V| + `leak_current`) × n·dt + `leak_charge` × Ca·|V|,
    /// under HV. Only
    /// consecutive windows clean of sample-level faults take part; `changed`: the window's
    /// impedance was judged faulty.
    pub(super) fn dc_balance(&mut self, w: &WindowView, trusted: bool, changed: bool) -> u16 {
        let (cfg, hw, s) = (&self.cfg, &self.sensing, &mut self.state);
        let (a, b) = hw.dc[1];
        let v = w.command;
        // a window whose impedance changed (a fault, or a step of Rs mid-window) has no
        // capacitor's Ca: its charge is taken at the last healthy one
        let ca = if changed && s.ca_prev.is_finite() {
            s.ca_prev
        } else {
            w.ca
        };
        let q = ca * v;
        let mut f = 0;
        (s.leak_g, s.leak_q) = (f64::NAN, f64::NAN);
        let span = s.dc_prev_n + s.dc_head_n;
        if trusted && s.q_prev.is_finite() && q.is_finite() && span > 0 {
            let vdc = a * (s.dc_prev + s.dc_head) / span as f64 + b;
            // Vm = Vgen − Vj: a current from the transducer into the junction makes it < 0
            let r = -vdc / hw.circuit.rm * w.dt - (q - s.q_prev);
            let m = MAX_LEAK_WINDOWS as u32;
            s.leaked[s.leaked_at as usize] = r;
            s.leaked_at = (s.leaked_at + 1) % m;
            s.leaked_n = (s.leaked_n + 1).min(cfg.leak_windows);
            if libm::fabs(v) > cfg.zero_command {
                let sign = if v > 0.0 { 1.0 } else { -1.0 };
                let floor = cfg.leak_charge * libm::fabs(q);
                let (mut sum, mut fired) = (0.0, false);
                for k in 1..=s.leaked_n {
                    sum += s.leaked[((s.leaked_at + m - k) % m) as usize] * sign;
                    let time = k as f64 * w.dt;
                    fired |= sum
                        > (cfg.leak_conductance * libm::fabs(v) + cfg.leak_current) * time + floor;
                    if k == 1 {
                        s.leak_q = sum;
                        s.leak_g = sum / (time * libm::fabs(v));
                    }
                }
                if fired {
                    f = faults::LEAK;
                }
            }
        } else {
            s.leaked_n = 0;
        }
        if trusted && q.is_finite() {
            s.q_prev = q;
            s.ca_prev = ca;
            (s.dc_prev, s.dc_prev_n) = (s.sum[1] - s.dc_head, s.n - s.dc_head_n);
        } else {
            s.q_prev = f64::NAN;
        }
        f
    }

    /// The charge the window would have leaked at the DC current of its tail (the tail's
    /// mean Vm over Rm, less the displacement current of the HV's change at the last
    /// healthy Ca), in the direction of the HV, C (NaN if the previous window is not usable):
    /// the DC state where the tail saw the impedance.
    pub(super) fn tail_leak(&self, w: &WindowView) -> f64 {
        let (s, hw) = (&self.state, &self.sensing);
        let (a, b) = hw.dc[1];
        let vdc = a * s.tail_rhs[1][0] / s.tail_n as f64 + b;
        // (the window's own Ca is of the changed impedance: the last healthy one)
        let q = s.ca_prev * w.command;
        let r = -vdc / hw.circuit.rm * w.dt - (q - s.q_prev);
        if w.command < 0.0 {
            -r
        } else {
            r
        }
    }

    /// With one tone, name a loss (`BREAKDOWN` in `net`, conductance `g`, S) by its DC
    /// conduction when it starts (`dc_q`: the leaked charge of the window at the DC state
    /// where the loss was seen, C): none where `dc_loss_fraction` of `g·|V|` would show is
    /// an Rs rise ([`faults::ELECTRODE`]); the name holds while the loss lasts.
    pub(super) fn name_loss(&mut self, net: u16, g: f64, w: &WindowView, dc_q: f64) -> u16 {
        let (cfg, s) = (&self.cfg, &mut self.state);
        if net & faults::BREAKDOWN == 0 || self.sensing.tones[1] != 0.0 {
            s.loss = 0;
            return net;
        }
        if s.loss == 0 {
            let floor = cfg.leak_charge * libm::fabs(w.ca * w.command) + cfg.leak_current * w.dt;
            let expect = cfg.dc_loss_fraction * g * libm::fabs(w.command) * w.dt;
            // (dc_q is NaN when the balance was not judged: then a breakdown)
            s.loss = if expect > floor && dc_q <= floor {
                faults::ELECTRODE
            } else {
                faults::BREAKDOWN
            };
        }
        (net & !faults::BREAKDOWN) | s.loss
    }
}
