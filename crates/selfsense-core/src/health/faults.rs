//! Fault bits of the fault word ([`crate::pipeline::WindowRecord::faults`]).

/// A channel spent at least `clip_fraction` of the window's new samples at an ADC rail.
pub const CLIPPED: u16 = 1 << 0;
/// A channel's samples spanned at most `stuck_span` over the window, or for a run of
/// `stuck_periods` tone periods off the rails (a stuck or dead channel).
pub const STUCK: u16 = 1 << 1;
/// The window overlaps samples declared lost ([`crate::pipeline::Pipeline::gap`]).
pub const LOST_SAMPLES: u16 = 1 << 2;
/// A burst on the Vm channel: a sample off the model (the previous window's tones on a
/// fast baseline) by more than `transient_crest` × the tones' amplitude (an HV step
/// coupled into the junction, the Zener clamp conducting).
pub const HV_TRANSIENT: u16 = 1 << 3;
/// The transducer admittance is below that of `open_ca` (disconnected).
pub const OPEN: u16 = 1 << 4;
/// The transducer impedance is below `short_impedance`.
pub const SHORT: u16 = 1 << 5;
/// Dielectric breakdown: loss tangent above `max_tan_delta` (Rp collapsed), or a
/// capacitance jump far beyond the running jump statistics (spurious noise). With one
/// tone, a loss that does not conduct at DC under HV is named [`ELECTRODE`] instead
/// (`dc_loss_fraction`).
pub const BREAKDOWN: u16 = 1 << 6;
/// Electrode degradation: Rs risen by more than `rs_rise` over its baseline; with one
/// tone, a loss tangent above `max_tan_delta` without its DC conduction under HV.
pub const ELECTRODE: u16 = 1 << 7;
/// Space-charge / charge-retention drift: Ca at 0 V command off its 0 V baseline by
/// more than `drift_fraction`.
pub const DRIFT: u16 = 1 << 8;
/// A DC leak through the dielectric under HV: the charge that entered the junction
/// less the change of Ca·V, over the last 1 to `leak_windows` windows, above
/// (`leak_conductance` × |V| + `leak_current`) × their time + `leak_charge` × Ca·|V|.
pub const LEAK: u16 = 1 << 9;
/// The loop is in its safe state (command ramping to / held at zero).
pub const SAFE_STATE: u16 = 1 << 15;
/// Faults seen in the raw samples (the phasors of such a window are not trusted).
pub const SAMPLE_LEVEL: u16 = CLIPPED | STUCK | LOST_SAMPLES | HV_TRANSIENT;
/// Every fault bit (not [`SAFE_STATE`]).
pub const ALL: u16 = SAMPLE_LEVEL | OPEN | SHORT | BREAKDOWN | ELECTRODE | DRIFT | LEAK;
/// Bits and their names, in bit order.
pub const NAMES: [(u16, &str); 11] = [
    (CLIPPED, "CLIPPED"),
    (STUCK, "STUCK"),
    (LOST_SAMPLES, "LOST_SAMPLES"),
    (HV_TRANSIENT, "HV_TRANSIENT"),
    (OPEN, "OPEN"),
    (SHORT, "SHORT"),
    (BREAKDOWN, "BREAKDOWN"),
    (ELECTRODE, "ELECTRODE"),
    (DRIFT, "DRIFT"),
    (LEAK, "LEAK"),
    (SAFE_STATE, "SAFE_STATE"),
];

#[cfg(test)]
mod tests {
    use super::*;

    macro_rules! named {
        ($($c:ident),*) => { [$(($c, stringify!($c))),*] };
    }

    /// The table names each bit by its constant's identifier, one bit each, in bit order,
    /// and holds every bit of the word ([`ALL`] and [`SAFE_STATE`]).
    #[test]
    fn the_table_is_the_constants() {
        // each name spelled from its constant's identifier
        let constants = named![
            CLIPPED,
            STUCK,
            LOST_SAMPLES,
            HV_TRANSIENT,
            OPEN,
            SHORT,
            BREAKDOWN,
            ELECTRODE,
            DRIFT,
            LEAK,
            SAFE_STATE
        ];
        assert_eq!(NAMES, constants);
        let mut union = 0u16;
        for w in NAMES.windows(2) {
            assert!(w[0].0 < w[1].0, "{w:?} out of bit order");
        }
        for (bit, name) in NAMES {
            assert_eq!(bit.count_ones(), 1, "{name} is not one bit");
            assert_eq!(union & bit, 0, "{name} reuses a bit");
            union |= bit;
        }
        assert_eq!(union, ALL | SAFE_STATE);
    }
}
