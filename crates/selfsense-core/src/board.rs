//! One description of a self-sensing set-up: the network, the HV supply's output network,
//! each channel's analogue chain and ADC, the sensing tone, the sample rate and the order
//! in which the ADC's channels arrive.
//!
//! Every component takes a [`Board`]: the simulator builds its network and channels from
//! it, the detector + solve path and the fused pipeline de-embed with its chains and solve
//! with its network, the live and file readers use its channel order. Nothing else holds a
//! copy of these constants: the presets below are the only place they are written.
//!
//! The channel convention of every array in the library is (Vnet, Vm): column 0 is the
//! generator voltage, column 1 the voltage across Rm. [`Board::order`] says how a raw
//! stream of *this* board arrives, so a reader can put it into that convention once.
use crate::chain::{Adc, Chain};
use crate::circuit::{angular_frequency, Circuit, Supply};
use crate::error::{check, CoreError, Result};

/// The order of the two ADC channels in a board's raw stream or file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ChannelOrder {
    /// Column 0 is Vnet, column 1 is Vm (the library's convention).
    #[default]
    VnetVm,
    /// Column 0 is Vm, column 1 is Vnet.
    VmVnet,
}

impl ChannelOrder {
    /// The raw column holding Vnet and the one holding Vm.
    pub const fn columns(self) -> (usize, usize) {
        match self {
            ChannelOrder::VnetVm => (0, 1),
            ChannelOrder::VmVnet => (1, 0),
        }
    }

    /// The name as written in a saved set-up: `"vnet,vm"` or `"vm,vnet"`.
    pub const fn name(self) -> &'static str {
        match self {
            ChannelOrder::VnetVm => "vnet,vm",
            ChannelOrder::VmVnet => "vm,vnet",
        }
    }
}

/// Error of [`ChannelOrder::from_str`](core::str::FromStr): the text is not a known order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownOption;

impl core::str::FromStr for ChannelOrder {
    type Err = UnknownOption;

    /// `"vnet,vm"` (or `"vnet_vm"`) and `"vm,vnet"` (or `"vm_vnet"`), case-insensitive,
    /// spaces ignored.
    fn from_str(s: &str) -> core::result::Result<Self, UnknownOption> {
        let mut buf = [0u8; 16];
        let mut n = 0;
        for b in s.bytes().filter(|b| !b.is_ascii_whitespace()) {
            if n == buf.len() {
                return Err(UnknownOption);
            }
            buf[n] = match b.to_ascii_lowercase() {
                b'_' => b',',
                c => c,
            };
            n += 1;
        }
        match &buf[..n] {
            b"vnet,vm" => Ok(ChannelOrder::VnetVm),
            b"vm,vnet" => Ok(ChannelOrder::VmVnet),
            _ => Err(UnknownOption),
        }
    }
}

/// The bidirectional Zener pair across Ct (the board's transient protection).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clamp {
    /// Clamp voltage, V (`0 < v <= inf`; `inf` is no clamp).
    pub v: f64,
    /// On-resistance above the clamp voltage, Ω (`0 < r < inf`).
    pub r: f64,
}

impl Clamp {
    /// The seed board's DDZ9713S-7 pair: 13 V, 10 Ω on-resistance (assumed).
    pub const SEED: Clamp = Clamp { v: 13.0, r: 10.0 };
    /// No clamp.
    pub const NONE: Clamp = Clamp {
        v: f64::INFINITY,
        r: 10.0,
    };

    /// Check the fields, naming the first bad one (`clamp_v`, `clamp_r`).
    pub fn validate(&self) -> Result<()> {
        if self.v.is_nan() || self.v <= 0.0 {
            return Err(CoreError::range(
                "clamp_v",
                self.v,
                "0 < clamp_v <= inf",
                0.0,
                f64::INFINITY,
            ));
        }
        check::positive("clamp_r", self.r)
    }
}

