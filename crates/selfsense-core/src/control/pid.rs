//! A PID controller for real-time loops: no allocation, no panics, explicit time step.
//!
//! Parallel form, SI units (the output is in the actuator command's units, e.g. volts):
//!
//! ```text
//! P = kp · (b·r − y)
//! I = ki · ∫ (r − y) dt                 (limited to [int_min, int_max])
//! D = kd · d/dt (c·r − y) / (1 + tf·s)  (filtered; c = 0: derivative on measurement)
//! u = clamp((P + D + ff) + I, out_min, out_max), then slew-limited to |du/dt| <= slew
//! ```
//!
//! Discretisation with step `dt`: the integral by backward Euler (`I += ki·dt·e`), the
//! filtered derivative by backward Euler on the filter
//! (`D = α·D₋₁ + β·(ed − ed₋₁)`, `α = tf/(tf + dt)`, `β = kd/(tf + dt)`). The first step after a reset primes the
//! derivative (no kick). Anti-windup: conditional integration (the integral is frozen while
//! the unlimited output is beyond a limit and the error drives it further) or
//! back-calculation (`I += dt/tt · (u − v)`, `v` the unlimited output).
use super::flags;
use crate::error::{check, CoreError, Result};
use crate::state::{finite, invalid, Fingerprint, PidState};

/// Integrator anti-windup scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AntiWindup {
    /// Plain integration (only the integral limits apply).
    None,
    /// Conditional integration (clamping).
    Conditional,
    /// Back-calculation with tracking time constant [`PidConfig::tt`].
    BackCalculation,
}

/// PID parameters. SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidConfig {
    /// Proportional gain (output units per measurement unit).
    pub kp: f64,
    /// Integral gain, 1/s.
    pub ki: f64,
    /// Derivative gain, s.
    pub kd: f64,
    /// Nominal time step, s (> 0); `step` may be given its own.
    pub dt: f64,
    /// Derivative filter time constant, s (>= 0; 0 = unfiltered).
    pub tf: f64,
    /// Setpoint weight in the proportional term (1 = error feedback).
    pub b: f64,
    /// Setpoint weight in the derivative term (0 = derivative on measurement).
    pub c: f64,
    /// Lower output limit (may be `-inf`).
    pub out_min: f64,
    /// Upper output limit (may be `inf`).
    pub out_max: f64,
    /// Lower limit of the integral term (output units; may be `-inf`).
    pub int_min: f64,
    /// Upper limit of the integral term (output units; may be `inf`).
    pub int_max: f64,
    /// Output slew-rate limit, output units per second (> 0; `inf` = none).
    pub slew: f64,
    /// Anti-windup scheme.
    pub anti_windup: AntiWindup,
    /// Back-calculation tracking time constant, s (> 0).
    pub tt: f64,
}

impl PidConfig {
    /// A PID with gains `kp`, `ki` (1/s), `kd` (s) at step `dt` (s) and no limits.
    pub fn new(kp: f64, ki: f64, kd: f64, dt: f64) -> Self {
        PidConfig {
            kp,
            ki,
            kd,
            dt,
            tf: 0.0,
            b: 1.0,
            c: 0.0,
            out_min: f64::NEG_INFINITY,
            out_max: f64::INFINITY,
            int_min: f64::NEG_INFINITY,
            int_max: f64::INFINITY,
            slew: f64::INFINITY,
            anti_windup: AntiWindup::Conditional,
            tt: dt,
        }
    }

