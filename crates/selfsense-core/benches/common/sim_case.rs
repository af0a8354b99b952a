//! The simulator benchmark's case, shared by `benches/sim.rs` (criterion) and
//! `examples/sim_probe.rs` (callgrind counts): full circuit of seed Fig. 1d at fs = 1 MHz,
//! 12 V / 10 kHz generator, seed network with the Zener clamp, Trek 50/12-like supply
//! driven by a 0.5 Hz sine command (3 kV ± 1 kV), Ca(t) and Rp(t) changing every sample,
//! both chains with their 100 kHz low-pass and 16-bit ADCs (the `upgrade_board` preset of
//! the Python layer with a Trek supply).
use selfsense_core::board::Board;
use selfsense_core::sim::{
    Amplifier, Generator, Input, Inputs, Noise, Record, SimConfig, Simulator, Table, Trek,
};

/// Sample rate, Hz (the upgrade board's).
pub const FS: f64 = Board::UPGRADE.fs;
/// Samples per `process` call.
pub const N: usize = 100_000;

/// The configuration; `noise` adds the Python `trek_noise` preset: 1 V rms ripple at
/// 40 kHz, 0-2 kHz supply noise of 1e-4·|vhv| rms, 0.5 LSB ADC noise, 8 nV/√Hz amplifier
/// noise.
pub fn config(substeps: usize, noise: bool, exact_tones: bool) -> SimConfig {
    let mut nz = Noise::OFF;
    if noise {
        let mut ripple = Table::ZERO;
        ripple.n = 1;
        ripple.rms[0] = 1.0;
        let mut lf = Table::ZERO;
        lf.n = 2;
        lf.v[..2].copy_from_slice(&[0.0, 10000.0]);
        lf.rms[..2].copy_from_slice(&[0.0, 1.0]);
        nz = Noise {
            seed: 1,
            adc_rms: [0.5 * 2.5 / 65536.0; 2],
            amp_density: 8e-9,
            ripple,
            lf,
            ..Noise::OFF
        };
    }
    SimConfig {
        board: Board::UPGRADE,
        substeps,
        generator: Generator::sine(12.0, 10e3),
        amplifier: Amplifier::Trek(Trek::DEFAULT),
        noise: nz,
        exact_tones,
    }
}

/// One block of inputs `(ca F, rp Ω, command V)`, `N` samples each (settle at 0.6 V,
/// 200 pF, 10 GΩ).
pub fn inputs() -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let ca = (0..N)
        .map(|k| 200e-12 * (1.0 + 0.5 * (k as f64 * 2.0 * std::f64::consts::PI * 5.0 / FS).sin()))
        .collect();
    let rp = (0..N)
        .map(|k| 1e10 * (1.0 + 0.1 * (k as f64 * 1e-5).sin()))
        .collect();
    let cmd = (0..N)
        .map(|k| 0.6 + 0.2 * (k as f64 * 2.0 * std::f64::consts::PI * 0.5 / FS).sin())
        .collect();
    (ca, rp, cmd)
}

/// One `process` call over the per-sample inputs `(ca, rp, cmd)` (all one length), no
/// recording.
pub fn process(sim: &mut Simulator, ca: &[f64], rp: &[f64], cmd: &[f64], codes: &mut [u32]) {
    let inputs = Inputs {
        command: Input::Samples(cmd),
        ca: Input::Samples(ca),
        rp: Input::Samples(rp),
    };
    sim.process(ca.len(), &inputs, codes, &mut Record::default())
        .unwrap();
}