/// One self-sensing set-up. Build one from a preset ([`Board::SEED`], [`Board::UPGRADE`],
/// …) and change what differs; [`Board::validate`] names the first bad field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Board {
    /// The measuring network and the transducer's electrical model (Rm, Ct, Rs, Rp).
    pub circuit: Circuit,
    /// The HV supply's output network as the sensing tone sees it (Rps, Rpp, Cf, source).
    pub supply: Supply,
    /// The Zener clamp across Ct.
    pub clamp: Clamp,
    /// The Vnet channel's analogue chain and ADC.
    pub vnet: Chain,
    /// The Vm channel's analogue chain and ADC (the instrumentation amplifier across Rm).
    pub vm: Chain,
    /// Sensing tone frequency, Hz.
    pub f: f64,
    /// Sensing tone amplitude at the network (Vnet), V peak.
    pub amplitude: f64,
    /// ADC sample rate, Hz.
    pub fs: f64,
    /// The order of the channels in this board's raw stream.
    pub order: ChannelOrder,
}

/// The seed board's Vm chain: INA129 (gain 1, an estimate: the paper gives no gain),
/// 10:1, 2nd-order Butterworth at 10 kHz, +1.25 V, 12-bit 0-2.5 V ADC.
const SEED_VM: Chain = Chain::seed_board();

/// The seed board's Vnet chain: the 24 V p-p generator output attenuated 20:1 (an
/// estimate: 10:1 would leave 0.05 V of margin to the 0-2.5 V range), the same filter,
/// shift and ADC.
const SEED_VNET: Chain = Chain {
    attenuation: 0.05,
    ..Chain::seed_board()
};

/// The upgrade's chains: the seed's with the low-pass at 100 kHz and a 16-bit ADC.
const fn upgrade(c: Chain) -> Chain {
    Chain {
        cutoff: 100e3,
        adc: Adc { bits: 16, ..c.adc },
        ..c
    }
}

/// A chain whose overall gain is fixed by a firmware constant `volts_per_code` (network
/// volts per code of DFT amplitude, the authors' `Gain_T` / `Gain_R`) on the seed's
/// 12-bit 0-2.5 V ADC: `gain · attenuation = lsb / volts_per_code`.
const fn firmware_chain(volts_per_code: f64) -> Chain {
    Chain {
        gain: 1.0,
        attenuation: (2.5 / 4096.0) / volts_per_code,
        ..Chain::seed_board()
    }
}

impl Board {
    /// The seed paper's board (Ly et al., Fig. 1, S1): Rm 31.1 kΩ, Ct 220 pF (their `Cf`),
    /// Rs 1 Ω, lossless dielectric, a 13 V Zener clamp; 12 V (24 V p-p) at 1 kHz sampled
    /// at 40 kHz by the Teensy's 12-bit 0-2.5 V ADC; Vm through INA129 (gain 1, estimate),
    /// 10:1, 2nd-order 10 kHz Butterworth, +1.25 V; Vnet attenuated 20:1 (estimate) through
    /// the same filter; the supply network of the authors' MATLAB HV script
    /// ([`Supply::AUTHORS_MATLAB`]).
    pub const SEED: Board = Board {
        circuit: Circuit::SEED,
        supply: Supply::AUTHORS_MATLAB,
        clamp: Clamp::SEED,
        vnet: SEED_VNET,
        vm: SEED_VM,
        f: 1e3,
        amplitude: 12.0,
        fs: 40e3,
        order: ChannelOrder::VnetVm,
    };

    /// The upgrade the seed points to (a design choice, not a built board): 1 MS/s, a
    /// 10 kHz tone (1 kHz updates with 1000-sample windows), the low-pass moved to 100 kHz
    /// (ten times the tone, as the seed's is), 16-bit 0-2.5 V ADCs; network, supply and
    /// attenuations as [`Board::SEED`].
    pub const UPGRADE: Board = Board {
        vnet: upgrade(SEED_VNET),
        vm: upgrade(SEED_VM),
        f: 10e3,
        fs: 1e6,
        ..Board::SEED
    };

    /// The authors' firmware `Teensy_Pure_DFT_V4_cap_Phase_collect`: Rvs 70 000.742 Ω,
    /// Rvp 6.435 GΩ, C 4022 pF ([`Supply::FIRMWARE_V4_COLLECT`]), Rm 31.1 kΩ, their `Cf`
    /// 220 pF (our Ct), Rs 1 Ω; channel gains `Gain_T = 0.02996` (Vnet) and
    /// `Gain_R = 0.00717` (Vm) read as network volts per code of DFT amplitude on the
    /// 12-bit 0-2.5 V ADC (so `gain · attenuation = lsb / Gain`); 1 kHz at 40 kHz.
    pub const FIRMWARE_V4_COLLECT: Board = Board {
        supply: Supply::FIRMWARE_V4_COLLECT,
        vnet: firmware_chain(0.02996),
        vm: firmware_chain(0.00717),
        ..Board::SEED
    };