    /// Check every field, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        let finite = |name, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(CoreError::range(name, v, "finite", f64::MIN, f64::MAX))
            }
        };
        finite("kp", self.kp)?;
        finite("ki", self.ki)?;
        finite("kd", self.kd)?;
        finite("b", self.b)?;
        finite("c", self.c)?;
        check::positive_rule("dt", self.dt, "0 < dt < inf")?;
        if !(self.tf.is_finite() && self.tf >= 0.0) {
            return Err(CoreError::range(
                "tf",
                self.tf,
                "0 <= tf < inf",
                0.0,
                f64::INFINITY,
            ));
        }
        if self.out_min.is_nan() {
            return Err(CoreError::range(
                "out_min",
                self.out_min,
                "out_min < out_max (not NaN)",
                f64::NEG_INFINITY,
                self.out_max,
            ));
        }
        if self.out_max.is_nan() || self.out_min >= self.out_max {
            return Err(CoreError::range(
                "out_max",
                self.out_max,
                "out_min < out_max",
                self.out_min,
                f64::INFINITY,
            ));
        }
        if self.int_min.is_nan() {
            return Err(CoreError::range(
                "int_min",
                self.int_min,
                "int_min <= int_max (not NaN)",
                f64::NEG_INFINITY,
                self.int_max,
            ));
        }
        if self.int_max.is_nan() || self.int_min > self.int_max {
            return Err(CoreError::range(
                "int_max",
                self.int_max,
                "int_min <= int_max",
                self.int_min,
                f64::INFINITY,
            ));
        }
        if self.slew.is_nan() || self.slew <= 0.0 {
            return Err(CoreError::range(
                "slew",
                self.slew,
                "0 < slew <= inf",
                0.0,
                f64::INFINITY,
            ));
        }
        check::positive_rule("tt", self.tt, "0 < tt < inf")?;
        Ok(())
    }
}

/// One step's output and its parts, for logging.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PidOutput {
    /// Command (after limits and slew).
    pub u: f64,
    /// Proportional term.
    pub p: f64,
    /// Integral term (after this step's update).
    pub i: f64,
    /// Derivative term.
    pub d: f64,
    /// Feed-forward term.
    pub ff: f64,
    /// Status bits, see [`super::flags`].
    pub flags: u8,
}

/// Per-step coefficients that depend on `dt` only (cached for the nominal step).
#[derive(Debug, Clone, Copy, PartialEq)]
struct StepCoefficients {
    dt: f64,
    /// `tf / (tf + dt)`
    alpha: f64,
    /// `kd / (tf + dt)`
    beta: f64,
    /// `ki · dt`
    ki_dt: f64,
    /// `dt / tt`
    track: f64,
}

impl StepCoefficients {
    #[inline]
    fn new(cfg: &PidConfig, dt: f64) -> Self {
        let den = cfg.tf + dt;
        StepCoefficients {
            dt,
            alpha: cfg.tf / den,
            beta: cfg.kd / den,
            ki_dt: cfg.ki * dt,
            track: dt / cfg.tt,
        }
    }
}

/// The controller: configuration and state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pid {
    cfg: PidConfig,
    nominal: StepCoefficients,
    integral: f64,
    deriv: f64,
    prev_ed: f64,
    primed: bool,
    last: PidOutput,
    has_output: bool,
    manual: Option<f64>,
}

