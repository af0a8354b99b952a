//! The fused pipeline on a Cortex-M: ADC codes from test vectors in flash (written by
//! `scripts/mcu.py` with the host's forward model) → phasors → Ca → displacement →
//! low-pass → PID command, for each demodulator kernel (`f64`, `f32`, exact Q15), with
//! the results and the cost of every stage reported over semihosting and the records
//! streamed as serial frames (`docs/serial-protocol.md`) on UART0.
//!
//! Output (one `key value...` per line, read by `scripts/mcu.py check`):
//! - `calibration <instructions> <ticks>`: a countdown loop of a known instruction count,
//!   which gives the instructions per SysTick tick;
//! - `preset <kp> <ki> <kd> <out_min> <out_max> <cutoff> <c0> <c1>`: the loop's
//!   configuration ([`PipelineConfig::seed_loop`]), for the host twin;
//! - `block <frames>`: the frames per `Pipeline::process` call of the fused run;
//! - `set <k> <fs> <f> <N> <windows>` for every test vector;
//! - `cost <k> <algorithm> <stage> <ticks>` for the stages `detector` (the phase detector
//!   alone over the vector), `solve` (the phasor solve of every window), `control`
//!   (calibration, low-pass and PID of every window) and `pipeline` (the fused pipeline,
//!   all of it, fed in blocks of `block` frames), in SysTick ticks of the core clock (with qemu's `-icount shift=0` every
//!   instruction takes one virtual nanosecond, so ticks count instructions);
//! - `memory <k> <algorithm> <heap bytes> <stack bytes>`: the pipeline's allocation and
//!   the deepest stack of its run;
//! - `record <k> <algorithm> <i> <Ca> <command>` for every window (Ca in F, command in V);
//! - `uart <k> <algorithm> <frames>`: which run's records went out on UART0.
#![no_std]
#![no_main]

extern crate alloc;

mod frames;

use alloc::vec;
use alloc::vec::Vec;
use core::hint::black_box;
use cortex_m::peripheral::{syst::SystClkSource, SYST};
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use embedded_alloc::LlffHeap as Heap;
use selfsense_core::control::{LowPass1, Pid};
use selfsense_core::demod::{Algorithm, Frames, PhaseDetector};
use selfsense_core::pipeline::{Pipeline, PipelineConfig, WindowRecord};
use selfsense_core::solve::Solver;
use selfsense_core::Complex64;

#[global_allocator]
static HEAP: Heap = Heap::empty();

/// The test vectors: a u32 count, then per vector a 24-byte header (`fs` f64, `f` f64,
/// `N` u32, windows u32, little endian) and `N × windows` interleaved (Vnet, Vm) int16
/// pairs.
static VECTOR: &[u8] = include_bytes!(env!("SELFSENSE_MCU_VECTOR"));

/// The kernels measured, in the order they run.
const ALGORITHMS: [Algorithm; 3] = [
    Algorithm::TableIq,
    Algorithm::TableIqF32,
    Algorithm::TableIqQ15,
];

/// The run whose records go out on UART0 as frames: vector 0 with the Q15 kernel.
const UART_RUN: (usize, Algorithm) = (0, Algorithm::TableIqQ15);

/// Frames per `Pipeline::process` call: an ADC DMA block, 1001 (odd, so that the
/// pipeline's pieces take every length modulo the kernels' unrolling) unless the build's
/// `SELFSENSE_MCU_BLOCK` says otherwise (`SELFSENSE_MCU_BLOCK=4096 bash scripts/mcu.sh`).
const BLOCK: usize = match option_env!("SELFSENSE_MCU_BLOCK") {
    Some(s) => frames_of(s),
    None => 1001,
};

/// A positive decimal number of frames, at compile time.
const fn frames_of(s: &str) -> usize {
    let b = s.as_bytes();
    let (mut i, mut v) = (0, 0usize);
    assert!(!b.is_empty(), "SELFSENSE_MCU_BLOCK: a number of frames");
    while i < b.len() {
        assert!(
            b[i].is_ascii_digit(),
            "SELFSENSE_MCU_BLOCK: a number of frames"
        );
        v = v * 10 + (b[i] - b'0') as usize;
        i += 1;
    }
    assert!(v > 0, "SELFSENSE_MCU_BLOCK: at least one frame");
    v
}

