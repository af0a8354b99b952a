//! The one error type of the crate.
use core::fmt;

/// Every error the core can report. Each variant names the offending parameter so that
/// the Python binding can turn it into a message a user can act on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CoreError {
    /// A scalar parameter is outside its allowed range.
    OutOfRange {
        /// Parameter name as the user spells it (e.g. `"f"`).
        name: &'static str,
        /// The value that was given.
        value: f64,
        /// The allowed range in words, e.g. `"0 < f < fs/2"`.
        rule: &'static str,
        /// Lower bound of the allowed range (numeric, for the message).
        lo: f64,
        /// Upper bound of the allowed range (numeric, for the message).
        hi: f64,
    },
    /// An input array holds a NaN or an infinity where finite values are required.
    NotFinite {
        /// Parameter name.
        name: &'static str,
        /// Flat index of the first offending element.
        index: usize,
    },
    /// An array has the wrong length or channel count.
    Shape {
        /// Parameter name.
        name: &'static str,
        /// What was expected, in words (e.g. `"channels"`).
        what: &'static str,
        /// Expected count.
        expected: usize,
        /// Count that was given.
        got: usize,
    },
    /// A measurement no passive network can produce (scalar solves; arrays report a
    /// per-element status instead).
    NonPhysical {
        /// Parameter name (`"vnet"` or `"vm"`).
        name: &'static str,
        /// What is wrong, in words.
        reason: &'static str,
    },
    /// A finite input whose result is beyond the float64 range (array element `index`; 0
    /// for a scalar): there is no finite answer to return.
    Overflow {
        /// Parameter name of the input (e.g. `"x"`).
        name: &'static str,
        /// Flat index of the first input that overflowed.
        index: usize,
    },
    /// A finite sample whose magnitude exceeds what the demodulators take
    /// ([`crate::demod::MAX_SAMPLE`]): its products would overflow float64.
    SampleTooLarge {
        /// Parameter name of the input (e.g. `"x"`).
        name: &'static str,
        /// Flat index of the first offending element.
        index: usize,
        /// Its value.
        value: f64,
        /// The largest magnitude allowed.
        limit: f64,
    },
    /// Samples of a type the configured algorithm does not take (the integer kernel takes
    /// int16 codes only).
    SampleType {
        /// Parameter name of the input (e.g. `"x"`).
        name: &'static str,
        /// What it must hold, in words.
        expected: &'static str,
    },
    /// A saved state (checkpoint) that cannot be restored: not a checkpoint, corrupted, a
    /// format version this build does not read, another kind of object's state, or the
    /// state of a differently configured object ([`crate::state`]).
    InvalidState {
        /// Parameter name (`"state"`).
        name: &'static str,
        /// What is wrong, in words.
        reason: &'static str,
    },
}

impl CoreError {
    /// The name of the parameter at fault.
    pub fn parameter(&self) -> &'static str {
        match *self {
            CoreError::OutOfRange { name, .. }
            | CoreError::NotFinite { name, .. }
            | CoreError::Shape { name, .. }
            | CoreError::NonPhysical { name, .. }
            | CoreError::Overflow { name, .. }
            | CoreError::SampleTooLarge { name, .. }
            | CoreError::SampleType { name, .. }
            | CoreError::InvalidState { name, .. } => name,
        }
    }

    /// Shorthand used by validation code.
    pub(crate) fn range(
        name: &'static str,
        value: f64,
        rule: &'static str,
        lo: f64,
        hi: f64,
    ) -> Self {
        CoreError::OutOfRange {
            name,
            value,
            rule,
            lo,
            hi,
        }
    }
}