impl Pid {
    /// A controller in automatic mode with zero state.
    pub fn new(cfg: PidConfig) -> Result<Self> {
        cfg.validate()?;
        Ok(Pid {
            cfg,
            nominal: StepCoefficients::new(&cfg, cfg.dt),
            integral: 0.0,
            deriv: 0.0,
            prev_ed: 0.0,
            primed: false,
            last: PidOutput::default(),
            has_output: false,
            manual: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &PidConfig {
        &self.cfg
    }

    /// The last step's output.
    pub fn last(&self) -> PidOutput {
        self.last
    }

    /// The integral term.
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// Set the integral term (e.g. to start from a known operating point); clamped to the
    /// integral limits. Non-finite values are ignored.
    pub fn set_integral(&mut self, value: f64) {
        if value.is_finite() {
            self.integral = value.clamp(self.cfg.int_min, self.cfg.int_max);
        }
    }

    /// Forget all state (integral, derivative, last output); stays in its mode.
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.deriv = 0.0;
        self.prev_ed = 0.0;
        self.primed = false;
        self.last = PidOutput::default();
        self.has_output = false;
    }

    /// Manual mode: the output is `u` (clamped to the output limits); the integral tracks
    /// so that the return to automatic is bumpless. Non-finite `u` is ignored.
    pub fn set_manual(&mut self, u: f64) {
        if u.is_finite() {
            self.manual = Some(u);
        }
    }

    /// Automatic mode (bumpless: the integral has been tracking the manual output).
    pub fn set_auto(&mut self) {
        self.manual = None;
    }

    /// `true` in manual mode.
    pub fn is_manual(&self) -> bool {
        self.manual.is_some()
    }

    /// One step with the nominal `dt`.
    #[inline(always)]
    pub fn step(&mut self, setpoint: f64, measurement: f64, feedforward: f64) -> PidOutput {
        let k = self.nominal;
        self.advance(setpoint, measurement, feedforward, &k)
    }

    /// One step of length `dt` s. A non-finite input or a non-positive `dt` (or a step
    /// whose arithmetic overflows to a non-finite command or state) holds the last
    /// output, leaves the state unchanged and sets [`flags::NAN_HOLD`].
    #[inline(always)]
    pub fn step_dt(
        &mut self,
        setpoint: f64,
        measurement: f64,
        feedforward: f64,
        dt: f64,
    ) -> PidOutput {
        let k = if dt == self.nominal.dt {
            self.nominal
        } else {
            StepCoefficients::new(&self.cfg, dt)
        };
        self.advance(setpoint, measurement, feedforward, &k)
    }

    #[inline(always)]
    fn advance(
        &mut self,
        setpoint: f64,
        measurement: f64,
        feedforward: f64,
        k: &StepCoefficients,
    ) -> PidOutput {
        let cfg = &self.cfg;
        let dt = k.dt;
        let mode = if self.manual.is_some() {
            flags::MANUAL
        } else {
            0
        };
        if !(setpoint.is_finite()
            && measurement.is_finite()
            && feedforward.is_finite()
            && dt.is_finite()
            && dt > 0.0)
        {
            self.last.flags = flags::NAN_HOLD | mode;
            return self.last;
        }
        let mut fl = mode;
        let ed = cfg.c * setpoint - measurement;
        let prev_ed = if self.primed { self.prev_ed } else { ed };
        let d = k.alpha * self.deriv + k.beta * (ed - prev_ed);
        let p = cfg.kp * (cfg.b * setpoint - measurement);
        let e = setpoint - measurement;
        let (u, i) = if let Some(um) = self.manual {
            let u = um.clamp(cfg.out_min, cfg.out_max);
            if u != um {
                fl |= flags::SATURATED;
            }
            let i = (u - p - d - feedforward).clamp(cfg.int_min, cfg.int_max);
            (u, i)
        } else {
            // everything but the integral first: it is off the integral's dependency chain
            let rest = (p + d) + feedforward;
            let step = k.ki_dt * e;
            let mut i = self.integral + step;
            if cfg.anti_windup == AntiWindup::Conditional {
                let v = rest + i;
                if (v > cfg.out_max && step > 0.0) || (v < cfg.out_min && step < 0.0) {
                    i = self.integral;
                }
            }
            // (infinite integral limits: skip the clamp, which is the identity there, to
            // keep it off the integrator's dependency chain)
            let ic = if cfg.int_min > f64::NEG_INFINITY || cfg.int_max < f64::INFINITY {
                i.clamp(cfg.int_min, cfg.int_max)
            } else {
                i
            };
            if ic != i {
                fl |= flags::INTEGRAL_CLAMPED;
            }
            let mut i = ic;
            let v = rest + i;
            let mut u = v.clamp(cfg.out_min, cfg.out_max);
            if u != v {
                fl |= flags::SATURATED;
            }
            if self.has_output && cfg.slew.is_finite() {
                let du = cfg.slew * dt;
                let us = u.clamp(self.last.u - du, self.last.u + du);
                if us != u {
                    fl |= flags::SLEW_LIMITED;
                    u = us;
                }
            }
            if cfg.anti_windup == AntiWindup::BackCalculation {
                i = (i + k.track * (u - v)).clamp(cfg.int_min, cfg.int_max);
            }
            (u, i)
        };
        // Finite inputs whose products overflowed (e.g. gains of 1e300): a non-finite
        // command or state would be garbage that stays, so hold as for a NaN input.
        if !(u.is_finite() && i.is_finite() && d.is_finite() && ed.is_finite()) {
            self.last.flags = flags::NAN_HOLD | mode;
            return self.last;
        }
        self.integral = i;
        self.deriv = d;
        self.prev_ed = ed;
        self.primed = true;
        self.has_output = true;
        self.last = PidOutput {
            u,
            p,
            i,
            d,
            ff: feedforward,
            flags: fl,
        };
        self.last
    }
}

/// Checkpoints ([`crate::state`]).
impl Pid {
    /// Fingerprint of the configuration.
    pub fn fingerprint(&self) -> u64 {
        let c = &self.cfg;
        Fingerprint::new()
            .tag("Pid")
            .f64s(&[
                c.kp, c.ki, c.kd, c.dt, c.tf, c.b, c.c, c.out_min, c.out_max, c.int_min, c.int_max,
                c.slew, c.tt,
            ])
            .u64(c.anti_windup as u64)
            .finish()
    }

    /// A snapshot of the controller's state.
    pub fn state(&self) -> PidState {
        PidState {
            fingerprint: self.fingerprint(),
            integral: self.integral,
            deriv: self.deriv,
            prev_ed: self.prev_ed,
            primed: self.primed,
            last: self.last,
            has_output: self.has_output,
            manual: self.manual,
        }
    }

    /// Check that `s` can be restored into this controller (see [`Pid::restore`]).
    pub fn check_state(&self, s: &PidState) -> Result<()> {
        if s.fingerprint != self.fingerprint() {
            return Err(invalid(
                "it was taken from a Pid with another configuration (gains, dt, limits or anti-windup)",
            ));
        }
        let o = &s.last;
        for v in [s.integral, s.deriv, s.prev_ed, o.u, o.p, o.i, o.d, o.ff] {
            finite(v, "a PID state value is NaN or infinite")?;
        }
        if let Some(u) = s.manual {
            finite(u, "the manual output is NaN or infinite")?;
        }
        Ok(())
    }

    /// Resume from a snapshot taken by [`Pid::state`] of a controller with the same
    /// configuration (bit-identical continuation). On error nothing changes.
    pub fn restore(&mut self, s: &PidState) -> Result<()> {
        self.check_state(s)?;
        self.integral = s.integral;
        self.deriv = s.deriv;
        self.prev_ed = s.prev_ed;
        self.primed = s.primed;
        self.last = s.last;
        self.has_output = s.has_output;
        self.manual = s.manual;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> PidConfig {
        PidConfig::new(0.045, 0.9, 0.001, 1.0 / 90.0)
    }

    #[test]
    fn pure_gains() {
        let mut pid = Pid::new(PidConfig::new(2.0, 0.0, 0.0, 0.01)).unwrap();
        assert_eq!(pid.step(1.0, 0.25, 0.0).u, 1.5);
        let mut pid = Pid::new(PidConfig::new(0.0, 3.0, 0.0, 0.01)).unwrap();
        for k in 1..=10 {
            let o = pid.step(1.0, 0.0, 0.0);
            assert!((o.u - 0.03 * k as f64).abs() < 1e-14);
        }
        // derivative on measurement: a ramp y = t gives D = -kd (after priming)
        let mut pid = Pid::new(PidConfig::new(0.0, 0.0, 0.5, 0.01)).unwrap();
        assert_eq!(pid.step(0.0, 0.0, 0.0).d, 0.0);
        let o = pid.step(0.0, 0.01, 0.0);
        assert!((o.d + 0.5).abs() < 1e-12);
    }

    #[test]
    fn no_derivative_kick_on_setpoint_steps() {
        let mut pid = Pid::new(PidConfig { tf: 0.005, ..cfg() }).unwrap();
        pid.step(4.0, 4.0, 0.0);
        let o = pid.step(16.0, 4.0, 0.0);
        assert_eq!(o.d, 0.0);
        assert!((o.p - 0.045 * 12.0).abs() < 1e-15);
        // with c = 1 the kick is there
        let mut pid = Pid::new(PidConfig { c: 1.0, ..cfg() }).unwrap();
        pid.step(4.0, 4.0, 0.0);
        assert!(pid.step(16.0, 4.0, 0.0).d > 0.5);
    }

    #[test]
    fn integrator_is_not_pinned_at_a_limit() {
        let c = PidConfig {
            out_min: 0.0,
            out_max: 1.0,
            ..PidConfig::new(0.1, 5.0, 0.0, 0.01)
        };
        for aw in [AntiWindup::Conditional, AntiWindup::BackCalculation] {
            let mut pid = Pid::new(PidConfig {
                anti_windup: aw,
                tt: 0.05,
                ..c
            })
            .unwrap();
            for _ in 0..2000 {
                pid.step(20.0, 0.0, 0.0); // P alone exceeds the limit: saturated for 20 s
            }
            assert!(pid.last().flags & flags::SATURATED != 0);
            // conditional: frozen at or below the limit; back-calculation: bounded by
            // out_max + ki·e·tt = 1 + 5·20·0.05
            let bound = if aw == AntiWindup::Conditional {
                1.0
            } else {
                6.0
            };
            assert!(
                pid.integral() <= bound,
                "{aw:?}: integral wound up to {}",
                pid.integral()
            );
            // error reverses: the output leaves the limit within a few steps
            let mut k = 0;
            while pid.step(0.0, 5.0, 0.0).u >= 1.0 {
                k += 1;
                assert!(k < 50, "{aw:?}: output pinned at the limit");
            }
        }
        // without anti-windup the integral winds up
        let mut pid = Pid::new(PidConfig {
            anti_windup: AntiWindup::None,
            ..c
        })
        .unwrap();
        for _ in 0..2000 {
            pid.step(10.0, 0.0, 0.0);
        }
        assert!(pid.integral() > 900.0);
    }

    #[test]
    fn integral_limits_are_separate_from_output_limits() {
        let c = PidConfig {
            int_min: -0.2,
            int_max: 0.2,
            out_max: 10.0,
            ..PidConfig::new(1.0, 10.0, 0.0, 0.01)
        };
        let mut pid = Pid::new(c).unwrap();
        let mut o = PidOutput::default();
        for _ in 0..100 {
            o = pid.step(1.0, 0.0, 0.0);
        }
        assert_eq!(o.i, 0.2);
        assert_eq!(o.u, 1.2);
        assert!(o.flags & flags::INTEGRAL_CLAMPED != 0 && o.flags & flags::SATURATED == 0);
    }

    #[test]
    fn slew_rate_limits_output_changes() {
        let mut pid = Pid::new(PidConfig {
            slew: 10.0,
            ..PidConfig::new(100.0, 0.0, 0.0, 0.01)
        })
        .unwrap();
        assert_eq!(pid.step(0.0, 0.0, 0.0).u, 0.0);
        let o = pid.step(1.0, 0.0, 0.0);
        assert!((o.u - 0.1).abs() < 1e-15 && o.flags & flags::SLEW_LIMITED != 0);
    }

    #[test]
    fn nan_holds_the_last_output_and_state() {
        let mut pid = Pid::new(cfg()).unwrap();
        pid.step(10.0, 4.0, 0.0);
        let before = pid;
        let o = pid.step(10.0, f64::NAN, 0.0);
        assert_eq!(o.u, before.last().u);
        assert_eq!(o.flags, flags::NAN_HOLD);
        assert_eq!(pid.integral(), before.integral());
        let o = pid.step_dt(10.0, 4.0, 0.0, 0.0);
        assert_eq!(o.flags, flags::NAN_HOLD);
        let o = pid.step(10.0, 4.0, f64::INFINITY);
        assert_eq!(o.flags, flags::NAN_HOLD);
    }

    /// Fuzz finding (control target): finite but huge gains and inputs overflowed to
    /// inf − inf; the command and the integral became NaN without `NAN_HOLD`, and the
    /// NaN integral stayed for good. Such a step is now held like a NaN input.
    #[test]
    fn overflowing_step_holds_instead_of_storing_nan() {
        let mut pid = Pid::new(PidConfig::new(1e308, 1e308, 1e308, 1.0)).unwrap();
        let o = pid.step(1.0, 0.5, 0.0);
        assert!(o.u.is_finite() && o.flags & flags::NAN_HOLD == 0);
        let before = pid;
        for (r, y) in [(1e308, -1e308), (-1e308, 1e308), (1.0, -1e308)] {
            let o = pid.step(r, y, 0.0);
            assert_eq!(o.flags & flags::NAN_HOLD, flags::NAN_HOLD, "{o:?}");
            assert_eq!(o.u, before.last().u);
            assert_eq!(pid.integral(), before.integral());
        }
        assert!(pid.step(1.0, 0.5, 0.0).u.is_finite());
    }

    #[test]
    fn bumpless_manual_to_auto() {
        let mut pid = Pid::new(PidConfig {
            out_min: 0.0,
            out_max: 2.0,
            ..cfg()
        })
        .unwrap();
        pid.set_manual(1.3);
        for _ in 0..5 {
            let o = pid.step(10.0, 9.0, 0.0);
            assert_eq!(o.u, 1.3);
            assert!(o.flags & flags::MANUAL != 0);
        }
        pid.set_auto();
        let o = pid.step(10.0, 9.0, 0.0);
        // continues from 1.3 plus one integral step, no jump
        assert!((o.u - (1.3 + 0.9 / 90.0)).abs() < 1e-12, "{}", o.u);
    }

    #[test]
    fn feed_forward_adds() {
        let mut pid = Pid::new(PidConfig::new(1.0, 0.0, 0.0, 0.01)).unwrap();
        let o = pid.step(1.0, 0.0, 0.5);
        assert_eq!((o.u, o.ff), (1.5, 0.5));
    }

    #[test]
    fn variable_dt_matches_fixed() {
        let mut a = Pid::new(cfg()).unwrap();
        let mut b = Pid::new(PidConfig { dt: 0.5, ..cfg() }).unwrap();
        for k in 0..20 {
            let y = (k as f64 * 0.3).sin();
            let oa = a.step_dt(1.0, y, 0.0, 0.5);
            let ob = b.step(1.0, y, 0.0);
            assert_eq!(oa, ob);
        }
    }

    #[test]
    fn validation_names_fields() {
        let bad = |c: PidConfig| Pid::new(c).unwrap_err().parameter();
        assert_eq!(
            bad(PidConfig {
                kp: f64::NAN,
                ..cfg()
            }),
            "kp"
        );
        assert_eq!(bad(PidConfig { dt: 0.0, ..cfg() }), "dt");
        assert_eq!(bad(PidConfig { tf: -1.0, ..cfg() }), "tf");
        assert_eq!(
            bad(PidConfig {
                out_min: 1.0,
                out_max: 1.0,
                ..cfg()
            }),
            "out_max"
        );
        assert_eq!(
            bad(PidConfig {
                int_min: 1.0,
                int_max: 0.0,
                ..cfg()
            }),
            "int_max"
        );
        assert_eq!(bad(PidConfig { slew: 0.0, ..cfg() }), "slew");
        assert_eq!(bad(PidConfig { tt: 0.0, ..cfg() }), "tt");
    }
}

/// Parse an anti-windup scheme by name (ASCII case and `-`/`_` ignored):
/// `"conditional"` (alias `"clamping"`), `"back_calculation"` (alias
/// `"backcalculation"`) or `"none"`; one parser for every entry point (the controller and
/// the pipeline's controller).
impl core::str::FromStr for AntiWindup {
    type Err = crate::error::UnknownOption;

    fn from_str(s: &str) -> core::result::Result<Self, Self::Err> {
        use crate::error::option_eq as is;
        if is(s, "conditional") || is(s, "clamping") {
            Ok(AntiWindup::Conditional)
        } else if is(s, "back_calculation") || is(s, "backcalculation") {
            Ok(AntiWindup::BackCalculation)
        } else if is(s, "none") {
            Ok(AntiWindup::None)
        } else {
            Err(crate::error::UnknownOption {
                name: "anti_windup",
                allowed: "'conditional', 'back_calculation' or 'none'",
            })
        }
    }
}

impl AntiWindup {
    /// The canonical name [`str::parse`] reads back.
    pub fn name(self) -> &'static str {
        match self {
            AntiWindup::Conditional => "conditional",
            AntiWindup::BackCalculation => "back_calculation",
            AntiWindup::None => "none",
        }
    }
}

#[cfg(test)]
mod anti_windup_names {
    use super::AntiWindup;

    #[test]
    fn every_spelling_parses_and_the_canonical_name_reads_back() {
        for (s, a) in [
            ("conditional", AntiWindup::Conditional),
            ("clamping", AntiWindup::Conditional),
            ("Back-Calculation", AntiWindup::BackCalculation),
            ("backcalculation", AntiWindup::BackCalculation),
            ("none", AntiWindup::None),
        ] {
            assert_eq!(s.parse::<AntiWindup>(), Ok(a));
            assert_eq!(a.name().parse::<AntiWindup>(), Ok(a));
        }
        let e = "sometimes".parse::<AntiWindup>().unwrap_err();
        assert_eq!(e.name, "anti_windup");
    }
}