/// Bytes painted below the stack pointer to find the deepest stack of a run.
const STACK_PAINT: usize = 32 * 1024;
const PAINT: u32 = 0x5EED_5EED;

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

/// One test vector.
struct Set {
    fs: f64,
    f: f64,
    n: usize,
    windows: usize,
    codes: Vec<i16>,
}

fn sets() -> Vec<Set> {
    let count = u32_at(VECTOR, 0) as usize;
    let mut at = 4;
    let mut out = Vec::with_capacity(count);
    for _ in 0..count {
        let (fs, f) = (f64_at(VECTOR, at), f64_at(VECTOR, at + 8));
        let n = u32_at(VECTOR, at + 16) as usize;
        let windows = u32_at(VECTOR, at + 20) as usize;
        let body = &VECTOR[at + 24..at + 24 + 4 * n * windows];
        // the int16 pairs, copied out of the byte vector (alignment)
        let codes = body
            .chunks_exact(2)
            .map(|b| i16::from_le_bytes([b[0], b[1]]))
            .collect();
        out.push(Set {
            fs,
            f,
            n,
            windows,
            codes,
        });
        at += 24 + 4 * n * windows;
    }
    out
}

/// SysTick ticks taken by `f` (SysTick counts down from its 24-bit reload).
fn ticks<R>(f: impl FnOnce() -> R) -> (R, u32) {
    let t0 = SYST::get_current();
    let r = f();
    let t1 = SYST::get_current();
    (r, t0.wrapping_sub(t1) & 0x00FF_FFFF)
}

/// The deepest stack of a call: the free stack below the caller's is painted with
/// [`PAINT`] and the lowest word written found afterwards.
struct StackProbe {
    base: usize,
}

impl StackProbe {
    /// Paint [`STACK_PAINT`] bytes below the current frame (keeping 64 bytes clear).
    #[inline(always)]
    fn paint() -> Self {
        let base = cortex_m::register::msp::read() as usize - 64;
        for a in (base - STACK_PAINT..base).step_by(4) {
            // SAFETY: free stack below the live frames, word aligned
            unsafe { core::ptr::write_volatile(a as *mut u32, PAINT) };
        }
        StackProbe { base }
    }

    /// Bytes of stack used below the painting frame since [`StackProbe::paint`].
    fn used(&self) -> usize {
        let mut a = self.base - STACK_PAINT;
        // SAFETY: the painted region, word aligned
        while a < self.base && unsafe { core::ptr::read_volatile(a as *const u32) } == PAINT {
            a += 4;
        }
        self.base - a
    }
}

fn fail(what: &str, e: impl core::fmt::Display) -> ! {
    hprintln!("error {} {}", what, e);
    debug::exit(debug::EXIT_FAILURE);
    loop {}
}

