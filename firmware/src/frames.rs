//! The board's end of the serial protocol (`docs/serial-protocol.md`): records as frames
//! of float32 values on the CMSDK UART0 of qemu's mps2 boards.
use selfsense_core::pipeline::WindowRecord;

/// CMSDK APB UART0 of the mps2-an386/an500 boards.
const UART0: usize = 0x4000_4000;
const DATA: usize = 0x00;
const STATE: usize = 0x04;
const CTRL: usize = 0x08;
const BAUDDIV: usize = 0x10;
/// `STATE` bit: the transmit buffer is full.
const TX_FULL: u32 = 1;
/// `CTRL` bit: transmitter enabled.
const TX_EN: u32 = 1;

/// Frame fields (see the protocol's table).
const SYNC: [u8; 2] = [0xA5, 0x5A];
const VERSION: u8 = 1;
const KIND_F32: u8 = 3;
/// Values per window: Ca (F) and the PID command (V).
const CHANNELS: u8 = 2;

/// CRC-16/CCITT-FALSE (polynomial 0x1021, initial 0xFFFF, no reflection, no final XOR).
pub fn crc16(bytes: &[u8]) -> u16 {
    let mut crc = 0xFFFFu16;
    for &b in bytes {
        crc ^= (b as u16) << 8;
        for _ in 0..8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x1021
            } else {
                crc << 1
            };
        }
    }
    crc
}

/// The transmitter of UART0.
pub struct Uart {
    seq: u32,
}

impl Uart {
    /// Enable the transmitter (the baud divisor is the smallest the CMSDK UART takes; the
    /// emulated line has no baud rate).
    pub fn new() -> Self {
        // SAFETY: the UART's registers on the mps2 boards
        unsafe {
            core::ptr::write_volatile((UART0 + BAUDDIV) as *mut u32, 16);
            core::ptr::write_volatile((UART0 + CTRL) as *mut u32, TX_EN);
        }
        Uart { seq: 0 }
    }

    fn write(&self, bytes: &[u8]) {
        for &b in bytes {
            // SAFETY: as in new
            unsafe {
                while core::ptr::read_volatile((UART0 + STATE) as *const u32) & TX_FULL != 0 {}
                core::ptr::write_volatile((UART0 + DATA) as *mut u32, b as u32);
            }
        }
    }

    /// One frame per window, `(Ca, command)` as float32, as a board streams its estimates
    /// in real time; returns the frames sent.
    pub fn send_records(&mut self, records: &[WindowRecord]) -> usize {
        for r in records {
            let mut f = [0u8; 12 + 8 + 2];
            f[..2].copy_from_slice(&SYNC);
            f[2] = VERSION;
            f[3] = KIND_F32;
            f[4] = CHANNELS;
            f[5] = 0;
            f[6..10].copy_from_slice(&self.seq.to_le_bytes());
            f[10..12].copy_from_slice(&1u16.to_le_bytes());
            f[12..16].copy_from_slice(&(r.ca as f32).to_le_bytes());
            f[16..20].copy_from_slice(&(r.command as f32).to_le_bytes());
            let crc = crc16(&f[2..20]);
            f[20..22].copy_from_slice(&crc.to_le_bytes());
            self.write(&f);
            self.seq = self.seq.wrapping_add(1);
        }
        records.len()
    }
}
