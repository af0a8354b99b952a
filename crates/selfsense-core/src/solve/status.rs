//! Per-element outcome of a solve.
use crate::error::CoreError;

/// Why an element has (or has no) solution. Stored as one byte per element in array mode;
/// every status but [`Status::Ok`] comes with NaN outputs.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Solved.
    Ok = 0,
    /// `vnet` or `vm` holds a NaN or an infinity.
    NotFinite = 1,
    /// `vnet == 0`: there is no sensing signal.
    NoSignal = 2,
    /// `|vm| >= |vnet|`: impossible for the passive network.
    VmNotBelowVnet = 3,
    /// `vm == 0` (no current through Rm) or the transducer current `Ia = Im − It` is zero.
    ZeroCurrent = 4,
    /// The recovered transducer is not a positive, finite capacitance (inductive or open).
    NotCapacitive = 5,
    /// An arcsine argument of the A1 chain left `[-1, 1]`.
    AsinDomain = 6,
    /// A square-root argument of the A1 chain was negative.
    SqrtDomain = 7,
}

impl Status {
    /// Every status, in code order.
    pub const ALL: [Status; 8] = [
        Status::Ok,
        Status::NotFinite,
        Status::NoSignal,
        Status::VmNotBelowVnet,
        Status::ZeroCurrent,
        Status::NotCapacitive,
        Status::AsinDomain,
        Status::SqrtDomain,
    ];

    /// The status's name in upper snake case (as Python's `SolveStatus` spells it).
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "OK",
            Status::NotFinite => "NOT_FINITE",
            Status::NoSignal => "NO_SIGNAL",
            Status::VmNotBelowVnet => "VM_NOT_BELOW_VNET",
            Status::ZeroCurrent => "ZERO_CURRENT",
            Status::NotCapacitive => "NOT_CAPACITIVE",
            Status::AsinDomain => "ASIN_DOMAIN",
            Status::SqrtDomain => "SQRT_DOMAIN",
        }
    }

    /// The measurement at fault and why, for scalar mode; `Ok(())` for [`Status::Ok`].
    ///
    /// [`Status::NotFinite`] maps to `vm` here; [`crate::solve::Solver::solve_scalar`]
    /// checks each input first and names the one that is not finite.
    pub fn check(self) -> Result<(), CoreError> {
        let (name, reason) = match self {
            Status::Ok => return Ok(()),
            Status::NotFinite => ("vm", "NaN or infinite"),
            Status::NoSignal => ("vnet", "vnet is zero: no sensing signal"),
            Status::VmNotBelowVnet => ("vm", "|vm| >= |vnet|, impossible for the passive network"),
            Status::ZeroCurrent => ("vm", "the transducer current Ia = vm/rm - j*w*ct*(vnet - vm) is zero"),
            Status::NotCapacitive => ("vm", "the recovered transducer impedance is not capacitive (Ca would be <= 0 or infinite)"),
            Status::AsinDomain => ("vm", "an arcsine argument of the A1 chain is outside [-1, 1]"),
            Status::SqrtDomain => ("vm", "a square-root argument of the A1 chain is negative"),
        };
        Err(CoreError::NonPhysical { name, reason })
    }
}