    /// The authors' firmware V4: Rvs 2680 Ω, Rvp 956.6 kΩ, C 3135 pF
    /// ([`Supply::FIRMWARE_V4`]), Rm 31.1 kΩ, Ct 220 pF, Rs 1 Ω; chains as [`Board::SEED`].
    pub const FIRMWARE_V4: Board = Board {
        supply: Supply::FIRMWARE_V4,
        ..Board::SEED
    };

    /// The authors' firmware `V5_Closed_loop`: Rvs 2650 Ω, Rvp 987.6 kΩ, C 3113 pF
    /// ([`Supply::FIRMWARE_V5`]), Rs 3710 Ω, Rm 31.11 kΩ, Ct 220 pF; chains as
    /// [`Board::SEED`].
    pub const FIRMWARE_V5: Board = Board {
        circuit: Circuit {
            rm: 31.11e3,
            rs: 3710.0,
            ..Circuit::SEED
        },
        supply: Supply::FIRMWARE_V5,
        ..Board::SEED
    };

    /// Check every part, naming the first bad field.
    pub fn validate(&self) -> Result<()> {
        self.circuit.validate()?;
        self.supply.validate()?;
        self.clamp.validate()?;
        self.vnet.validate()?;
        self.vm.validate()?;
        check::positive("fs", self.fs)?;
        angular_frequency(self.f)?;
        if self.f.is_nan() || self.f >= self.fs / 2.0 {
            return Err(CoreError::range(
                "f",
                self.f,
                "0 < f < fs/2",
                0.0,
                self.fs / 2.0,
            ));
        }
        check::finite("amplitude", self.amplitude)?;
        check_series(self.circuit.rs, self.supply.rps)
    }
}

/// The transducer and the supply in series must not be a short: `rs + rps > 0` (the
/// simulator's series current divides by it).
pub(crate) fn check_series(rs: f64, rps: f64) -> Result<()> {
    if rs + rps == 0.0 {
        return Err(CoreError::range(
            "rs",
            rs,
            "rs + rps > 0",
            0.0,
            f64::INFINITY,
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::str::FromStr;

    #[test]
    fn presets_are_valid() {
        for b in [
            Board::SEED,
            Board::UPGRADE,
            Board::FIRMWARE_V4_COLLECT,
            Board::FIRMWARE_V4,
            Board::FIRMWARE_V5,
        ] {
            b.validate().unwrap();
        }
    }

    #[test]
    fn firmware_gains_read_back() {
        let b = Board::FIRMWARE_V4_COLLECT;
        let per_code = |c: &Chain| c.adc.lsb() / (c.gain * c.attenuation);
        assert!((per_code(&b.vnet) - 0.02996).abs() < 1e-15);
        assert!((per_code(&b.vm) - 0.00717).abs() < 1e-15);
    }

    #[test]
    fn validation_names_the_field() {
        let mut b = Board::SEED;
        b.f = 30e3;
        assert_eq!(b.validate().unwrap_err().parameter(), "f");
        let mut b = Board::SEED;
        b.clamp.v = 0.0;
        assert_eq!(b.validate().unwrap_err().parameter(), "clamp_v");
        let mut b = Board::SEED;
        b.fs = f64::NAN;
        assert_eq!(b.validate().unwrap_err().parameter(), "fs");
        let mut b = Board::SEED;
        b.circuit.rs = 0.0;
        b.supply.rps = 0.0;
        assert_eq!(b.validate().unwrap_err().parameter(), "rs");
    }

    #[test]
    fn channel_order_parses_its_names() {
        for o in [ChannelOrder::VnetVm, ChannelOrder::VmVnet] {
            assert_eq!(ChannelOrder::from_str(o.name()), Ok(o));
        }
        assert_eq!(
            ChannelOrder::from_str(" VM_Vnet "),
            Ok(ChannelOrder::VmVnet)
        );
        assert_eq!(ChannelOrder::from_str("vnet"), Err(UnknownOption));
        assert_eq!(ChannelOrder::from_str(&"x".repeat(40)), Err(UnknownOption));
        assert_eq!(ChannelOrder::VmVnet.columns(), (1, 0));
    }
}
