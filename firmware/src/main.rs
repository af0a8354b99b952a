//! The fused pipeline on a Cortex-M: ADC codes from a test vector in flash (written by
//! `scripts/mcu.sh` with the host's simulator) → phasors → Ca → the PID command, with the
//! results and the cost reported over semihosting.
//!
//! Output (one `key value...` per line, read by `scripts/mcu.sh`):
//! `config fs f N windows`, `ca <i> <F>` for every window, `command <i> <V>`, and
//! `calibration <instructions> <ticks>` (a countdown loop of a known instruction count,
//! which gives the instructions per SysTick tick) and `ticks <pairs> <SysTick ticks>` for
//! the whole `process` call (SysTick on its external reference; with qemu's
//! `-icount shift=0` every instruction takes one virtual nanosecond, so ticks count
//! instructions).
#![no_std]
#![no_main]

extern crate alloc;

use alloc::vec;
use cortex_m::peripheral::{syst::SystClkSource, SYST};
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use embedded_alloc::LlffHeap as Heap;
use selfsense_core::circuit::{Circuit, Supply};
use selfsense_core::control::PidConfig;
use selfsense_core::demod::{Algorithm, DetectorConfig, Frames, WindowKind};
use selfsense_core::pipeline::{Pipeline, PipelineConfig, WindowRecord};
use selfsense_core::solve::{Method, Unknown};

#[global_allocator]
static HEAP: Heap = Heap::empty();

/// The test vector: a 24-byte header (`fs` f64, `f` f64, `N` u32, windows u32, little
/// endian) and `N × windows` interleaved (Vnet, Vm) int16 pairs.
static VECTOR: &[u8] = include_bytes!(env!("SELFSENSE_MCU_VECTOR"));

fn f64_at(b: &[u8], i: usize) -> f64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[i..i + 8]);
    f64::from_le_bytes(a)
}

fn u32_at(b: &[u8], i: usize) -> u32 {
    let mut a = [0u8; 4];
    a.copy_from_slice(&b[i..i + 4]);
    u32::from_le_bytes(a)
}

#[entry]
fn main() -> ! {
    {
        use core::mem::MaybeUninit;
        const HEAP_SIZE: usize = 512 * 1024;
        static mut HEAP_MEM: [MaybeUninit<u8>; HEAP_SIZE] = [MaybeUninit::uninit(); HEAP_SIZE];
        // SAFETY: called once, before any allocation, on memory nothing else uses
        unsafe { HEAP.init(core::ptr::addr_of_mut!(HEAP_MEM) as usize, HEAP_SIZE) }
    }
    let fs = f64_at(VECTOR, 0);
    let f = f64_at(VECTOR, 8);
    let n = u32_at(VECTOR, 16) as usize;
    let windows = u32_at(VECTOR, 20) as usize;
    let body = &VECTOR[24..];
    let pairs = n * windows;
    // the int16 pairs, copied out of the byte vector (alignment)
    let mut codes = vec![0i16; 2 * pairs];
    for (k, c) in codes.iter_mut().enumerate() {
        *c = i16::from_le_bytes([body[2 * k], body[2 * k + 1]]);
    }
    hprintln!("config {} {} {} {}", fs, f, n, windows);
    let cfg = PipelineConfig {
        detector: DetectorConfig {
            f,
            fs,
            window_len: n,
            hop: n,
            channels: 2,
            algorithm: Algorithm::TableIq,
            window: WindowKind::Rectangular,
        },
        chain_vnet: None,
        chain_vm: None,
        circuit: Circuit::SEED,
        supply: Supply::SEED,
        method: Method::Phasor(Unknown::Rs),
        calibration: None,
        filter_cutoff: Some(50.0),
        pid: Some(PidConfig {
            out_min: 0.0,
            out_max: 6000.0,
            ..PidConfig::new(4.5e4, 9e5, 1e3, n as f64 / fs)
        }),
        extra_tones: vec![],
    };
    let mut pipe = match Pipeline::new(&cfg) {
        Ok(p) => p,
        Err(e) => {
            hprintln!("error {}", e);
            debug::exit(debug::EXIT_FAILURE);
            loop {}
        }
    };
    let frames = Frames::interleaved(&codes, 2).unwrap();
    let mut records = vec![WindowRecord::default(); windows];
    let mut syst = cortex_m::Peripherals::take().unwrap().SYST;
    syst.set_clock_source(SystClkSource::External);
    syst.set_reload(0x00FF_FFFF);
    syst.clear_current();
    syst.enable_counter();
    // the tick's length in instructions: a loop of a known instruction count (two per
    // iteration: subs, bne)
    let loops: u32 = 1_000_000;
    let c0 = SYST::get_current();
    // SAFETY: a register-only countdown loop
    unsafe {
        core::arch::asm!(
            "2:",
            "subs {0}, {0}, #1",
            "bne 2b",
            inout(reg) loops => _,
            options(nomem, nostack),
        );
    }
    let c1 = SYST::get_current();
    hprintln!(
        "calibration {} {}",
        2 * loops,
        c0.wrapping_sub(c1) & 0x00FF_FFFF
    );
    syst.clear_current();
    let t0 = SYST::get_current();
    let done = pipe.process(&frames, &mut records);
    let t1 = SYST::get_current();
    let ticks = t0.wrapping_sub(t1) & 0x00FF_FFFF;
    match done {
        Ok(m) => {
            for (i, r) in records.iter().take(m).enumerate() {
                hprintln!("ca {} {:e}", i, r.ca);
                hprintln!("command {} {:e}", i, r.command);
            }
            hprintln!("ticks {} {}", pairs, ticks);
            debug::exit(debug::EXIT_SUCCESS);
        }
        Err(e) => {
            hprintln!("error {}", e);
            debug::exit(debug::EXIT_FAILURE);
        }
    }
    loop {}
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    hprintln!("panic {}", info);
    debug::exit(debug::EXIT_FAILURE);
    loop {}
}