/// Run vector `k` through every stage with kernel `alg`; returns the records.
fn run(k: usize, s: &Set, alg: Algorithm) -> Vec<WindowRecord> {
    let cfg = PipelineConfig::seed_loop(s.f, s.fs, s.n, alg);
    let name = alg.name();
    let frames = Frames::interleaved(&s.codes, 2).unwrap_or_else(|e| fail("frames", e));
    // the stages one by one, each over the whole vector
    let mut det = PhaseDetector::new(cfg.detector).unwrap_or_else(|e| fail("detector", e));
    let mut ph = vec![Complex64::new(0.0, 0.0); 2 * s.windows];
    let (m, t) = ticks(|| det.process(&frames, &mut ph));
    let m = m.unwrap_or_else(|e| fail("detector", e));
    hprintln!("cost {} {} detector {}", k, name, t);
    let solver = Solver::new(&cfg.circuit, &cfg.supply, s.f, cfg.method)
        .unwrap_or_else(|e| fail("solver", e));
    let mut ca = vec![0.0; m];
    let ((), t) = ticks(|| {
        for (w, c) in ca.iter_mut().enumerate() {
            *c = black_box(solver.solve_one(ph[2 * w], ph[2 * w + 1])).ca;
        }
    });
    hprintln!("cost {} {} solve {}", k, name, t);
    let pid_cfg = cfg.pid.unwrap_or_else(|| fail("preset", "no PID"));
    let dt = pid_cfg.dt;
    let mut lp =
        LowPass1::new(cfg.filter_cutoff.unwrap_or(0.0), dt).unwrap_or_else(|e| fail("low-pass", e));
    let mut pid = Pid::new(pid_cfg).unwrap_or_else(|e| fail("pid", e));
    let cal = cfg
        .calibration
        .clone()
        .unwrap_or_else(|| fail("preset", "no calibration"));
    let ((), t) = ticks(|| {
        for &c in &ca {
            let x = lp.step(cal.eval(c));
            black_box(pid.step(0.02, x, 0.0));
        }
    });
    hprintln!("cost {} {} control {}", k, name, t);
    // the fused pipeline, as a board runs it
    let heap0 = HEAP.used();
    let mut pipe = Pipeline::new(&cfg).unwrap_or_else(|e| fail("pipeline", e));
    let heap = HEAP.used() - heap0;
    pipe.set_setpoint(0.02);
    let mut records = vec![WindowRecord::default(); s.windows];
    let probe = StackProbe::paint();
    // fed in ADC-DMA-sized blocks, as a board does: windows cut across blocks, and
    // pieces of every length modulo the kernels' unrolling
    let (done, t) = ticks(|| {
        let mut done = 0;
        for block in s.codes.chunks(2 * BLOCK) {
            let fr = Frames::interleaved(block, 2)?;
            done += pipe.process(&fr, &mut records[done..])?;
        }
        Ok::<usize, selfsense_core::error::CoreError>(done)
    });
    let stack = probe.used();
    let done = done.unwrap_or_else(|e| fail("pipeline", e));
    hprintln!("cost {} {} pipeline {}", k, name, t);
    hprintln!("memory {} {} {} {}", k, name, heap, stack);
    records.truncate(done);
    for (i, r) in records.iter().enumerate() {
        hprintln!("record {} {} {} {:e} {:e}", k, name, i, r.ca, r.command);
    }
    records
}

#[entry]
fn main() -> ! {
    {
        use core::mem::MaybeUninit;
        const HEAP_SIZE: usize = 1024 * 1024;
        static mut HEAP_MEM: [MaybeUninit<u8>; HEAP_SIZE] = [MaybeUninit::uninit(); HEAP_SIZE];
        // SAFETY: called once, before any allocation, on memory nothing else uses
        unsafe { HEAP.init(core::ptr::addr_of_mut!(HEAP_MEM) as usize, HEAP_SIZE) }
    }
    let mut syst = cortex_m::Peripherals::take()
        .unwrap_or_else(|| fail("peripherals", "taken"))
        .SYST;
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(0x00FF_FFFF);
    syst.clear_current();
    syst.enable_counter();
    // the tick's length in instructions: a loop of a known instruction count (two per
    // iteration: subs, bne)
    let loops: u32 = 1_000_000;
    let ((), t) = ticks(|| {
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
    });
    hprintln!("calibration {} {}", 2 * loops, t);
    hprintln!("block {}", BLOCK);
    let p = PipelineConfig::seed_loop(1e3, 4e4, 400, Algorithm::TableIq);
    if let (Some(pid), Some(cut), Some(selfsense_core::calibrate::CalibrationMap::Polynomial(c))) =
        (p.pid, p.filter_cutoff, p.calibration)
    {
        let cc = c.coeffs();
        hprintln!(
            "preset {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e}",
            pid.kp,
            pid.ki,
            pid.kd,
            pid.out_min,
            pid.out_max,
            cut,
            cc[0],
            cc[1]
        );
    }
    let sets = sets();
    let mut uart = frames::Uart::new();
    for (k, s) in sets.iter().enumerate() {
        hprintln!("set {} {:e} {:e} {} {}", k, s.fs, s.f, s.n, s.windows);
        for alg in ALGORITHMS {
            // the stage timings count instructions only between the two SysTick reads:
            // start each run from a fresh 24-bit period so none wraps
            syst.clear_current();
            let records = run(k, s, alg);
            if (k, alg) == UART_RUN {
                let sent = uart.send_records(&records);
                hprintln!("uart {} {} {}", k, alg.name(), sent);
            }
        }
    }
    debug::exit(debug::EXIT_SUCCESS);
    loop {}
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    hprintln!("panic {}", info);
    debug::exit(debug::EXIT_FAILURE);
    loop {}
}
