//! Polled driver for the CMSDK APB UART of the MPS2/MPS3 boards (UART0 at the board's
//! `hw::board::UART0`: 0x4000_4000 on mps2-an385/386/500, Secure aliases on the TrustZone boards).
//!
//! Registers (ARM CMSDK TRM): DATA 0x00, STATE 0x04 (bit 0 TX full, bit 1 RX full),
//! CTRL 0x08 (bit 0 TX enable, bit 1 RX enable), BAUDDIV 0x10. Under QEMU the baud rate is
//! irrelevant; BAUDDIV is set to the minimum legal value (16) all the same.
use core::ptr::{read_volatile, write_volatile};

const DATA: usize = 0x00;
const STATE: usize = 0x04;
const CTRL: usize = 0x08;
const BAUDDIV: usize = 0x10;
const TX_FULL: u32 = 1 << 0;
const RX_FULL: u32 = 1 << 1;

/// One CMSDK UART.
pub struct Uart {
    base: usize,
}

impl Uart {
    /// Enables transmitter and receiver.
    ///
    /// # Safety
    /// `base` must be a CMSDK UART owned by the caller alone.
    pub unsafe fn new(base: usize) -> Self {
        let u = Uart { base };
        u.write_reg(BAUDDIV, 16);
        u.write_reg(CTRL, 0b11);
        u
    }

    fn read_reg(&self, off: usize) -> u32 {
        // SAFETY: a device register of the UART this value owns.
        unsafe { read_volatile((self.base + off) as *const u32) }
    }

    fn write_reg(&self, off: usize, v: u32) {
        // SAFETY: as above.
        unsafe { write_volatile((self.base + off) as *mut u32, v) }
    }

    /// Blocks until a byte arrives.
    pub fn read_byte(&mut self) -> u8 {
        while self.read_reg(STATE) & RX_FULL == 0 {}
        (self.read_reg(DATA) & 0xFF) as u8
    }

    /// Blocks until the byte is queued.
    pub fn write_byte(&mut self, b: u8) {
        while self.read_reg(STATE) & TX_FULL != 0 {}
        self.write_reg(DATA, u32::from(b));
    }

    /// Writes all bytes.
    pub fn write_all(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_byte(b);
        }
    }
}