/// A number as a person reads it: plain for ordinary magnitudes, scientific otherwise.
struct Num(f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let a = self.0.abs();
        if self.0 == 0.0 || !self.0.is_finite() || (1e-4..1e15).contains(&a) {
            write!(f, "{}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}

impl fmt::Display for CoreError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            CoreError::OutOfRange {
                name,
                value,
                rule,
                lo,
                hi,
            } => write!(
                f,
                "{name} = {} is out of range: requires {rule} (lower bound {}, upper bound {})",
                Num(value),
                Num(lo),
                Num(hi)
            ),
            CoreError::NotFinite { name, index } => write!(
                f,
                "{name} must be finite: element {index} is NaN or infinite"
            ),
            CoreError::Shape {
                name,
                what,
                expected,
                got,
            } => {
                write!(
                    f,
                    "{name} has the wrong number of {what}: expected {expected}, got {got}"
                )
            }
            CoreError::NonPhysical { name, reason } => {
                write!(f, "{name}: non-physical measurement: {reason}")
            }
            CoreError::Overflow { name, index } => write!(
                f,
                "{name}: element {index} is finite but its result overflows float64 (beyond ±1.8e308: no finite answer)"
            ),
            CoreError::SampleTooLarge {
                name,
                index,
                value,
                limit,
            } => write!(
                f,
                "{name}: element {index} is {}, beyond the largest magnitude the demodulator takes (|{name}| <= {}): scale the samples down",
                Num(value),
                Num(limit)
            ),
            CoreError::SampleType { name, expected } => {
                write!(f, "{name} must hold {expected}")
            }
            CoreError::InvalidState { name, reason } => {
                write!(f, "{name}: cannot restore this checkpoint: {reason}")
            }
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for CoreError {}

/// Field checks shared by every parameter set: each error names the field.
pub(crate) mod check {
    use super::{CoreError, Result};

    /// `0 < v < inf`.
    pub(crate) fn positive(name: &'static str, v: f64) -> Result<()> {
        positive_rule(name, v, "0 < value < inf")
    }

    /// `0 < v < inf`, the error stating `rule` (one that names the parameter, e.g.
    /// `"0 < fs < inf"`).
    pub(crate) fn positive_rule(name: &'static str, v: f64, rule: &'static str) -> Result<()> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(CoreError::range(name, v, rule, 0.0, f64::INFINITY))
        }
    }

    /// `0 <= v < inf`.
    pub(crate) fn non_negative(name: &'static str, v: f64) -> Result<()> {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(CoreError::range(
                name,
                v,
                "0 <= value < inf",
                0.0,
                f64::INFINITY,
            ))
        }
    }

    /// Any finite value.
    pub(crate) fn finite(name: &'static str, v: f64) -> Result<()> {
        if v.is_finite() {
            Ok(())
        } else {
            Err(CoreError::range(name, v, "finite", f64::MIN, f64::MAX))
        }
    }
}

/// Result alias of the crate.
pub type Result<T> = core::result::Result<T, CoreError>;

/// An option string that names none of the allowed values: the error of the `FromStr`
/// impls of the option enums ([`crate::control::AntiWindup`],
/// [`crate::demod::Algorithm`], [`crate::demod::WindowKind`], [`crate::solve::Method`],
/// [`crate::solve::Unknown`]). Displays as `"{name} must be {allowed}"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownOption {
    /// Parameter name as the user spells it (e.g. `"anti_windup"`).
    pub name: &'static str,
    /// The allowed values in words, e.g. `"'conditional', 'back_calculation' or 'none'"`.
    pub allowed: &'static str,
}

impl fmt::Display for UnknownOption {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} must be {}", self.name, self.allowed)
    }
}

#[cfg(feature = "std")]
impl std::error::Error for UnknownOption {}

/// `s` spells `name`, ignoring ASCII case and taking `-` for `_` (option parsing).
pub(crate) fn option_eq(s: &str, name: &str) -> bool {
    let norm = |c: u8| {
        if c == b'-' {
            b'_'
        } else {
            c.to_ascii_lowercase()
        }
    };
    s.len() == name.len() && s.bytes().zip(name.bytes()).all(|(a, b)| norm(a) == norm(b))
}
